//! What a case gives each role: the roles it has, a role's section and the parameters its
//! `instantiate` is sent (with the shared grid, obstacles and sensors), the fluid grid and
//! its dimension, and the connections between the roles.

use super::connections::{default_connections, inflow_connection, Connection};
use super::schema::Case;
use schemas::roles::{FLUID, INFLOW, MAPPER, SOLID};

/// The roles the staggered loop knows: the fluid steps R times per coupling step, the solid
/// once, the mapper only transfers, the optional inflow once (its discharge feeds the
/// fluid's next coupling step).
pub const ROLES: [&str; 4] = schemas::roles::ALL_WITH_OPTIONAL;

impl Case {
    pub fn roles(&self) -> Vec<&'static str> {
        ROLES
            .iter()
            .copied()
            .filter(|r| self.section(r).is_some() || self.components.contains_key(*r))
            .collect()
    }

    pub(super) fn grid_params(&self) -> Option<schemas::grid::GridParams> {
        self.grid.clone()?.try_into().ok()
    }

    /// The fluid grid of `[grid]`, when the case has a valid 2D one.
    pub fn grid2(&self) -> Option<schemas::grid::Grid2> {
        self.grid_params()?.to_grid().ok()
    }

    /// The fluid grid of `[grid]`, when the case has a valid 3D one (`y_min`, `y_max`, `ny`).
    pub fn grid3(&self) -> Option<schemas::grid::Grid3> {
        self.grid_params()?.to_grid3().ok()
    }

    /// 3 for a case whose grid has y, else 2.
    pub fn dimension(&self) -> usize {
        self.grid_params()
            .and_then(|p| p.dimension().ok())
            .unwrap_or(2)
    }

    pub fn section(&self, role: &str) -> Option<&toml::Table> {
        match role {
            FLUID => self.fluid.as_ref(),
            SOLID => self.solid.as_ref(),
            MAPPER => self.mapper.as_ref(),
            INFLOW => self.inflow.as_ref(),
            _ => None,
        }
    }

    pub fn connections(&self) -> Vec<Connection> {
        self.connections.clone().unwrap_or_else(|| {
            let mut c = default_connections(self.dimension());
            if self.components.contains_key(INFLOW) {
                c.push(inflow_connection());
            }
            c
        })
    }

    /// The parameters sent to a role's `instantiate`: its section plus the shared pieces.
    pub fn params(&self, role: &str) -> serde_json::Value {
        let mut table = self.section(role).cloned().unwrap_or_default();
        if role == INFLOW {
            // Not a component of this project: its section only.
            return serde_json::to_value(&table).unwrap_or(serde_json::Value::Null);
        }
        if let Some(g) = &self.grid {
            if role != SOLID {
                table.insert("grid".into(), g.clone());
            }
        }
        if let Some(o) = &self.obstacles {
            table.insert("obstacles".into(), o.clone());
        }
        if role == FLUID && !self.sensors.is_empty() {
            let sensors = self
                .sensors
                .iter()
                .map(|s| {
                    let mut t = toml::Table::new();
                    t.insert("name".into(), toml::Value::String(s.name.clone()));
                    t.insert("x".into(), toml::Value::Float(s.x));
                    if let Some(y) = s.y {
                        t.insert("y".into(), toml::Value::Float(y));
                    }
                    toml::Value::Table(t)
                })
                .collect();
            table.insert("sensors".into(), toml::Value::Array(sensors));
        }
        serde_json::to_value(&table).unwrap_or(serde_json::Value::Null)
    }
}

#[cfg(test)]
mod tests {
    use crate::case::parse;
    use schemas::roles::FLUID;
    use std::path::Path;

    #[test]
    fn a_3d_case_sends_the_sensor_lines_and_moves_tetrahedra() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/a1_3d.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let case = parse(&text, &path, &[]).unwrap();
        assert_eq!(case.dimension(), 3);
        assert_eq!(case.grid3().unwrap().cells, [163, 62, 40]);
        assert!(case.grid2().is_none());
        let sensors = &case.params(FLUID)["sensors"];
        assert_eq!(sensors.as_array().unwrap().len(), 48);
        assert_eq!(sensors[16]["y"], 1.23);
        let moved: Vec<String> = case.connections().iter().map(|c| c.to.clone()).collect();
        assert!(
            moved.contains(&"mapper.solid_tetrahedra".to_string()),
            "{moved:?}"
        );
        assert!(!moved.iter().any(|m| m.contains("triangles")), "{moved:?}");
        let a1 = Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/a1.toml");
        let case2 = parse(&std::fs::read_to_string(&a1).unwrap(), &a1, &[]).unwrap();
        assert_eq!(case2.dimension(), 2);
        assert!(case2.params(FLUID)["sensors"][0].get("y").is_none());
        let err = |set: &[&str]| {
            let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
            parse(&text, &path, &set).unwrap_err().to_string()
        };
        let off = text.replacen("y = 0.04\n", "y = 3.0\n", 1);
        let e = parse(&off, &path, &[]).unwrap_err().to_string();
        assert!(e.contains("sensors[0].y") && e.contains("outside"), "{e}");
        let none = text.replacen("y = 0.04\n", "", 1);
        let e = parse(&none, &path, &[]).unwrap_err().to_string();
        assert!(
            e.contains("sensors[0].y") && e.contains("needs a `y`"),
            "{e}"
        );
        let e = err(&["solid.extrusion.y_max=2.6"]);
        assert!(e.contains("solid.extrusion.y_max"), "{e}");
        let e = err(&["grid.ny=0"]);
        assert!(e.contains("grid") && e.contains("at least 1 cell"), "{e}");
        let no_y = text.replace("y_min = 0.0\ny_max = 2.46\n", "");
        let e = parse(&no_y, &path, &[]).unwrap_err().to_string();
        assert!(e.contains("`y_min` is missing"), "{e}");
    }
}
