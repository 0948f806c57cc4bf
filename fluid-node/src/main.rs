fn main() -> std::process::ExitCode {
    schemas::bus::component_main(schemas::roles::FLUID, fluid_node::FluidModel::new)
}
