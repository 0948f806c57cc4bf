//! What the component tests in 2D and 3D share: a started mapper and its node field.

use mapper_node::Mapper;
use schemas::{Call, Component, Field, Location, Value};

/// A mapper component instantiated with `params` and initialised over 0-10 s.
pub fn started(params: serde_json::Value) -> Component<Mapper> {
    let mut c = Component::new(Mapper::new());
    c.call(Call::Instantiate { params }).unwrap();
    c.call(Call::EnterInitialization {
        start_time: 0.0,
        stop_time: 10.0,
    })
    .unwrap();
    c
}

/// The solid's node positions (`dimension` coordinates a node) of mesh version `version`.
pub fn node_field(version: u64, dimension: u32, nodes: &[f64]) -> Value {
    Value::Field(Field::vector(
        Location::SolidNodes,
        version,
        dimension,
        nodes.to_vec(),
    ))
}
