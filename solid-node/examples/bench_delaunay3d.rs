//! CPU time of the 3D Delaunay mesher on Case A2.2-sized clouds (the 2D section lattice
//! extruded over the 2.46 m flume; h = 0.036 m gives 108,399 nodes), each result checked
//! apart from the mesher (tests/cloud3d).
//!
//!     nice -n 15 cargo run --release -j 1 -p solid-node --example bench_delaunay3d [h] [runs] [--no-check]
//!
//! Prints, per cloud: nodes, tetrahedra, the median CPU time of `Delaunay3d::new` over the
//! runs (the thread's CPU clock, so a shared machine's load does not count), the wall time.
//! `--no-check` leaves the check out, so that the peak memory (`/usr/bin/time -v`) is the
//! mesher's.

#[path = "../tests/cloud3d/mod.rs"]
mod cloud3d;

use cloud3d::{check, generate, Kind, PRISM_VOLUME};
use solid_node::mesh3d::delaunay::Delaunay3d;
use std::time::Instant;

/// CPU time of this thread \[s\] from /proc (nanoseconds on the CPU), wall time elsewhere.
fn cpu_seconds(wall: Instant) -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .map_or(wall.elapsed().as_secs_f64(), |ns| ns as f64 * 1e-9)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let h: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0.036);
    let runs: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3);
    let checked = !args.iter().any(|a| a == "--no-check");
    let origin = Instant::now();
    for kind in [
        Kind::TrapJitter,
        Kind::TrapLattice,
        Kind::TrapJitterAll,
        Kind::BoxLattice,
    ] {
        let pts = generate(kind, h, 1);
        let (mut cpu, mut wall) = (Vec::new(), Vec::new());
        let mut last = None;
        for _ in 0..runs {
            let (c0, w0) = (cpu_seconds(origin), Instant::now());
            let dt = Delaunay3d::new(&pts).expect("the benchmark clouds mesh");
            cpu.push(cpu_seconds(origin) - c0);
            wall.push(w0.elapsed().as_secs_f64());
            last = Some(dt);
        }
        let dt = last.expect("at least one run");
        let hull = match kind {
            Kind::TrapJitter | Kind::TrapLattice => Some(PRISM_VOLUME),
            Kind::BoxLattice => Some(cloud3d::bounding_box_volume(&pts)),
            Kind::TrapJitterAll => None,
        };
        if !checked {
            println!(
                "{kind:?}: {} nodes, {} tetrahedra, CPU {:.3} s (median of {runs}), wall {:.3} s, unchecked",
                pts.len(),
                dt.tets.len(),
                median(cpu),
                median(wall)
            );
            continue;
        }
        let r = check(&pts, &dt, hull);
        println!(
            "{kind:?}: {} nodes, {} tetrahedra, CPU {:.3} s (median of {runs}), wall {:.3} s, \
             volume {:.12} m3, {} hull faces, {} cospherical faces, checked",
            pts.len(),
            r.tets,
            median(cpu),
            median(wall),
            r.volume,
            r.boundary_faces,
            r.cospherical_faces
        );
    }
}
