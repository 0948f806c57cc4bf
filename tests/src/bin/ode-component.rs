//! The linear-ODE test component on the bus (see the `tests` library).
fn main() -> std::process::ExitCode {
    schemas::bus::component_main("ode", tests::OdeModel::new)
}
