fn main() -> std::process::ExitCode {
    schemas::bus::component_main("mapper", mapper_node::Mapper::new)
}
