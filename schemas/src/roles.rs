//! The roles of the coupled model: the name a component serves under
//! (`dam/<run>/<role>/rpc`), its section of a case file (`[fluid]`, ...) and its prefix in a
//! connection (`fluid.pressure`). One definition for the orchestrator, the built-in
//! components and the tests.

/// The porous Navier-Stokes flow with a free surface, on the fixed grid.
pub const FLUID: &str = "fluid";
/// The rockfill body (PFEM), on its moving triangle mesh.
pub const SOLID: &str = "solid";
/// The transfer of fields between the fluid grid and the solid mesh.
pub const MAPPER: &str = "mapper";

/// The upstream discharge Q(t), optional: a component of the user's (an FMU or a program on
/// the bus) whose output the orchestrator hands to the fluid at each coupling step, in place
/// of the case's hydrograph. This project has no component of its own for it.
pub const INFLOW: &str = "inflow";

/// Every role this project has a component for, in the order the orchestrator starts them (alphabetical, as its maps by role
/// iterate).
pub const ALL: [&str; 3] = [FLUID, MAPPER, SOLID];

/// Every role a case may have: the built-in ones and [`INFLOW`] (alphabetical).
pub const ALL_WITH_OPTIONAL: [&str; 4] = [FLUID, INFLOW, MAPPER, SOLID];
