fn main() -> std::process::ExitCode {
    schemas::bus::component_main("fluid", fluid_node::FluidModel::new)
}
