//! Recorded hard steps of coupled runs (each state with the loads the mapper gave it, from
//! `SOLID_DUMP_DIR` or a failed run's `probe/` folder), and what the chain of
//! `fem::solve_step` answers on them: an answer is a solution of the step's own equations
//! (its update small and its scaled residual at most `numerics.residual_tolerance`), or the
//! step fails with an error that says so; the lagged yield stress answers only when the case
//! allows it (`numerics.lagged_fallback`).

use schemas::{Model, ModelError};
use solid_node::body::StepStats;
use solid_node::component::SolidModel;
use solid_node::fem::AttemptKind;

mod common;
use common::largest_speed;

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");

/// The tolerance of the issue that decided the chain: the exact Newton ends its steps at
/// 1e-8 to 1e-11, the old chain's damped answers stopped at 7e-5 to 3.7e-4.
const TIGHT: f64 = 1e-6;

/// A solid of the case in `params` (numerics overridden), restored to the recorded `state`.
fn restored(params: &str, overrides: &[(&str, serde_json::Value)], state: &str) -> SolidModel {
    let text = std::fs::read_to_string(format!("{DATA}/{params}")).unwrap();
    let mut params: serde_json::Value = serde_json::from_str(&text).unwrap();
    for (key, value) in overrides {
        params["numerics"][*key] = value.clone();
    }
    let state = std::fs::read(format!("{DATA}/{state}")).unwrap();
    let mut model = SolidModel::new();
    model.instantiate(&params).unwrap();
    model.enter_initialization(0.0, 1e9).unwrap();
    model.exit_initialization().unwrap();
    model.set_state(&state).unwrap();
    model
}

/// The recorded step taken once: the model after it, or the step's error.
fn step(
    params: &str,
    state: &str,
    t: f64,
    overrides: &[(&str, serde_json::Value)],
) -> (SolidModel, Result<StepStats, ModelError>) {
    let mut model = restored(params, overrides, state);
    let result = model.do_step(t, 0.1).map(|_| model.body().unwrap().last);
    if let Ok(s) = &result {
        eprintln!(
            "{state}: iterations {}, substeps {}, fallbacks {}, by {:?}, residual {:.3e}, largest speed {:.4e} m/s",
            s.picard_iterations,
            s.substeps,
            s.fallbacks,
            s.converged_by,
            s.residual,
            largest_speed(&model)
        );
    }
    (model, result)
}

/// The largest difference of two bodies' nodal speeds [m/s].
fn misfit(a: &SolidModel, b: &SolidModel) -> f64 {
    a.body()
        .unwrap()
        .velocity
        .iter()
        .zip(&b.body().unwrap().velocity)
        .map(|(u, v)| (u[0] - v[0]).hypot(u[1] - v[1]))
        .fold(0.0, f64::max)
}

/// Every recorded sliding, creeping and near-rest step of A2.1 (both drag exchanges) and the
/// near-yield A1 step is answered by a solution at the tight tolerance, whole (no sub-step)
/// and implicit (no lagged answer): its residual is at most 1e-6, where the old chain's
/// damped answers stopped at 7e-5 to 3.7e-4 (measured: 2e-13 to 9e-8). The test fails on a
/// lagged answer, a sub-step, or an answer whose residual exceeds the tolerance.
#[test]
fn every_recorded_step_is_answered_by_a_solution() {
    let steps = [
        ("a1_near_yield_params.json", "a2_1_failing_t48.4.bin", 48.4),
        ("a1_near_yield_params.json", "a2_1_failing_t57.0.bin", 57.0),
        ("a1_near_yield_params.json", "a2_1_halving_t60.7.bin", 60.7),
        ("a1_near_yield_params.json", "a2_1_plateau_t64.0.bin", 64.0),
        (
            "a1_near_yield_params.json",
            "a2_1_exact_diverges_t80.5.bin",
            80.5,
        ),
        (
            "a1_near_yield_params.json",
            "a2_1_last_halving_t135.5.bin",
            135.5,
        ),
        ("a2_1m_params.json", "a2_1m_creep_t36.1.bin", 36.1),
        ("a2_1m_params.json", "a2_1m_slide_t43.9.bin", 43.9),
        ("a2_1m_params.json", "a2_1m_slide_t61.8.bin", 61.8),
        ("a2_1m_params.json", "a2_1m_rest_t97.3.bin", 97.3),
    ];
    let tight = [("residual_tolerance", TIGHT.into())];
    for (params, state, t) in steps {
        let (_, result) = step(params, state, t, &tight);
        let s = result.unwrap_or_else(|e| panic!("{state}: {e}"));
        assert_eq!((s.fallbacks, s.substeps), (0, 1), "{state}");
        assert!(s.residual <= TIGHT, "{state}: residual {}", s.residual);
    }
}

/// A damped answer that is not a solution is refined by the exact Newton: on the recorded
/// A2.1 step at t = 97.3 s (a body coming to rest) the partial-tangent Newton stops on its
/// update alone at a scaled residual above 1e-6. At a loose tolerance (1e-3) that answer is
/// taken as it is; at 1e-6 the exact Newton refines it to a residual at most 1e-6, and the
/// velocity moves by 1-3 % of the largest speed (measured 2.0e-2 when the refinement was
/// first measured): a refinement that did nothing, or went elsewhere, fails.
#[test]
fn a_damped_answer_that_is_not_a_solution_is_refined() {
    let (params, state) = ("a2_1m_params.json", "a2_1m_rest_t97.3.bin");
    let (loose, l) = step(params, state, 97.3, &[("residual_tolerance", 1e-3.into())]);
    let (tight, t) = step(params, state, 97.3, &[("residual_tolerance", TIGHT.into())]);
    let (l, t) = (l.unwrap(), t.unwrap());
    assert!(l.residual > TIGHT, "the loose answer is a solution already");
    assert!(t.residual <= TIGHT, "{}", t.residual);
    assert_eq!(l.converged_by, Some(AttemptKind::Newton));
    let moved = misfit(&loose, &tight) / largest_speed(&tight);
    eprintln!("the refinement moved the velocity by {moved:.3e} of the largest speed");
    assert!((1e-2..3e-2).contains(&moved), "{moved}");
}

/// A step that no attempt and no sub-step converges to the residual tolerance: the A2.1 creep
/// step at t = 35.6 s of a coupled run (the slope creeping at up to 4.6e-5 m/s before it
/// slides; state from the run's `probe/`). At 1e-6 every implicit attempt stops at a scaled
/// residual of 1.4e-4 to 3.6e-4 (the exact Newton's line search stalls near rest), so the step
/// fails, the error naming the residual reached, and the body stays at the start of the step
/// (its state bytes unchanged). With `lagged_fallback` the lagged yield stress answers it,
/// counted as a fallback and with no residual of the step's equations (NaN). One halving (the
/// default is four) keeps the test short: each halving fails alike.
#[test]
fn a_step_nothing_converges_fails_or_takes_the_lagged_answer_when_allowed() {
    let (params, state) = ("a2_1m_params.json", "a2_1m_creep_t35.6.bin");
    let strict = [
        ("residual_tolerance", TIGHT.into()),
        ("max_step_halvings", 1.into()),
    ];
    let (failed, result) = step(params, state, 35.6, &strict);
    let message = result
        .expect_err("no attempt converges this step")
        .to_string();
    eprintln!("{message}");
    assert!(message.contains("scaled residual"), "{message}");
    let reached: f64 = message
        .split("scaled residual ")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no residual in {message}"));
    assert!(reached.is_finite() && reached > TIGHT, "{reached}");
    let before = restored(params, &strict, state).get_state().unwrap();
    assert_eq!(
        failed.get_state().unwrap(),
        before,
        "the failed step moved the body"
    );

    let (lagged, result) = step(
        params,
        state,
        35.6,
        &[
            ("residual_tolerance", TIGHT.into()),
            ("max_step_halvings", 1.into()),
            ("lagged_fallback", true.into()),
        ],
    );
    let s = result.expect("the lagged yield stress answers");
    assert_eq!((s.fallbacks, s.substeps), (1, 1));
    assert!(matches!(
        s.converged_by,
        Some(AttemptKind::Lagged | AttemptKind::LaggedPicard)
    ));
    assert!(s.residual.is_nan(), "{}", s.residual);
    assert!(largest_speed(&lagged) < 1e-2, "a creep step");
}
