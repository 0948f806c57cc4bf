//! The derived channels of `run.mcap` that let Foxglove show a run: the fluid fields on the
//! grid as `foxglove.Grid` (`/foxglove/fluid`), the rockfill mesh as `foxglove.SceneUpdate`
//! with one `TriangleListPrimitive` (`/foxglove/solid`). JSON-encoded (message encoding
//! `json`, schema encoding `jsonschema`); `bytes` fields are base64 strings, Foxglove's JSON
//! convention, declared with `"contentEncoding": "base64"` in the schema.
//!
//! Both live in the frame `flume`, the 2D section standing in the x-z plane of the 3D view:
//! a point (x, z) of the model is (x, 0, z) in Foxglove, z up. The grid's own x-y plane is
//! turned into x-z by its pose (+90 degrees about x).

use base64::Engine as _;
use schemas::grid::Grid2;
use schemas::vars::{fluid, solid};
use schemas::{IndexField, Location, Value};
use serde_json::json;
use std::collections::BTreeMap;

pub const FLUID_TOPIC: &str = "/foxglove/fluid";
pub const SOLID_TOPIC: &str = "/foxglove/solid";
/// The frame both channels are drawn in.
pub const FRAME_ID: &str = "flume";

/// The fluid fields a frame carries, in this order, as 32-bit floats: water pressure \[Pa\],
/// porosity n \[1\], wet fraction f \[1\], magnitude of the (Darcy) velocity [m/s]. A field the
/// run does not have is left out of `fields`.
pub const GRID_LAYERS: [&str; 4] = ["pressure", "porosity", "wet_fraction", "velocity_magnitude"];

/// The fluid variables a frame is built from.
pub const FLUID_VARIABLES: [&str; 4] = [
    fluid::PRESSURE,
    fluid::POROSITY,
    fluid::WET_FRACTION,
    fluid::VELOCITY,
];
/// The solid variables a frame is built from.
pub const SOLID_VARIABLES: [&str; 3] = [solid::NODES, solid::TRIANGLES, solid::DISPLACEMENT];
/// The same in 3D, whose mesh is tetrahedra (the frame shows its surface).
pub const SOLID_VARIABLES_3D: [&str; 3] = [solid::NODES, solid::TETRAHEDRA, solid::DISPLACEMENT];

/// The solid variables of a frame in a case of `dimension` 2 or 3.
pub fn solid_variables(dimension: usize) -> &'static [&'static str] {
    if dimension == 3 {
        &SOLID_VARIABLES_3D
    } else {
        &SOLID_VARIABLES
    }
}

/// A 3D solid's frame fields with its tetrahedra replaced by their boundary triangles (the
/// rockfill's surface), which [`solid_scene`] draws as it draws a 2D mesh; the nodal fields
/// keep the surface's nodes only (an interior node would only lengthen the frame).
pub fn surface_of(fields: BTreeMap<String, Value>) -> BTreeMap<String, Value> {
    surface_cached(fields, &mut None)
}

/// The boundary of the last tetrahedral mesh a frame drew, by its version and size.
#[derive(Debug, Clone)]
pub struct SurfaceCache {
    mesh_version: u64,
    tetrahedra: usize,
    triangles: IndexField,
}

/// [`surface_of`], finding the boundary once per mesh: a mesh of the version and size of
/// the cached one (a rigid body, or one not remeshed since) has its surface.
pub fn surface_cached(
    mut fields: BTreeMap<String, Value>,
    cache: &mut Option<SurfaceCache>,
) -> BTreeMap<String, Value> {
    let Some(Value::Indices(tets)) = fields.remove(solid::TETRAHEDRA) else {
        return fields;
    };
    let hit = cache
        .as_ref()
        .filter(|c| c.mesh_version == tets.mesh_version && c.tetrahedra == tets.data.len());
    let mut surface = match hit {
        Some(c) => c.triangles.clone(),
        None => {
            let triangles = crate::section3d::boundary_triangles(&tets);
            *cache = Some(SurfaceCache {
                mesh_version: tets.mesh_version,
                tetrahedra: tets.data.len(),
                triangles: triangles.clone(),
            });
            triangles
        }
    };
    let Some(n) = fields
        .get(solid::NODES)
        .and_then(Value::as_field)
        .map(|f| f.entries())
    else {
        return fields;
    };
    // New index of each node on the surface, in node order.
    let mut renumber = vec![u32::MAX; n];
    for &i in &surface.data {
        if let Some(r) = renumber.get_mut(i as usize) {
            *r = 0;
        }
    }
    let mut kept = Vec::new();
    for (i, r) in renumber.iter_mut().enumerate() {
        if *r == 0 {
            *r = kept.len() as u32;
            kept.push(i);
        }
    }
    if surface.data.iter().any(|&i| i as usize >= n) {
        return fields;
    }
    for i in &mut surface.data {
        *i = renumber[*i as usize];
    }
    for name in [solid::NODES, solid::DISPLACEMENT] {
        if let Some(Value::Field(f)) = fields.get_mut(name) {
            let c = f.components as usize;
            if f.entries() == n && c > 0 {
                f.data = kept
                    .iter()
                    .flat_map(|&k| f.data[c * k..c * (k + 1)].to_vec())
                    .collect();
            }
        }
    }
    fields.insert(solid::TRIANGLES.into(), Value::Indices(surface));
    fields
}

/// `foxglove.NumericType` FLOAT32.
const FLOAT32: u32 = 7;

const TIME: &str = r#"{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}}"#;
const VECTOR3: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}}"#;
const QUATERNION: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}"#;
const COLOR: &str = r#"{"type":"object","properties":{"r":{"type":"number"},"g":{"type":"number"},"b":{"type":"number"},"a":{"type":"number"}}}"#;

/// JSON Schema of `foxglove.Grid` (the fields of Foxglove's message schema).
pub fn grid_schema() -> String {
    format!(
        r#"{{"title":"foxglove.Grid","description":"A 2D grid of data","type":"object","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"pose":{{"type":"object","properties":{{"position":{VECTOR3},"orientation":{QUATERNION}}}}},"column_count":{{"type":"integer","minimum":0}},"cell_size":{{"type":"object","properties":{{"x":{{"type":"number"}},"y":{{"type":"number"}}}}}},"row_stride":{{"type":"integer","minimum":0}},"cell_stride":{{"type":"integer","minimum":0}},"fields":{{"type":"array","items":{{"type":"object","properties":{{"name":{{"type":"string"}},"offset":{{"type":"integer","minimum":0}},"type":{{"type":"integer"}}}}}}}},"data":{{"type":"string","contentEncoding":"base64"}}}}}}"#
    )
}

/// JSON Schema of `foxglove.SceneUpdate`, with the primitives this log uses (triangles).
pub fn scene_schema() -> String {
    let pose = format!(
        r#"{{"type":"object","properties":{{"position":{VECTOR3},"orientation":{QUATERNION}}}}}"#
    );
    let empty = r#"{"type":"array","items":{"type":"object"}}"#;
    format!(
        r#"{{"title":"foxglove.SceneUpdate","description":"An update to the entities displayed in a 3D scene","type":"object","properties":{{"deletions":{{"type":"array","items":{{"type":"object","properties":{{"timestamp":{TIME},"type":{{"type":"integer"}},"id":{{"type":"string"}}}}}}}},"entities":{{"type":"array","items":{{"type":"object","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"id":{{"type":"string"}},"lifetime":{TIME},"frame_locked":{{"type":"boolean"}},"metadata":{{"type":"array","items":{{"type":"object","properties":{{"key":{{"type":"string"}},"value":{{"type":"string"}}}}}}}},"arrows":{empty},"cubes":{empty},"spheres":{empty},"cylinders":{empty},"lines":{empty},"triangles":{{"type":"array","items":{{"type":"object","properties":{{"pose":{pose},"points":{{"type":"array","items":{VECTOR3}}},"color":{COLOR},"colors":{{"type":"array","items":{COLOR}}},"indices":{{"type":"array","items":{{"type":"integer","minimum":0}}}}}}}}}},"texts":{empty},"models":{empty}}}}}}}}}}}"#
    )
}

/// `{sec, nsec}` of a simulated time \[s\] (the messages carry simulated time; the log time
/// of a message is the wall-clock moment it was written, as for every channel).
pub fn timestamp(t: f64) -> serde_json::Value {
    let t = if t.is_finite() { t.max(0.0) } else { 0.0 };
    let mut sec = t.floor() as u64;
    let mut nsec = ((t - t.floor()) * 1e9).round() as u64;
    if nsec >= 1_000_000_000 {
        sec += 1;
        nsec -= 1_000_000_000;
    }
    json!({"sec": sec, "nsec": nsec})
}

/// The pose turning the grid's x-y plane into the section's x-z plane, corner at
/// (x_min, 0, z_min).
fn grid_pose(grid: &Grid2) -> serde_json::Value {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    json!({
        "position": {"x": grid.origin[0], "y": 0.0, "z": grid.origin[1]},
        "orientation": {"x": h, "y": 0.0, "z": 0.0, "w": h},
    })
}

fn cell_field<'a>(
    fields: &'a BTreeMap<String, Value>,
    name: &str,
    cells: usize,
    components: u32,
) -> Option<&'a [f64]> {
    let f = fields.get(name)?.as_field()?;
    (f.location == Location::GridCells && f.components == components && f.entries() == cells)
        .then_some(f.data.as_slice())
}

/// A `foxglove.Grid` of the fluid at simulated time `t` from the fluid variables of
/// [`FLUID_VARIABLES`] (cell fields, index i + nx j, bottom row first, which is the Grid's
/// row order). None when none of them is there.
pub fn fluid_grid(
    grid: &Grid2,
    t: f64,
    fields: &BTreeMap<String, Value>,
) -> Option<serde_json::Value> {
    let cells = grid.cells[0] * grid.cells[1];
    let mut layers: Vec<(&str, Vec<f32>)> = Vec::new();
    for name in ["pressure", "porosity", "wet_fraction"] {
        if let Some(d) = cell_field(fields, name, cells, 1) {
            layers.push((name, d.iter().map(|v| *v as f32).collect()));
        }
    }
    if let Some(d) = cell_field(fields, "velocity", cells, 2) {
        let speed = d.chunks_exact(2).map(|u| u[0].hypot(u[1]) as f32).collect();
        layers.push(("velocity_magnitude", speed));
    }
    if layers.is_empty() {
        return None;
    }
    let cell_stride = 4 * layers.len();
    let mut data = Vec::with_capacity(cells * cell_stride);
    for c in 0..cells {
        for (_, v) in &layers {
            data.extend_from_slice(&v[c].to_le_bytes());
        }
    }
    let fields_json: Vec<serde_json::Value> = layers
        .iter()
        .enumerate()
        .map(|(k, (name, _))| json!({"name": name, "offset": 4 * k, "type": FLOAT32}))
        .collect();
    Some(json!({
        "timestamp": timestamp(t),
        "frame_id": FRAME_ID,
        "pose": grid_pose(grid),
        "column_count": grid.cells[0],
        "cell_size": {
            "x": grid.spacing[0],
            "y": grid.spacing[1],
        },
        "row_stride": cell_stride * grid.cells[0],
        "cell_stride": cell_stride,
        "fields": fields_json,
        "data": base64::engine::general_purpose::STANDARD.encode(&data),
    }))
}

/// Colour of a node displaced by `d` \[m\]: rock grey-brown at rest, red at and beyond the
/// failure threshold (a node counts as failed there, docs/MODEL.md section 4), linear between.
pub fn displacement_colour(d: f64, failure_threshold: f64) -> [f64; 4] {
    let s = if failure_threshold > 0.0 {
        (d / failure_threshold).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mix = |a: f64, b: f64| ((a + (b - a) * s) * 1000.0).round() / 1000.0;
    [mix(0.62, 0.85), mix(0.56, 0.10), mix(0.48, 0.10), 1.0]
}

/// A `foxglove.SceneUpdate` with the rockfill mesh at simulated time `t`: one entity
/// `rockfill`, one indexed triangle list, vertices coloured by the magnitude of their
/// displacement against `failure_threshold` \[m\]. None without nodes and triangles.
pub fn solid_scene(
    t: f64,
    fields: &BTreeMap<String, Value>,
    failure_threshold: f64,
) -> Option<serde_json::Value> {
    let nodes = fields.get("nodes")?.as_field()?;
    let triangles = fields.get("triangles")?.as_indices()?;
    // (x, z) of a 2D section or (x, y, z) of a 3D body's surface.
    let dim = nodes.components as usize;
    if !(dim == 2 || dim == 3) || triangles.components != 3 {
        return None;
    }
    let n = nodes.entries();
    if triangles.data.iter().any(|i| *i as usize >= n) {
        return None;
    }
    let displacement = fields
        .get("displacement")
        .and_then(Value::as_field)
        .filter(|d| d.components as usize == dim && d.entries() == n);
    // Positions to 0.1 mm and colours to 1/1000 keep the JSON short; a viewer needs no more.
    let mm10 = |v: f64| (v * 1e4).round() / 1e4;
    let points: Vec<serde_json::Value> = nodes
        .data
        .chunks_exact(dim)
        .map(|p| match p {
            [x, z] => json!({"x": mm10(*x), "y": 0.0, "z": mm10(*z)}),
            _ => json!({"x": mm10(p[0]), "y": mm10(p[1]), "z": mm10(p[2])}),
        })
        .collect();
    let rest = displacement_colour(0.0, failure_threshold);
    let node_colours: Vec<[f64; 4]> = (0..n)
        .map(|k| {
            let d = displacement.map_or(0.0, |d| {
                d.data[dim * k..dim * (k + 1)]
                    .iter()
                    .map(|v| v * v)
                    .sum::<f64>()
                    .sqrt()
            });
            displacement_colour(d, failure_threshold)
        })
        .collect();
    // Per-vertex colours only when some node has moved; otherwise the one colour.
    let colors: Vec<serde_json::Value> = if node_colours.iter().all(|c| *c == rest) {
        Vec::new()
    } else {
        node_colours
            .iter()
            .map(|[r, g, b, a]| json!({"r": r, "g": g, "b": b, "a": a}))
            .collect()
    };
    let [r, g, b, a] = rest;
    let identity = json!({
        "position": {"x": 0.0, "y": 0.0, "z": 0.0},
        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
    });
    Some(json!({
        "deletions": [],
        "entities": [{
            "timestamp": timestamp(t),
            "frame_id": FRAME_ID,
            "id": "rockfill",
            "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": false,
            "metadata": [
                {"key": "time_s", "value": format!("{t}")},
                {"key": "colour", "value": format!("displacement magnitude, red at the failure threshold {failure_threshold} m")},
            ],
            "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [],
            "triangles": [{
                "pose": identity,
                "points": points,
                "color": {"r": r, "g": g, "b": b, "a": a},
                "colors": colors,
                "indices": triangles.data,
            }],
            "texts": [], "models": [],
        }],
    }))
}

/// JSON Schema of `/report/timeseries` with one number property per quantity, so that
/// Foxglove's Plot panel offers them (a head `head_x2.20_m` is the path
/// `/report/timeseries."head_x2.20_m"`, quoted because of its dot).
pub fn timeseries_schema(sensor_names: &[String], has_inflow: bool) -> String {
    let mut props = serde_json::Map::new();
    let number = || json!({"type": "number"});
    props.insert("time_s".into(), number());
    for n in sensor_names {
        props.insert(format!("head_{n}_m"), number());
    }
    for k in crate::report::SERIES_QUANTITIES {
        props.insert(k.into(), number());
    }
    if has_inflow {
        props.insert(crate::report::INFLOW_DISCHARGE_COLUMN.into(), number());
    }
    json!({
        "title": "dam.Timeseries",
        "description": "bottom pressure heads [m], advance of failure B [m] (of the toe's failed region, and failed_anywhere_m of any failed node), water balance [m3/m], solid kinetic energy [J/m] after each coupling step, at simulated time time_s [s]; a quantity the run does not report is absent",
        "type": "object",
        "properties": props,
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use schemas::{Field, IndexField};

    fn grid() -> Grid2 {
        Grid2::new([-1.0, 0.0], [1.0, 0.5], [4, 2]).unwrap()
    }

    #[test]
    fn grid_carries_the_fields_as_little_endian_floats_in_the_model_cell_order() {
        let cells = |d: Vec<f64>| Value::Field(Field::scalar(Location::GridCells, 0, d));
        let mut f = BTreeMap::new();
        f.insert(
            "pressure".to_string(),
            cells((0..8).map(|i| 100.0 * i as f64).collect()),
        );
        f.insert("wet_fraction".to_string(), cells(vec![0.5; 8]));
        let mut vel = vec![0.0; 16];
        vel[2 * 5] = 3.0;
        vel[2 * 5 + 1] = -4.0;
        f.insert(
            "velocity".to_string(),
            Value::Field(Field::vector(Location::GridCells, 0, 2, vel)),
        );
        // A field of the wrong length is left out, not misread.
        f.insert("porosity".to_string(), cells(vec![1.0; 7]));
        let g = fluid_grid(&grid(), 12.25, &f).unwrap();
        assert_eq!(g["timestamp"], json!({"sec": 12, "nsec": 250000000}));
        assert_eq!(g["frame_id"], "flume");
        assert_eq!(g["column_count"], 4);
        assert_eq!(g["cell_size"], json!({"x": 0.5, "y": 0.25}));
        assert_eq!(g["cell_stride"], 12);
        assert_eq!(g["row_stride"], 48);
        assert_eq!(
            g["fields"],
            json!([
                {"name": "pressure", "offset": 0, "type": 7},
                {"name": "wet_fraction", "offset": 4, "type": 7},
                {"name": "velocity_magnitude", "offset": 8, "type": 7},
            ])
        );
        assert_eq!(
            g["pose"]["position"],
            json!({"x": -1.0, "y": 0.0, "z": 0.0})
        );
        let data = base64::engine::general_purpose::STANDARD
            .decode(g["data"].as_str().unwrap())
            .unwrap();
        assert_eq!(data.len(), 8 * 12);
        let at = |cell: usize, off: usize| {
            f32::from_le_bytes(
                data[cell * 12 + off..cell * 12 + off + 4]
                    .try_into()
                    .unwrap(),
            )
        };
        // Cell (i = 1, j = 1) is index 5: second row (z from 0.25 m), second column.
        assert_eq!(at(5, 0), 500.0);
        assert_eq!(at(5, 4), 0.5);
        assert_eq!(at(5, 8), 5.0);
        assert_eq!(at(4, 8), 0.0);
    }

    #[test]
    fn scene_indexes_the_nodes_and_colours_failed_ones_red() {
        let mut f = BTreeMap::new();
        f.insert(
            "nodes".to_string(),
            Value::Field(Field::vector(
                Location::SolidNodes,
                3,
                2,
                vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0],
            )),
        );
        f.insert(
            "triangles".to_string(),
            Value::Indices(IndexField {
                location: Location::SolidTriangles,
                mesh_version: 3,
                components: 3,
                data: vec![0, 1, 2, 1, 3, 2],
            }),
        );
        f.insert(
            "displacement".to_string(),
            Value::Field(Field::vector(
                Location::SolidNodes,
                3,
                2,
                vec![0.0, 0.0, 0.0, 0.0, 0.03, 0.04, 0.0, 0.015],
            )),
        );
        let s = solid_scene(2.0, &f, 0.03).unwrap();
        let tri = &s["entities"][0]["triangles"][0];
        assert_eq!(tri["indices"], json!([0, 1, 2, 1, 3, 2]));
        assert_eq!(tri["points"][3], json!({"x": 1.0, "y": 0.0, "z": 1.0}));
        // |d| = 0.05 m > 0.03 m: red; node 3 half way.
        assert_eq!(
            tri["colors"][2],
            json!({"r": 0.85, "g": 0.1, "b": 0.1, "a": 1.0})
        );
        assert_eq!(
            tri["colors"][3],
            json!({"r": 0.735, "g": 0.33, "b": 0.29, "a": 1.0})
        );
        assert_eq!(tri["colors"][0], tri["color"]);
        // Nothing moved: the one colour, no per-vertex list.
        f.remove("displacement");
        let s = solid_scene(2.0, &f, 0.03).unwrap();
        assert_eq!(s["entities"][0]["triangles"][0]["colors"], json!([]));
        // A triangle naming a node that does not exist gives no scene.
        if let Some(Value::Indices(t)) = f.get_mut("triangles") {
            t.data[5] = 4;
        }
        assert!(solid_scene(2.0, &f, 0.03).is_none());
    }

    #[test]
    fn schemas_are_json_and_declare_the_grid_data_base64() {
        let g: serde_json::Value = serde_json::from_str(&grid_schema()).unwrap();
        assert_eq!(g["title"], "foxglove.Grid");
        assert_eq!(g["properties"]["data"]["contentEncoding"], "base64");
        let s: serde_json::Value = serde_json::from_str(&scene_schema()).unwrap();
        assert_eq!(s["title"], "foxglove.SceneUpdate");
        let t: serde_json::Value =
            serde_json::from_str(&timeseries_schema(&["x2.20".to_string()], false)).unwrap();
        assert_eq!(t["properties"]["head_x2.20_m"]["type"], "number");
    }

    #[test]
    fn a_3d_frame_draws_the_surface_with_its_own_nodes_only() {
        use schemas::{Field, IndexField};
        // Two tetrahedra sharing the face (1, 2, 3), plus a node no element uses.
        let nodes = vec![
            0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 9.0, 9.0,
            9.0,
        ];
        let mut fields = BTreeMap::new();
        fields.insert(
            solid::NODES.to_string(),
            Value::Field(Field::vector(Location::SolidNodes, 0, 3, nodes.clone())),
        );
        fields.insert(
            solid::DISPLACEMENT.to_string(),
            Value::Field(Field::vector(Location::SolidNodes, 0, 3, vec![0.0; 18])),
        );
        fields.insert(
            solid::TETRAHEDRA.to_string(),
            Value::Indices(IndexField {
                location: Location::SolidTetrahedra,
                mesh_version: 0,
                components: 4,
                data: vec![0, 1, 2, 3, 1, 4, 2, 3],
            }),
        );
        let mut cache = None;
        let first = surface_cached(fields.clone(), &mut cache);
        // The second frame of the same mesh takes its surface from the cache, the same.
        assert!(cache.is_some());
        assert_eq!(surface_cached(fields.clone(), &mut cache), first);
        let s = surface_of(fields);
        assert_eq!(s, first);
        let tris = s[solid::TRIANGLES].as_indices().unwrap();
        assert_eq!(tris.data.len(), 6 * 3, "the shared face is inside");
        let kept = s[solid::NODES].as_field().unwrap();
        assert_eq!(kept.entries(), 5, "the unused node is left out");
        assert_eq!(&kept.data[12..15], &[1.0, 1.0, 1.0]);
        assert!(tris.data.iter().all(|&i| i < 5));
        let scene = solid_scene(0.0, &s, 0.03).expect("a scene");
        let points = scene["entities"][0]["triangles"][0]["points"]
            .as_array()
            .unwrap();
        assert_eq!(points.len(), 5);
        assert_eq!(points[4]["y"], 1.0);
    }
}
