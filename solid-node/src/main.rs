fn main() -> std::process::ExitCode {
    schemas::bus::component_main(schemas::roles::SOLID, solid_node::SolidModel::new)
}
