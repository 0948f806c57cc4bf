//! The hardest recorded step: the jet of Case B2a.3 landing on the crest (t = 0.2 s of a
//! coupled run, the state with the mapper's loads recorded by `SOLID_DUMP_DIR`). Every
//! primal attempt from the start of the step failed there (the exact-tangent Newton's line
//! search stalled at a scaled residual of 6.8e-3, the partial-tangent attempts diverged), and
//! the step took the lagged yield stress, whose answer slides four times faster than the
//! implicit one.

use schemas::Model;
use solid_node::body::StepStats;
use solid_node::component::SolidModel;

mod common;
use common::largest_speed;

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");

/// The recorded impact step taken once, with the numerics overridden.
fn impact_step(overrides: &[(&str, serde_json::Value)]) -> SolidModel {
    let text = std::fs::read_to_string(format!("{DATA}/b2a_3_params.json")).unwrap();
    let mut params: serde_json::Value = serde_json::from_str(&text).unwrap();
    for (key, value) in overrides {
        params["numerics"][*key] = value.clone();
    }
    let state = std::fs::read(format!("{DATA}/b2a_3_impact_t0.2.bin")).unwrap();
    let mut model = SolidModel::new();
    model.instantiate(&params).unwrap();
    model.enter_initialization(0.0, 1e9).unwrap();
    model.exit_initialization().unwrap();
    model.set_state(&state).unwrap();
    model.do_step(0.2, 0.1).unwrap();
    model
}

fn reported(what: &str, model: &SolidModel) -> StepStats {
    let last = model.body().unwrap().last;
    eprintln!(
        "{what}: iterations {}, substeps {}, fallbacks {}, converged by {:?}, residual {:.3e}, largest speed {:.4e} m/s",
        last.picard_iterations,
        last.substeps,
        last.fallbacks,
        last.converged_by,
        last.residual,
        largest_speed(model)
    );
    last
}

/// The default chain answers the step implicitly and whole: no lagged answer, no sub-step,
/// its residual at most the tight tolerance of 1e-6 (measured 8.7e-10, 43 iterations,
/// answered by the partial-tangent Newton and its exact refinement). Before the residual test
/// and the stress-velocity default the step took the lagged yield stress, whose crest slid
/// at 8.6e-2 m/s where the implicit answer (the step taken as two implicit halves, 2.07e-2
/// m/s; this answer 1.9-2.1e-2 m/s) moves at under a third of that: the bound 3e-2 m/s
/// fails on the lagged answer. At 1e-8 the step converges the same way, within 1e-5 of the
/// largest speed of the 1e-6 answer at every node: the answer does not ride on the
/// tolerance.
#[test]
fn the_impact_step_converges_implicitly() {
    let tight = impact_step(&[("residual_tolerance", 1e-6.into())]);
    let tighter = impact_step(&[("residual_tolerance", 1e-8.into())]);
    for (what, model, tolerance) in [("1e-6", &tight, 1e-6), ("1e-8", &tighter, 1e-8)] {
        let s = reported(what, model);
        assert_eq!((s.fallbacks, s.substeps), (0, 1), "{what}");
        assert!(s.residual <= tolerance, "{what}: {}", s.residual);
    }
    let v = largest_speed(&tight);
    assert!(v > 1e-2 && v < 3e-2, "largest speed {v} m/s");
    let misfit = tight
        .body()
        .unwrap()
        .velocity
        .iter()
        .zip(&tighter.body().unwrap().velocity)
        .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
        .fold(0.0, f64::max);
    eprintln!(
        "against the 1e-8 answer: {:.3e} of the largest speed",
        misfit / v
    );
    assert!(misfit < 1e-5 * v, "{misfit} of {v}");
}
