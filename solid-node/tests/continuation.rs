//! The hardest recorded step: the jet of Case B2a.3 landing on the crest (t = 0.2 s of a
//! coupled run, the state with the mapper's loads recorded by `SOLID_DUMP_DIR`). Every
//! attempt from the start of the step fails there: the exact-tangent Newton's line search
//! stalls at a scaled residual of 6.8e-3, the partial-tangent attempts diverge. Before the
//! residual continuation (`numerics.residual_continuation`, `fem/continuation.rs`) the step
//! took the lagged yield stress, whose answer slides 4.4 times faster than the implicit one.

use schemas::Model;
use solid_node::body::StepStats;
use solid_node::component::SolidModel;
use solid_node::fem::AttemptKind;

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

fn largest_speed(model: &SolidModel) -> f64 {
    model
        .body()
        .unwrap()
        .velocity
        .iter()
        .map(|v| v[0].hypot(v[1]))
        .fold(0.0, f64::max)
}

fn reported(what: &str, model: &SolidModel) -> StepStats {
    let last = model.body().unwrap().last;
    eprintln!(
        "{what}: iterations {}, substeps {}, fallbacks {}, converged by {:?}, largest speed {:.4e} m/s",
        last.picard_iterations,
        last.substeps,
        last.fallbacks,
        last.converged_by,
        largest_speed(model)
    );
    last
}

/// With the continuation (`residual_continuation = true`; off by default) the step converges
/// implicitly and whole: no lagged fallback, no halving, converged by the continuation.
/// Without it (the default), the lagged yield stress gives the answer. The implicit answer's largest speed is under half the lagged one's
/// (measured 1.925e-2 against 8.557e-2 m/s; the step taken as two implicit halves gave
/// 2.07e-2 m/s at the crest). At a tolerance of 1e-6 it converges the same way, and the
/// default-tolerance solution is within 1e-5 of it at every node, relative to the largest
/// speed (measured 8.2e-8).
#[test]
fn the_impact_step_converges_implicitly_by_continuation() {
    let on = ("residual_continuation", true.into());
    let continued = impact_step(std::slice::from_ref(&on));
    let lagged = impact_step(&[]);
    let tight = impact_step(&[on, ("picard_tolerance", 1e-6.into())]);
    let (c, l, t) = (
        reported("continuation", &continued),
        reported("without", &lagged),
        reported("continuation at 1e-6", &tight),
    );
    for s in [c, t] {
        assert_eq!((s.fallbacks, s.substeps), (0, 1));
        assert_eq!(s.converged_by, Some(AttemptKind::Continuation));
    }
    assert_eq!(
        l.fallbacks, 1,
        "without the continuation the step falls back"
    );
    assert_eq!(l.converged_by, Some(AttemptKind::Lagged));
    let (vc, vl) = (largest_speed(&continued), largest_speed(&lagged));
    assert!(vc < 0.5 * vl, "{vc} against the lagged {vl}");
    let misfit = continued
        .body()
        .unwrap()
        .velocity
        .iter()
        .zip(&tight.body().unwrap().velocity)
        .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
        .fold(0.0, f64::max);
    eprintln!(
        "against the 1e-6 solution: {:.3e} of the largest speed",
        misfit / vc
    );
    assert!(misfit < 1e-5 * vc, "{misfit} of {vc}");
}
