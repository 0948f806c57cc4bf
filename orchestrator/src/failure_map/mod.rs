//! The failure map: the dam section at one time, drawn from the run's own fields. The solid
//! mesh coloured by the magnitude of its displacement, the failed nodes (displacement over
//! `solid.failure_threshold`, docs/MODEL.md section 4) marked in [`FAILED`], the outline of
//! the body at its initial position (its nodes moved back by their displacement), the
//! porous region and the water as the fluid sees them (cells with porosity under 1, wet
//! cells shaded by their wet fraction in quarters, the free surface as the wet fraction's
//! 0.5 contour), and B as the distance from the initial toe, in metres on both axes at one
//! scale.
//!
//! A cell whose wet fraction is above 0 but under [`TRACE`] is not water a reader should
//! see: the volume-of-fluid advection leaves round-off residue in cells the water has swept
//! or brushed (in A2.1's air above the reservoir and over the crest, 1e-12 to 1e-8, where
//! no cell of the flow has more than 1e-6 without a neighbour over one half). Shaded as the
//! first quarter of water, these read as drops in the air; they are drawn as small grey
//! dots, and the legend says what they are.
//!
//! Written as `plots/failure_<t>s.svg` and `.png` at the end of each discharge step and of
//! the run, and as the frames of `plots/run.gif`, on a thread of its own while the run goes
//! on ([`animation::MapWriter`]).

pub mod animation;
mod png;
#[cfg(test)]
mod tests;

use plotters::coord::Shift;
use plotters::prelude::*;
use schemas::grid::Grid2;
use schemas::{Location, Value};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// The colour of a failed node (no colour of the displacement scale comes near it).
pub const FAILED: RGBColor = RGBColor(230, 0, 0);
const WATER: RGBColor = RGBColor(30, 110, 230);
const FREE_SURFACE: RGBColor = RGBColor(0, 40, 150);
const POROUS: RGBColor = RGBColor(236, 226, 200);
/// The dot of a cell holding a trace of water (under [`TRACE`]).
pub const TRACE_DOT: RGBColor = RGBColor(120, 120, 120);
/// The wet fraction under which a cell's water is a trace (round-off residue of the
/// advection), not drawn as water: a film 1e-3 of a cell thick (20 um in 2 cm cells).
pub const TRACE: f64 = 1e-3;
/// Width of a map \[px\]; the height follows from the section's proportions.
pub const WIDTH: u32 = 1200;
/// Width of an animation frame \[px\].
pub const GIF_WIDTH: u32 = 800;

/// What one map is drawn from.
pub struct MapFrame<'a> {
    pub case: &'a str,
    /// Simulated time \[s\].
    pub time: f64,
    pub grid: Option<&'a Grid2>,
    /// Fluid cell fields: `porosity`, `wet_fraction` (others are not drawn).
    pub fluid: &'a BTreeMap<String, Value>,
    /// Solid fields: `nodes`, `triangles`, `displacement`.
    pub solid: &'a BTreeMap<String, Value>,
    /// \[m\]
    pub failure_threshold: f64,
    /// The initial downstream toe \[m\], when the solid has one.
    pub x_toe: Option<f64>,
    /// B at this time \[m\].
    pub advance_of_failure: Option<f64>,
}

/// The solid's geometry of one frame.
struct Mesh<'a> {
    nodes: &'a [f64],
    triangles: &'a [u32],
    /// |displacement| per node [m].
    moved: Vec<f64>,
    /// Node positions at the start: current minus displacement.
    initial: Vec<(f64, f64)>,
}

fn mesh<'a>(solid: &'a BTreeMap<String, Value>) -> Option<Mesh<'a>> {
    let nodes = solid.get("nodes")?.as_field()?;
    let triangles = solid.get("triangles")?.as_indices()?;
    if nodes.components != 2 || triangles.components != 3 {
        return None;
    }
    let n = nodes.entries();
    if triangles.data.iter().any(|i| *i as usize >= n) {
        return None;
    }
    let d = solid
        .get("displacement")
        .and_then(Value::as_field)
        .filter(|d| d.components == 2 && d.entries() == n);
    let (moved, initial) = (0..n)
        .map(|k| {
            let (x, z) = (nodes.data[2 * k], nodes.data[2 * k + 1]);
            match d {
                Some(d) => {
                    let (ux, uz) = (d.data[2 * k], d.data[2 * k + 1]);
                    (ux.hypot(uz), (x - ux, z - uz))
                }
                None => (0.0, (x, z)),
            }
        })
        .unzip();
    Some(Mesh {
        nodes: &nodes.data,
        triangles: &triangles.data[..triangles.data.len() / 3 * 3],
        moved,
        initial,
    })
}

/// The mesh's boundary: the edges that belong to one triangle only.
fn boundary_edges(triangles: &[u32]) -> Vec<(u32, u32)> {
    let mut count: HashMap<(u32, u32), u32> = HashMap::new();
    for t in triangles.chunks_exact(3) {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            *count.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    let mut edges: Vec<(u32, u32)> = count
        .into_iter()
        .filter(|(_, c)| *c == 1)
        .map(|(e, _)| e)
        .collect();
    edges.sort_unstable();
    edges
}

/// The displacement scale: light grey at rest through blue and green to yellow at `max`
/// (no red, kept for the failed nodes).
fn displacement_colour(d: f64, max: f64) -> RGBColor {
    const STOPS: [(f64, (f64, f64, f64)); 5] = [
        (0.0, (225.0, 225.0, 215.0)),
        (0.25, (120.0, 160.0, 215.0)),
        (0.5, (40.0, 130.0, 140.0)),
        (0.75, (100.0, 185.0, 80.0)),
        (1.0, (245.0, 220.0, 40.0)),
    ];
    let s = if max > 0.0 {
        (d / max).clamp(0.0, 1.0)
    } else {
        0.0
    };
    for w in STOPS.windows(2) {
        let ((s0, c0), (s1, c1)) = (w[0], w[1]);
        if s <= s1 {
            let f = (s - s0) / (s1 - s0);
            let mix = |a: f64, b: f64| (a + (b - a) * f).round() as u8;
            return RGBColor(mix(c0.0, c1.0), mix(c0.1, c1.1), mix(c0.2, c1.2));
        }
    }
    RGBColor(245, 220, 40)
}

/// The region drawn: the body (now and at the start) with a margin, and the water above it.
fn view(frame: &MapFrame<'_>, m: Option<&Mesh<'_>>) -> ((f64, f64), (f64, f64)) {
    let mut points: Vec<(f64, f64)> = Vec::new();
    if let Some(m) = m {
        points.extend(m.nodes.chunks_exact(2).map(|p| (p[0], p[1])));
        points.extend(m.initial.iter().copied());
    }
    points.retain(|(x, z)| x.is_finite() && z.is_finite());
    if points.is_empty() {
        match frame.grid {
            Some(g) => points.extend([(g.origin[0], g.origin[1]), (g.upper[0], g.upper[1])]),
            None => points.extend([(0.0, 0.0), (1.0, 1.0)]),
        }
    }
    let fold = |f: fn(&(f64, f64)) -> f64| {
        points
            .iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            })
    };
    let xs = fold(|p| p.0);
    let zs = fold(|p| p.1);
    let height = (zs.1 - zs.0).max(0.1);
    let x_pad = 0.15 * (xs.1 - xs.0).max(0.1);
    let mut x = (xs.0 - x_pad, xs.1 + x_pad);
    let mut z = (zs.0.min(0.0), zs.1 + 0.35 * height);
    if let Some(g) = frame.grid {
        x = (x.0.max(g.origin[0]), x.1.min(g.upper[0]));
        z = (z.0.max(g.origin[1]), z.1.min(g.upper[1]));
    }
    (x, z)
}

/// Image size \[px\] for a map `width` wide: the plot keeps one scale on both axes.
pub fn image_size(frame: &MapFrame<'_>, width: u32) -> (u32, u32) {
    let m = mesh(frame.solid);
    let ((x0, x1), (z0, z1)) = view(frame, m.as_ref());
    let plot_width = width.saturating_sub(LEFT + RIGHT) as f64;
    let plot_height = plot_width * (z1 - z0) / (x1 - x0).max(1e-9);
    (width, (plot_height.round() as u32 + TOP + BOTTOM).max(200))
}

const LEFT: u32 = 70;
const RIGHT: u32 = 30;
const TOP: u32 = 45;
const BOTTOM: u32 = 120;

/// The pixels of the solid's nodes on a drawn map (for tests and checks).
pub struct Drawn {
    pub node_pixels: Vec<(i32, i32)>,
    /// The centres of the cells drawn as a trace of water.
    pub trace_pixels: Vec<(i32, i32)>,
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// Draw the map of `frame` on `root`.
pub fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    frame: &MapFrame<'_>,
) -> Result<Drawn, String> {
    crate::fonts::register_fonts();
    let m = mesh(frame.solid);
    let ((x0, x1), (z0, z1)) = view(frame, m.as_ref());
    root.fill(&WHITE).map_err(err)?;
    let (width, _) = root.dim_in_pixel();
    let font = (width as f64 / 60.0).clamp(11.0, 20.0);
    let caption = format!(
        "{}: t = {:.1} s{}",
        frame.case,
        frame.time,
        frame
            .advance_of_failure
            .map(|b| format!(", B = {b:.3} m"))
            .unwrap_or_default()
    );
    let (main, legend) = root.split_vertically(root.dim_in_pixel().1 - BOTTOM + 40);
    let mut chart = ChartBuilder::on(&main)
        .caption(caption, ("sans-serif", font * 1.2))
        .margin_left(10)
        .margin_right(RIGHT)
        .margin_top(5)
        .x_label_area_size(40)
        .y_label_area_size(LEFT - 10)
        .build_cartesian_2d(x0..x1, z0..z1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x [m]")
        .y_desc("z [m]")
        .label_style(("sans-serif", font))
        .draw()
        .map_err(err)?;
    // The porous region and the water, from the fluid's cells in view.
    let cell_field = |name: &str, g: &Grid2| {
        frame
            .fluid
            .get(name)
            .and_then(Value::as_field)
            .filter(|f| {
                f.location == Location::GridCells
                    && f.components == 1
                    && f.data.len() == g.cells[0] * g.cells[1]
            })
            .map(|f| f.data.as_slice())
    };
    let mut traces: Vec<(f64, f64)> = Vec::new();
    if let Some(g) = frame.grid {
        let (dx, dz) = (g.spacing[0], g.spacing[1]);
        let cols = |a: f64, b: f64| {
            let i0 = ((a - g.origin[0]) / dx).floor().max(0.0) as usize;
            let i1 = (((b - g.origin[0]) / dx).ceil() as usize).min(g.cells[0]);
            i0..i1
        };
        let rows = {
            let j0 = ((z0 - g.origin[1]) / dz).floor().max(0.0) as usize;
            let j1 = (((z1 - g.origin[1]) / dz).ceil() as usize).min(g.cells[1]);
            j0..j1
        };
        // Runs of cells of one shade in a row are one rectangle (a short SVG).
        let runs = |level: &dyn Fn(usize) -> u8| {
            let mut out = Vec::new();
            for j in rows.clone() {
                let mut start: Option<(usize, u8)> = None;
                for i in cols(x0, x1).chain([usize::MAX]) {
                    let l = if i == usize::MAX {
                        0
                    } else {
                        level(i + g.cells[0] * j)
                    };
                    match start {
                        Some((_, s)) if s == l => {}
                        _ => {
                            if let Some((i0, s)) = start.take() {
                                if s > 0 {
                                    out.push((i0, i, j, s));
                                }
                            }
                            if i != usize::MAX {
                                start = Some((i, l));
                            }
                        }
                    }
                }
            }
            out
        };
        let rect = |(i0, i1, j, _): &(usize, usize, usize, u8)| {
            [
                (g.origin[0] + *i0 as f64 * dx, g.origin[1] + *j as f64 * dz),
                (
                    g.origin[0] + *i1 as f64 * dx,
                    g.origin[1] + (*j + 1) as f64 * dz,
                ),
            ]
        };
        if let Some(n) = cell_field("porosity", g) {
            let porous = runs(&|c| u8::from(n[c] < 0.999));
            chart
                .draw_series(
                    porous
                        .iter()
                        .map(|r| Rectangle::new(rect(r), POROUS.filled())),
                )
                .map_err(err)?;
        }
        if let Some(m) = &m {
            draw_mesh(&mut chart, m)?;
        }
        if let Some(f) = cell_field("wet_fraction", g) {
            // Four shades of the wet fraction; a dry cell, or one with a trace, is not drawn
            // as water.
            let wet = runs(&|c| water_shade(f[c]));
            chart
                .draw_series(
                    wet.iter().map(|r| {
                        Rectangle::new(rect(r), WATER.mix(0.12 * f64::from(r.3)).filled())
                    }),
                )
                .map_err(err)?;
            traces = rows
                .clone()
                .flat_map(|j| cols(x0, x1).map(move |i| (i, j)))
                .filter(|&(i, j)| is_trace(f[i + g.cells[0] * j]))
                .map(|(i, j)| {
                    (
                        g.origin[0] + (i as f64 + 0.5) * dx,
                        g.origin[1] + (j as f64 + 0.5) * dz,
                    )
                })
                .collect();
            chart
                .draw_series(
                    traces
                        .iter()
                        .map(|p| Circle::new(*p, 1, TRACE_DOT.filled())),
                )
                .map_err(err)?;
            let segments = contour(f, g, 0.5);
            chart
                .draw_series(
                    segments
                        .into_iter()
                        .map(|s| PathElement::new(vec![s.0, s.1], FREE_SURFACE.stroke_width(2))),
                )
                .map_err(err)?;
        }
    } else if let Some(m) = &m {
        draw_mesh(&mut chart, m)?;
    }
    let mut node_pixels = Vec::new();
    let trace_pixels = traces.iter().map(|p| chart.backend_coord(p)).collect();
    if let Some(m) = &m {
        // The outline at the start, dashed.
        for (a, b) in boundary_edges(m.triangles) {
            let (p, q) = (m.initial[a as usize], m.initial[b as usize]);
            chart
                .draw_series(DashedLineSeries::new([p, q], 4, 3, BLACK.stroke_width(1)))
                .map_err(err)?;
        }
        let radius = (width / 300).max(2) as i32;
        let failed: Vec<(f64, f64)> = (0..m.moved.len())
            .filter(|k| m.moved[*k] > frame.failure_threshold)
            .map(|k| (m.nodes[2 * k], m.nodes[2 * k + 1]))
            .collect();
        chart
            .draw_series(
                failed
                    .iter()
                    .map(|p| Circle::new(*p, radius, FAILED.filled())),
            )
            .map_err(err)?;
        node_pixels = m
            .nodes
            .chunks_exact(2)
            .map(|p| chart.backend_coord(&(p[0], p[1])))
            .collect();
    }
    if let (Some(toe), Some(b)) = (frame.x_toe, frame.advance_of_failure) {
        if b > 0.0 {
            let z = z0 + 0.04 * (z1 - z0);
            let arrow = FAILED.stroke_width(3);
            chart
                .draw_series([
                    PathElement::new(vec![(toe - b, z), (toe, z)], arrow),
                    PathElement::new(vec![(toe - b, z0), (toe - b, z0 + 0.09 * (z1 - z0))], arrow),
                    PathElement::new(vec![(toe, z0), (toe, z0 + 0.09 * (z1 - z0))], arrow),
                ])
                .map_err(err)?;
            chart
                .draw_series([Text::new(
                    format!("B = {b:.2} m"),
                    (toe - b, z0 + 0.11 * (z1 - z0)),
                    ("sans-serif", font).into_font().color(&FAILED),
                )])
                .map_err(err)?;
        }
    }
    draw_legend(&legend, m.as_ref(), frame.failure_threshold, font)?;
    root.present().map_err(err)?;
    Ok(Drawn {
        node_pixels,
        trace_pixels,
    })
}

/// The shade of a cell's water: 1 to 4, the quarter of the wet fraction it is in; 0 for a
/// dry cell or a trace (under [`TRACE`]).
fn water_shade(f: f64) -> u8 {
    if f.is_nan() || f < TRACE {
        0
    } else {
        (f.min(1.0) * 4.0).ceil() as u8
    }
}

/// Whether a cell holds a trace of water: above 0, under [`TRACE`].
fn is_trace(f: f64) -> bool {
    f > 0.0 && f < TRACE
}

type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

fn draw_mesh<DB: DrawingBackend>(chart: &mut Chart<'_, DB>, m: &Mesh<'_>) -> Result<(), String> {
    let max = m.moved.iter().copied().fold(0.0, f64::max);
    chart
        .draw_series(m.triangles.chunks_exact(3).map(|t| {
            let d = t.iter().map(|i| m.moved[*i as usize]).sum::<f64>() / 3.0;
            let p = |i: u32| (m.nodes[2 * i as usize], m.nodes[2 * i as usize + 1]);
            Polygon::new(
                vec![p(t[0]), p(t[1]), p(t[2])],
                displacement_colour(d, max).filled(),
            )
        }))
        .map_err(err)?;
    Ok(())
}

/// The colour scale and the key under the map.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    m: Option<&Mesh<'_>>,
    threshold: f64,
    font: f64,
) -> Result<(), String> {
    let (w, _) = area.dim_in_pixel();
    let max = m.map_or(0.0, |m| m.moved.iter().copied().fold(0.0, f64::max));
    let (bar_x, bar_y, bar_w, bar_h) = (LEFT as i32, 12, (w as i32 / 3).max(100), 14);
    for k in 0..bar_w {
        let c = displacement_colour(max * k as f64 / bar_w as f64, max);
        area.draw(&Rectangle::new(
            [(bar_x + k, bar_y), (bar_x + k + 1, bar_y + bar_h)],
            c.filled(),
        ))
        .map_err(err)?;
    }
    let style = ("sans-serif", font).into_font().color(&BLACK);
    area.draw(&Text::new(
        format!("displacement 0 .. {max:.3} m"),
        (bar_x, bar_y + bar_h + 4),
        style.clone(),
    ))
    .map_err(err)?;
    let key_x = bar_x + bar_w + 30;
    area.draw(&Circle::new((key_x, bar_y + 7), 5, FAILED.filled()))
        .map_err(err)?;
    area.draw(&Text::new(
        format!("failed node (moved > {threshold} m)"),
        (key_x + 10, bar_y),
        style.clone(),
    ))
    .map_err(err)?;
    // The four shades of water, lightest (wet fraction up to 1/4) to darkest (over 3/4).
    for q in 0..4 {
        area.draw(&Rectangle::new(
            [
                (key_x + 12 * q, bar_y + 22),
                (key_x + 12 * q + 12, bar_y + 34),
            ],
            WATER.mix(0.12 * f64::from(q as u8 + 1)).filled(),
        ))
        .map_err(err)?;
    }
    area.draw(&Text::new(
        "water, wet fraction by quarters",
        (key_x + 54, bar_y + 20),
        style.clone(),
    ))
    .map_err(err)?;
    area.draw(&Circle::new((key_x + 7, bar_y + 50), 2, TRACE_DOT.filled()))
        .map_err(err)?;
    area.draw(&Text::new(
        format!("wet fraction under {TRACE}: residue, no water"),
        (key_x + 20, bar_y + 42),
        style.clone(),
    ))
    .map_err(err)?;
    let key2 = key_x + (w as i32 - key_x) / 2 + 60;
    area.draw(&PathElement::new(
        vec![(key2, bar_y + 7), (key2 + 25, bar_y + 7)],
        BLACK.stroke_width(1),
    ))
    .map_err(err)?;
    area.draw(&Text::new(
        "initial outline (dashed)",
        (key2 + 30, bar_y),
        style.clone(),
    ))
    .map_err(err)?;
    area.draw(&Rectangle::new(
        [(key2, bar_y + 22), (key2 + 14, bar_y + 34)],
        POROUS.filled(),
    ))
    .map_err(err)?;
    area.draw(&Text::new(
        "porous region",
        (key2 + 20, bar_y + 20),
        style.clone(),
    ))
    .map_err(err)?;
    area.draw(&PathElement::new(
        vec![(key2, bar_y + 50), (key2 + 25, bar_y + 50)],
        FREE_SURFACE.stroke_width(2),
    ))
    .map_err(err)?;
    area.draw(&Text::new(
        "free surface (wet fraction 0.5)",
        (key2 + 30, bar_y + 42),
        style,
    ))
    .map_err(err)?;
    Ok(())
}

/// Segments of the `level` contour of a cell field (marching squares on the cell centres).
fn contour(f: &[f64], g: &Grid2, level: f64) -> Vec<((f64, f64), (f64, f64))> {
    let (dx, dz) = (g.spacing[0], g.spacing[1]);
    let centre = |i: usize, j: usize| {
        (
            g.origin[0] + (i as f64 + 0.5) * dx,
            g.origin[1] + (j as f64 + 0.5) * dz,
        )
    };
    let mut out = Vec::new();
    for j in 0..g.cells[1].saturating_sub(1) {
        for i in 0..g.cells[0].saturating_sub(1) {
            // Corners counter-clockwise from the bottom left.
            let c = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
            let v: Vec<f64> = c.iter().map(|(a, b)| f[a + g.cells[0] * b]).collect();
            let mut points = Vec::new();
            for e in 0..4 {
                let (a, b) = (e, (e + 1) % 4);
                if (v[a] >= level) != (v[b] >= level) {
                    let s = (level - v[a]) / (v[b] - v[a]);
                    let (pa, pb) = (centre(c[a].0, c[a].1), centre(c[b].0, c[b].1));
                    points.push((pa.0 + s * (pb.0 - pa.0), pa.1 + s * (pb.1 - pa.1)));
                }
            }
            // Two crossings: one segment; four (a saddle): two.
            for pair in points.chunks_exact(2) {
                out.push((pair[0], pair[1]));
            }
        }
    }
    out
}

/// RGB pixels (8-bit rows, top first), the image's (width, height) \[px\], and what was drawn.
pub type Rendered = (Vec<u8>, (u32, u32), Drawn);

/// The map as RGB pixels, `width` wide.
pub fn render_rgb(frame: &MapFrame<'_>, width: u32) -> Result<Rendered, String> {
    let size = image_size(frame, width);
    let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
    let drawn = {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        draw(&root, frame)?
    };
    Ok((buf, size, drawn))
}

/// The file name of the map at `t`: `failure_<t>s` with t to 0.1 s.
pub fn file_stem(t: f64) -> String {
    format!("failure_{t:.1}s")
}

/// `DIR/failure_<t>s.svg` and `.png`.
pub fn write_map(dir: &Path, frame: &MapFrame<'_>) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let stem = file_stem(frame.time);
    let size = image_size(frame, WIDTH);
    let svg = dir.join(format!("{stem}.svg"));
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw(&root, frame)?;
    }
    let (rgb, size, _) = render_rgb(frame, WIDTH)?;
    png::write_png(&dir.join(format!("{stem}.png")), &rgb, size)
}
