fn main() -> std::process::ExitCode {
    schemas::bus::component_main(schemas::roles::MAPPER, mapper_node::Mapper::new)
}
