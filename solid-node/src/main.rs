fn main() -> std::process::ExitCode {
    schemas::bus::component_main("solid", solid_node::SolidModel::new)
}
