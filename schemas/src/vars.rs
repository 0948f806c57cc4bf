//! The names of the variables the coupling loop moves and reads (docs/VARIABLES.md), one
//! module per role. A component may offer more; these are the ones the orchestrator, the
//! built-in components and the tests must spell alike.
//!
//! Volumes and flows: m3/m and m3/s/m (per metre of width) in 2D, m3 and m3/s in 3D; a
//! vector field has D components (the grid's dimension, [`crate::Model::components`]).

/// Variables of the role [`crate::roles::FLUID`].
pub mod fluid {
    /// Input: n per cell \[1\].
    pub const POROSITY: &str = "porosity";
    /// Output: water pressure per cell, 0 in the air \[Pa\].
    pub const PRESSURE: &str = "pressure";
    /// Output: the drag D(u) per unit volume, (x, z) per cell in 2D, (x, y, z) in 3D [N/m3].
    pub const DARCY_FORCE: &str = "darcy_force";
    /// Output: cell-centred Darcy velocity, D components [m/s].
    pub const VELOCITY: &str = "velocity";
    /// Output: water fraction of each cell \[1\].
    pub const WET_FRACTION: &str = "wet_fraction";
    /// Output: bottom pressure head at each sensor \[m\].
    pub const SENSOR_HEADS: &str = "sensor_heads";
    /// Output: cumulative inflow [m3/m].
    pub const INFLOW_VOLUME: &str = "inflow_volume";
    /// Output: cumulative outflow [m3/m].
    pub const OUTFLOW_VOLUME: &str = "outflow_volume";
    /// Output: water stored in the domain [m3/m].
    pub const STORED_VOLUME: &str = "stored_volume";
    /// Output: relative error of the water balance \[1\].
    pub const WATER_BALANCE_ERROR: &str = "water_balance_error";
    /// Input: the discharge of the whole flume at the inlet, in place of the hydrograph
    /// once set [m3/s].
    pub const INFLOW_DISCHARGE: &str = "inflow_discharge";
}

/// Variables of the role [`crate::roles::INFLOW`].
pub mod inflow {
    /// Output: the discharge of the whole flume at the inlet [m3/s].
    pub const DISCHARGE: &str = "discharge";
}

/// Variables of the role [`crate::roles::MAPPER`].
pub mod mapper {
    /// Input: the solid's node positions \[m\].
    pub const SOLID_NODES: &str = "solid_nodes";
    /// Input: the solid's triangles (node indices), 2D.
    pub const SOLID_TRIANGLES: &str = "solid_triangles";
    /// Input: the solid's tetrahedra (node indices), 3D.
    pub const SOLID_TETRAHEDRA: &str = "solid_tetrahedra";
    /// Input: the fluid's cell pressure \[Pa\].
    pub const FLUID_PRESSURE: &str = "fluid_pressure";
    /// Input: the fluid's cell drag [N/m3].
    pub const FLUID_DARCY_FORCE: &str = "fluid_darcy_force";
    /// Output: n per fluid cell \[1\].
    pub const POROSITY: &str = "porosity";
    /// Output: pressure at the solid's nodes \[Pa\].
    pub const NODE_PRESSURE: &str = "node_pressure";
    /// Output: drag at the solid's nodes [N/m3].
    pub const NODE_DARCY_FORCE: &str = "node_darcy_force";
}

/// Variables of the role [`crate::roles::SOLID`].
pub mod solid {
    /// Input: water pressure at the nodes \[Pa\].
    pub const NODE_PRESSURE: &str = "node_pressure";
    /// Input: drag at the nodes [N/m3].
    pub const NODE_DARCY_FORCE: &str = "node_darcy_force";
    /// Output: current node positions \[m\].
    pub const NODES: &str = "nodes";
    /// Output: current triangles (node indices), 2D.
    pub const TRIANGLES: &str = "triangles";
    /// Output: current tetrahedra (node indices), 3D.
    pub const TETRAHEDRA: &str = "tetrahedra";
    /// Output: node displacement from the initial position \[m\].
    pub const DISPLACEMENT: &str = "displacement";
    /// Output: node velocity [m/s].
    pub const VELOCITY: &str = "velocity";
    /// Output: effective pressure p'_s at the nodes \[Pa\].
    pub const EFFECTIVE_PRESSURE: &str = "effective_pressure";
    /// Output: apparent viscosity per triangle [Pa s].
    pub const APPARENT_VISCOSITY: &str = "apparent_viscosity";
    /// Output: 1 where a triangle has yielded.
    pub const YIELDED: &str = "yielded";
    /// Output: the advance of failure B \[m\] (docs/MODEL.md section 4).
    pub const ADVANCE_OF_FAILURE: &str = "advance_of_failure";
    /// Output: B from the highest failed node anywhere \[m\].
    pub const FAILED_ANYWHERE: &str = "failed_anywhere";
    /// Output: kinetic energy [J/m].
    pub const KINETIC_ENERGY: &str = "kinetic_energy";
    /// Output: depth of the failure normal to the initial face \[m\].
    pub const FAILURE_DEPTH: &str = "failure_depth";
    /// Output: area that moved [m2/m].
    pub const FAILED_AREA: &str = "failed_area";
    /// Output: the toe's runout \[m\].
    pub const TOE_ADVANCE: &str = "toe_advance";
    /// Output: the number of failed nodes.
    pub const FAILED_NODES: &str = "failed_nodes";
    /// Output: steps of the last `do_step` that took the lagged-yield-stress fallback.
    pub const FALLBACKS: &str = "fallbacks";
    /// Output: pieces the last `do_step` was split into (implicit sub-steps; 1: none).
    pub const SUBSTEPS: &str = "substeps";
    /// Output: the attempt of the nonlinear solve that answered the last `do_step` (its last
    /// sub-step), as an index into [`ANSWER_NAMES`]; -1 before the first step or where no
    /// nonlinear solve is made (the rigid body).
    pub const ANSWERED_BY: &str = "answered_by";
    /// The names of the solid's nonlinear attempts, in the order of [`ANSWERED_BY`]'s index.
    pub const ANSWER_NAMES: [&str; 7] = [
        "ldlt",
        "newton",
        "adaptive",
        "lagged",
        "picard",
        "exact",
        "continuation",
    ];
}
