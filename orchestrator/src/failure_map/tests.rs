//! The failure map drawn, written as files and animated.

use super::animation::{MapSettings, MapWriter};
use super::png::png_bytes;
use super::*;
use schemas::{Field, IndexField};

/// A 2 x 1 m block of 4 x 2 squares (two triangles each), whose top right node has
/// moved 5 cm (over the 3 cm threshold) and the node beside it 1 cm: the first is drawn
/// in the failed colour, the second and a node at rest are not; the initial toe and B
/// are given.
#[test]
fn a_failed_node_is_drawn_in_the_failed_colour() {
    let (nx, nz) = (4usize, 2usize);
    let mut nodes = Vec::new();
    for j in 0..=nz {
        for i in 0..=nx {
            nodes.extend_from_slice(&[0.5 * i as f64, 0.5 * j as f64]);
        }
    }
    let node = |i: usize, j: usize| (i + (nx + 1) * j) as u32;
    let mut triangles = Vec::new();
    for j in 0..nz {
        for i in 0..nx {
            triangles.extend_from_slice(&[node(i, j), node(i + 1, j), node(i + 1, j + 1)]);
            triangles.extend_from_slice(&[node(i, j), node(i + 1, j + 1), node(i, j + 1)]);
        }
    }
    let mut displacement = vec![0.0; nodes.len()];
    let failed = node(nx, nz) as usize;
    let moved = node(nx - 1, nz) as usize;
    displacement[2 * failed] = 0.03;
    displacement[2 * failed + 1] = -0.04;
    displacement[2 * moved] = 0.01;
    for (k, d) in displacement.iter().enumerate() {
        nodes[k] += d;
    }
    let mut solid = BTreeMap::new();
    solid.insert(
        "nodes".into(),
        Value::Field(Field::vector(Location::SolidNodes, 1, 2, nodes)),
    );
    solid.insert(
        "triangles".into(),
        Value::Indices(IndexField {
            location: Location::SolidTriangles,
            mesh_version: 1,
            components: 3,
            data: triangles,
        }),
    );
    solid.insert(
        "displacement".into(),
        Value::Field(Field::vector(Location::SolidNodes, 1, 2, displacement)),
    );
    let grid = Grid2::new([-1.0, 0.0], [3.0, 2.0], [40, 20]).unwrap();
    let mut fluid = BTreeMap::new();
    // Water up to z = 1.2 m everywhere.
    let mut wet: Vec<f64> = (0..grid.cells[0] * grid.cells[1])
        .map(|c| if (c / grid.cells[0]) < 12 { 1.0 } else { 0.0 })
        .collect();
    // A trace in the air above the water and the block (cell x = 0.2 .. 0.3, z = 1.2 ..
    // 1.3 m), as the advection leaves: drawn as a dot, not as water.
    wet[12 + grid.cells[0] * 12] = 1e-9;
    fluid.insert(
        "wet_fraction".into(),
        Value::Field(Field::scalar(Location::GridCells, 0, wet)),
    );
    let frame = MapFrame {
        case: "block",
        time: 12.5,
        grid: Some(&grid),
        fluid: &fluid,
        solid: &solid,
        failure_threshold: 0.03,
        x_toe: Some(2.0),
        advance_of_failure: Some(0.5),
    };
    let (rgb, (w, h), drawn) = render_rgb(&frame, WIDTH).unwrap();
    let pixel = |(x, y): (i32, i32)| {
        assert!(
            x >= 0 && y >= 0 && (x as u32) < w && (y as u32) < h,
            "{x} {y}"
        );
        let k = 3 * (y as usize * w as usize + x as usize);
        RGBColor(rgb[k], rgb[k + 1], rgb[k + 2])
    };
    assert_eq!(pixel(drawn.node_pixels[failed]), FAILED);
    assert_ne!(pixel(drawn.node_pixels[moved]), FAILED);
    assert_ne!(pixel(drawn.node_pixels[node(1, 1) as usize]), FAILED);
    // The trace: one grey dot at its cell's centre, the rest of the cell left white (a cell
    // is about 27 px wide: 6 px off the centre is inside it).
    assert_eq!(drawn.trace_pixels.len(), 1);
    let (cx, cy) = drawn.trace_pixels[0];
    assert_eq!(pixel((cx, cy)), TRACE_DOT);
    for (ox, oy) in [(6, 0), (-6, 0), (0, -6), (6, -6)] {
        assert_eq!(pixel((cx + ox, cy + oy)), WHITE, "{ox} {oy}");
    }
    // A wet fraction's shade: a trace and a dry cell none, then its quarter.
    assert_eq!(
        [0.0, 1e-9, 0.001, 0.25, 0.26, 0.9, 1.2, f64::NAN].map(water_shade),
        [0, 0, 1, 1, 2, 4, 4, 0]
    );
    // The SVG and PNG files.
    let dir = tempfile::tempdir().unwrap();
    write_map(dir.path(), &frame).unwrap();
    let svg = std::fs::read_to_string(dir.path().join("failure_12.5s.svg")).unwrap();
    assert!(svg.contains("B = 0.50 m"), "the SVG names B");
    let png = std::fs::read(dir.path().join("failure_12.5s.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    assert_eq!(png, png_bytes(&rgb, (w, h)).unwrap());
    // The animation: two frames a simulated second apart.
    let mut writer = MapWriter::start(MapSettings {
        dir: dir.path().to_path_buf(),
        case: "block".into(),
        grid: Some(grid),
        failure_threshold: 0.03,
        x_toe: Some(2.0),
        step_ends: vec![13.5],
    });
    for t in [12.5, 13.0, 13.5] {
        writer.frame(t, &fluid, &solid, Some(0.5));
    }
    writer.finish().unwrap();
    let gif = std::fs::read(dir.path().join("run.gif")).unwrap();
    assert_eq!(&gif[..6], b"GIF89a");
    assert!(dir.path().join("failure_13.5s.png").exists());
}

#[test]
fn the_contour_of_a_flat_surface_is_level() {
    let g = Grid2::new([0.0, 0.0], [1.0, 1.0], [10, 10]).unwrap();
    let f: Vec<f64> = (0..100)
        .map(|c| if c / 10 < 4 { 1.0 } else { 0.0 })
        .collect();
    let s = contour(&f, &g, 0.5);
    assert_eq!(s.len(), 9);
    // Between the centres of rows 3 and 4 (z = 0.35, 0.45): half way, at 0.4 m.
    assert!(s
        .iter()
        .all(|(a, b)| (a.1 - 0.4).abs() < 1e-12 && (b.1 - 0.4).abs() < 1e-12));
}
