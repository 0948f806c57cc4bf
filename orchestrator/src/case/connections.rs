//! The data moved between components: a connection from one role's variable to another's,
//! and the loop of docs/MODEL.md section 3 that a case without `connections` gets.

use super::error::CaseError;
use schemas::roles::{FLUID, INFLOW, MAPPER, SOLID};
use serde::{Deserialize, Serialize};

/// One transfer of the coupling loop: `from = "role.variable"` to `to = "role.variable"`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Connection {
    /// "before_fluid" (steps 1 of docs/MODEL.md 3) or "before_solid" (steps 3 and 4).
    pub phase: Phase,
    pub from: String,
    pub to: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    BeforeFluid,
    BeforeSolid,
}

impl Connection {
    pub fn endpoints(&self) -> Result<(RoleVar<'_>, RoleVar<'_>), CaseError> {
        Ok((
            split_endpoint(&self.from, "from")?,
            split_endpoint(&self.to, "to")?,
        ))
    }
}

/// `(role, variable)` of one end of a connection.
pub type RoleVar<'a> = (&'a str, &'a str);

fn split_endpoint<'a>(s: &'a str, key: &str) -> Result<RoleVar<'a>, CaseError> {
    s.split_once('.').ok_or_else(|| CaseError::Invalid {
        key: format!("connections.{key}"),
        message: format!("`{s}` must be `role.variable`"),
    })
}

/// The inflow's discharge to the fluid, before its steps: the value at the coupling step's
/// start, held over the step.
pub fn inflow_connection() -> Connection {
    use schemas::vars::{fluid, inflow};
    Connection {
        phase: Phase::BeforeFluid,
        from: format!("{INFLOW}.{}", inflow::DISCHARGE),
        to: format!("{FLUID}.{}", fluid::INFLOW_DISCHARGE),
    }
}

/// The loop of docs/MODEL.md section 3, for the fluid, mapper and solid of this project,
/// in `dimension` 2 (triangles) or 3 (tetrahedra).
pub fn default_connections(dimension: usize) -> Vec<Connection> {
    use schemas::vars::{fluid, mapper, solid};
    let c = |phase, (from_role, from): (&str, &str), (to_role, to): (&str, &str)| Connection {
        phase,
        from: format!("{from_role}.{from}"),
        to: format!("{to_role}.{to}"),
    };
    use Phase::*;
    vec![
        c(
            BeforeFluid,
            (SOLID, solid::NODES),
            (MAPPER, mapper::SOLID_NODES),
        ),
        if dimension == 3 {
            c(
                BeforeFluid,
                (SOLID, solid::TETRAHEDRA),
                (MAPPER, mapper::SOLID_TETRAHEDRA),
            )
        } else {
            c(
                BeforeFluid,
                (SOLID, solid::TRIANGLES),
                (MAPPER, mapper::SOLID_TRIANGLES),
            )
        },
        c(
            BeforeFluid,
            (MAPPER, mapper::POROSITY),
            (FLUID, fluid::POROSITY),
        ),
        c(
            BeforeSolid,
            (FLUID, fluid::PRESSURE),
            (MAPPER, mapper::FLUID_PRESSURE),
        ),
        c(
            BeforeSolid,
            (FLUID, fluid::DARCY_FORCE),
            (MAPPER, mapper::FLUID_DARCY_FORCE),
        ),
        c(
            BeforeSolid,
            (MAPPER, mapper::NODE_PRESSURE),
            (SOLID, solid::NODE_PRESSURE),
        ),
        c(
            BeforeSolid,
            (MAPPER, mapper::NODE_DARCY_FORCE),
            (SOLID, solid::NODE_DARCY_FORCE),
        ),
    ]
}
