//! A hard step: the Case A dam at t = 52.0 s of a coupled A1 run (PFEM rockfill, the fluid's
//! seepage loads on the nodes), where the surface elements at the seepage face are near
//! yield and a few nodes creep at mm/s. The state (with the water pressure and drag as the
//! mapper set them) was recorded with `SOLID_DUMP_DIR` (README, "Reproducing a hard step").
//! Before the complete Newton tangent was the default, this step took 272 iterations and the
//! lagged-pressure fallback, and the next ones 16 halvings and 3,000 iterations.

use schemas::Model;
use solid_node::body::StepStats;
use solid_node::component::SolidModel;
use solid_node::fem::AttemptKind;

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");

/// A solid instance of the recorded case (numerics overridden), restored to `state`.
fn restored(overrides: &[(&str, serde_json::Value)], state: &[u8]) -> SolidModel {
    restored_with("a1_near_yield_params.json", overrides, state)
}

/// A solid instance of the case in `params` (numerics overridden), restored to `state`.
fn restored_with(
    params: &str,
    overrides: &[(&str, serde_json::Value)],
    state: &[u8],
) -> SolidModel {
    let text = std::fs::read_to_string(format!("{DATA}/{params}")).unwrap();
    let mut params: serde_json::Value = serde_json::from_str(&text).unwrap();
    for (key, value) in overrides {
        params["numerics"][*key] = value.clone();
    }
    let mut model = SolidModel::new();
    model.instantiate(&params).unwrap();
    model.enter_initialization(0.0, 300.0).unwrap();
    model.exit_initialization().unwrap();
    model.set_state(state).unwrap();
    model
}

/// The recorded state `file` (taken at time `t`) restored and advanced by one 0.1 s step.
fn step_from(file: &str, t: f64, overrides: &[(&str, serde_json::Value)]) -> SolidModel {
    let state = std::fs::read(format!("{DATA}/{file}")).unwrap();
    let mut model = restored(overrides, &state);
    model.do_step(t, 0.1).unwrap();
    model
}

/// The recorded near-yield A1 step at t = 52.0 s, taken once.
fn recorded_step(overrides: &[(&str, serde_json::Value)]) -> SolidModel {
    step_from("a1_near_yield_t52.0.bin", 52.0, overrides)
}

fn largest_speed(model: &SolidModel) -> f64 {
    let body = model.body().unwrap();
    body.velocity
        .iter()
        .map(|v| v[0].hypot(v[1]))
        .fold(0.0, f64::max)
}

/// The statistics of the model's last step, printed with its largest speed (what the tests'
/// doc comments quote as measured).
fn reported(model: &SolidModel) -> StepStats {
    let last = model.body().unwrap().last;
    eprintln!(
        "iterations {}, substeps {}, discarded {}, fallbacks {}, largest speed {:.4e} m/s",
        last.picard_iterations,
        last.substeps,
        last.discarded_iterations,
        last.fallbacks,
        largest_speed(model)
    );
    last
}

/// The default (fully implicit yield stress, complete Newton tangent, LU) converges in its
/// first attempt: no fallback, no halving, under the 60-iteration cap (measured: 32).
#[test]
fn near_yield_step_converges_without_fallback() {
    let model = recorded_step(&[]);
    let last = reported(&model);
    assert_eq!(last.fallbacks, 0);
    assert_eq!(last.substeps, 1);
    assert!(last.picard_iterations < 60, "{}", last.picard_iterations);
}

/// Why the yield stress is not lagged by default: taken from the pressure of the step before,
/// it overestimates the creep of near-yield material (measured: largest speed 3.8e-3 m/s
/// against 1.07e-3 m/s fully implicit). A factor 2 separates them with room to spare.
#[test]
fn lagged_yield_stress_overestimates_near_yield_creep() {
    let implicit = largest_speed(&recorded_step(&[]));
    let lagged = largest_speed(&recorded_step(&[(
        "lag_yield_pressure",
        serde_json::Value::Bool(true),
    )]));
    eprintln!("largest speed: implicit {implicit:.3e} m/s, lagged {lagged:.3e} m/s");
    assert!(implicit > 1e-4, "the step should creep ({implicit} m/s)");
    assert!(
        lagged > 2.0 * implicit,
        "lagged {lagged}, implicit {implicit}"
    );
}

/// A failing step: the A2.1 dam at t = 57.0 s, the downstream slope sliding (B = 0.67 m).
/// Full Newton diverges here; the attempt with the adaptive Newton weight converges fully
/// implicitly, with no lagged fallback (measured: 49 iterations in all, 4 LDLT + 11 plain,
/// ended by the stagnation window, + 34 adaptive; 98 when the plain attempt runs to its cap
/// of 60). The lagged yield stress would have given a largest speed 12 % higher
/// (1.141e-2 against 1.016e-2 m/s, `probe_step`).
#[test]
fn failing_step_converges_implicitly_with_the_adaptive_newton_weight() {
    let model = step_from("a2_1_failing_t57.0.bin", 57.0, &[]);
    let last = reported(&model);
    assert_eq!(last.fallbacks, 0, "the implicit attempts should converge");
    assert_eq!(last.substeps, 1);
    assert!(last.picard_iterations < 70, "{}", last.picard_iterations);
    let speed = largest_speed(&model);
    assert!((speed - 1.016e-2).abs() < 0.02 * 1.016e-2, "{speed}");
}

/// The stagnation window ends the diverging plain Newton attempt early and changes nothing
/// else: the same attempt converges to the same solution as with the attempt run to its cap
/// (to the iteration tolerance, 1e-4 relative), in fewer iterations (measured 49 against 98).
/// Without the exact attempt's line search, which converges this step in its first
/// attempts (see `every_recorded_step_converges_implicitly`): the window is for the attempts
/// after it.
#[test]
fn the_stagnation_window_cuts_the_diverging_attempt_short_and_keeps_the_solution() {
    let run = |window: u32| {
        let model = step_from(
            "a2_1_failing_t57.0.bin",
            57.0,
            &[
                ("stagnation_window", window.into()),
                ("exact_line_search", false.into()),
            ],
        );
        let last = model.body().unwrap().last;
        (last.picard_iterations, last.fallbacks, model)
    };
    let (cut, cut_fallbacks, cut_model) = run(8);
    let (full, full_fallbacks, full_model) = run(0);
    eprintln!("iterations: window 8 {cut}, no window {full}");
    assert_eq!((cut_fallbacks, full_fallbacks), (0, 0));
    assert!(cut + 30 < full, "{cut} against {full}");
    let (a, b) = (
        &cut_model.body().unwrap().velocity,
        &full_model.body().unwrap().velocity,
    );
    let diff = a
        .iter()
        .zip(b)
        .map(|(u, v)| (u[0] - v[0]).hypot(u[1] - v[1]))
        .fold(0.0, f64::max);
    let top = largest_speed(&full_model);
    assert!(
        diff < 1e-3 * top,
        "largest velocity difference {diff:.3e} of {top:.3e} m/s"
    );
}

/// A failing step where every implicit attempt fails: the A2.1 dam at t = 48.4 s of a
/// coupled run (B = 0.49 m), recorded with its lagged countdown cleared. The lagged attempt
/// converges, and the next steps start lagged (a few iterations each instead of the failed
/// implicit attempts first). The countdown is part of the state, so a restored run continues
/// identically. Without the exact-tangent attempt (`pspg_tangent` off): with it this step
/// converges implicitly (see `the_exact_tangent_converges_sliding_steps_in_a_few_iterations`).
#[test]
fn a_failing_body_starts_its_next_steps_lagged() {
    let state = std::fs::read(format!("{DATA}/a2_1_failing_t48.4.bin")).unwrap();
    let fresh = |state: &[u8]| {
        restored(
            &[
                ("lagged_steps_after_failure", 10.into()),
                ("pspg_tangent", false.into()),
            ],
            state,
        )
    };
    let mut model = fresh(&state);
    model.do_step(48.4, 0.1).unwrap();
    let first = model.body().unwrap().last;
    assert_eq!(
        first.fallbacks, 1,
        "the implicit attempts should have failed"
    );
    assert_eq!(model.body().unwrap().lagged_steps_left, 10);
    assert_eq!(model.body().unwrap().lagged_period, 10);
    let saved = model.get_state().unwrap();
    let mut restored = fresh(&saved);
    assert_eq!(restored.body().unwrap().lagged_steps_left, 10);
    model.do_step(48.5, 0.1).unwrap();
    restored.do_step(48.5, 0.1).unwrap();
    assert_eq!(model.get_state().unwrap(), restored.get_state().unwrap());
    let second = model.body().unwrap().last;
    eprintln!(
        "iterations: first step {} (implicit failed, then lagged), next {} (lagged first)",
        first.picard_iterations, second.picard_iterations
    );
    assert_eq!(model.body().unwrap().lagged_steps_left, 9);
    assert!(
        second.picard_iterations < 30,
        "{}",
        second.picard_iterations
    );
    // 4 LDLT, then the implicit attempts (each ended by the stagnation window), then the
    // lagged one: measured 60 (76 with the damped lagged attempt, `line_search` off).
    assert!(first.picard_iterations > 30, "{}", first.picard_iterations);
}

/// A step that needs halving: the A2.1 dam at t = 60.7 s (B = 0.80 m). At the full step
/// every attempt fails, the last the lagged Picard iteration, which creeps at a contraction
/// of about 0.99 per iteration and ends at 1e-3 after its 300 iterations; then both halves
/// converge. The convergence forecast ends that Picard attempt once its rate shows it
/// cannot reach the tolerance (measured: 387 discarded iterations become 123), and the step's
/// solution is the same (the halves are computed alike). With the damped lagged attempts
/// (`line_search` off): with the line search this step converges whole. With the velocity
/// floor of that time (1e-6 m/s; the default of 1e-3 m/s converges this step whole too).
#[test]
fn the_convergence_forecast_ends_a_hopeless_picard_attempt_and_keeps_the_solution() {
    let run = |forecast: bool| {
        let model = step_from(
            "a2_1_halving_t60.7.bin",
            60.7,
            &[
                ("convergence_forecast", forecast.into()),
                ("line_search", false.into()),
                ("velocity_floor", 1e-6.into()),
                // The residual continuation (off by default) converges this step whole.
                ("residual_continuation", false.into()),
            ],
        );
        let last = model.body().unwrap().last;
        (last, model)
    };
    let (with, with_model) = run(true);
    let (without, without_model) = run(false);
    eprintln!(
        "discarded iterations: forecast {}, none {}; substeps {} and {}",
        with.discarded_iterations, without.discarded_iterations, with.substeps, without.substeps
    );
    assert_eq!((with.substeps, without.substeps), (2, 2));
    assert!(
        with.discarded_iterations + 200 < without.discarded_iterations,
        "{} against {}",
        with.discarded_iterations,
        without.discarded_iterations
    );
    assert_eq!(with.picard_iterations, without.picard_iterations);
    assert_eq!(
        with_model.body().unwrap().velocity,
        without_model.body().unwrap().velocity
    );
}

/// A Newton attempt that first moves away from the last step's solution and then converges:
/// the A2.1 dam at t = 64.0 s. The plain implicit attempt's change is 0.31 at its first
/// iteration, then 0.7-2 for eight iterations, and it converges at its 44th. The
/// stagnation window ignores the first two iterations, so it does not end this attempt: the
/// step converges whole (without that, it was cut at its 9th iteration and the step halved,
/// with 436 iterations in all against 108). The line search is off, so that the step's
/// lagged attempt comes after the implicit ones as when this was recorded.
#[test]
fn an_attempt_that_moves_away_first_is_not_cut_by_the_stagnation_window() {
    let model = step_from(
        "a2_1_plateau_t64.0.bin",
        64.0,
        &[("line_search", false.into())],
    );
    let last = reported(&model);
    assert_eq!(last.substeps, 1);
    assert_eq!(last.discarded_iterations, 0);
    assert!(last.picard_iterations < 130, "{}", last.picard_iterations);
    let speed = largest_speed(&model);
    assert!((speed - 1.745e-2).abs() < 0.01 * 1.745e-2, "{speed}");
}

/// A step that converges only at the last halving: the A2.1 dam at t = 135.5 s, the slide
/// stopped (B = 1.29 m), recorded from a coupled run. Every try down to 8 pieces fails; at
/// 16 pieces the attempts run to their whole caps (no stagnation window, no convergence
/// forecast), and the step converges. With the early exits also at the last halving this
/// step failed and ended the run. With the damped lagged attempts (`line_search` off); with
/// the line search the step is whole, see below. With the velocity floor of that time (1e-6
/// m/s): with the default, the step converges at once (see the next test).
#[test]
fn the_last_halving_gives_every_attempt_its_whole_cap() {
    let model = step_from(
        "a2_1_last_halving_t135.5.bin",
        135.5,
        &[
            ("line_search", false.into()),
            ("velocity_floor", 1e-6.into()),
            // The early exit of that time (with no window the step converges whole).
            ("stagnation_window", 8.into()),
        ],
    );
    let last = reported(&model);
    assert_eq!(last.substeps, 16);
}

/// The same near-rest step (A2.1, t = 135.5 s, slide stopped, rms speed 2.3e-5 m/s) with the
/// default velocity floor (1e-3 m/s): velocity changes are then measured against 1e-3 m/s,
/// so the iteration stops once they are below 1e-7 m/s rms (1e-8 m in the step) instead of
/// 1e-4 of the creep speed itself. The implicit Newton attempt converges in 4 iterations to
/// a body at rest (measured: largest speed 5.65e-5 m/s; 12 iterations in all: 4 LDLT, 4 of
/// the exact attempt, ended when its line search found no decrease, 4 partial Newton). With the floor at 1e-6 m/s the
/// implicit attempts could not reach 1e-4 of a 2e-5 m/s creep, the step fell back to the
/// lagged yield stress, and that solution slides a surface node at 9.2e-3 m/s: the fallback,
/// not the body, made it move.
/// The state was recorded with a lagged countdown running; it is cleared, to take the step
/// as the default (`lagged_steps_after_failure` = 0) does.
#[test]
fn a_body_at_rest_converges_implicitly_with_the_default_velocity_floor() {
    let run = |floor: f64| {
        let state = std::fs::read(format!("{DATA}/a2_1_last_halving_t135.5.bin")).unwrap();
        let mut model = restored(&[("velocity_floor", floor.into())], &state);
        let body = model.body_mut().unwrap();
        body.lagged_steps_left = 0;
        body.lagged_period = 0;
        model.do_step(135.5, 0.1).unwrap();
        model
    };
    let (default, tight) = (run(1e-3), run(1e-6));
    let (d, t) = (reported(&default), reported(&tight));
    assert_eq!((d.substeps, d.fallbacks), (1, 0));
    assert_eq!(d.converged_by, Some(AttemptKind::Newton));
    assert!(d.picard_iterations <= 14, "{}", d.picard_iterations);
    assert!(
        largest_speed(&default) < 1e-4,
        "{}",
        largest_speed(&default)
    );
    assert_eq!(t.fallbacks, 1);
    assert!(largest_speed(&tight) > 5e-3, "{}", largest_speed(&tight));
}

fn largest_difference(a: &SolidModel, b: &SolidModel) -> f64 {
    let (a, b) = (a.body().unwrap(), b.body().unwrap());
    a.velocity
        .iter()
        .zip(&b.velocity)
        .map(|(u, v)| (u[0] - v[0]).hypot(u[1] - v[1]))
        .fold(0.0, f64::max)
}

/// The line search solves the same lagged problem as the damping, in fewer iterations: the
/// A2.1 step at t = 48.4 s with the yield stress lagged from the start takes 45 iterations
/// damped and 18 line-searched (measured), one substep each, and the two velocity fields
/// agree to 1e-3 of the largest speed (measured: 6.5e-6 m/s against 2.18e-2 m/s). The
/// iteration tolerance is 1e-4 relative, in the root mean square; the largest node difference
/// is measured against the largest speed.
#[test]
fn the_line_search_finds_the_same_lagged_solution_in_fewer_iterations() {
    let run = |line_search: bool| {
        step_from(
            "a2_1_failing_t48.4.bin",
            48.4,
            &[
                ("lag_yield_pressure", true.into()),
                ("line_search", line_search.into()),
            ],
        )
    };
    let (searched, damped) = (run(true), run(false));
    let (s, d) = (searched.body().unwrap().last, damped.body().unwrap().last);
    let difference = largest_difference(&searched, &damped);
    let speed = largest_speed(&damped);
    eprintln!(
        "iterations: line search {}, damped {}; substeps {} and {}; largest speed {speed:.4e} m/s, largest difference {difference:.3e} m/s",
        s.picard_iterations, d.picard_iterations, s.substeps, d.substeps
    );
    assert_eq!((s.substeps, d.substeps), (1, 1));
    assert!(
        2 * s.picard_iterations <= d.picard_iterations,
        "{} against {}",
        s.picard_iterations,
        d.picard_iterations
    );
    assert!(difference < 1e-3 * speed, "{difference} against {speed}");
}

/// The step of `the_last_halving_gives_every_attempt_its_whole_cap` (A2.1, t = 135.5 s),
/// which the damped iteration converges only at 16 pieces, is one step with the line search
/// on its lagged attempt: 20 iterations at a step length of 1/16 bring it into Newton's
/// basin, then it converges in 3 (measured: 27 iterations in all, 4 of them the cheap first
/// attempt's, one substep). Without the exemption from the stagnation window that attempt
/// was cut at its 11th iteration and the step halved.
#[test]
fn the_line_search_takes_the_last_halving_step_whole() {
    let model = step_from(
        "a2_1_last_halving_t135.5.bin",
        135.5,
        &[("line_search", true.into())],
    );
    let last = reported(&model);
    assert_eq!(last.substeps, 1);
    assert_eq!(last.fallbacks, 1);
    assert!(last.picard_iterations < 60, "{}", last.picard_iterations);
}

/// Reusing the LU (GMRES preconditioned with an earlier iteration's factors) changes the
/// cost of the iterations, not the iteration: on the recorded near-yield A1 step both take
/// the same attempts to the same solution, within the iteration tolerance (1e-3 of the
/// largest speed here), with a fraction of the factorisations (measured: 30 iterations
/// both, 4 of them LDLT; factorisations 30 and 12, with 160 GMRES iterations; the largest
/// velocity difference 1.9e-12 m/s).
#[test]
fn reusing_the_lu_solves_the_same_step_with_fewer_factorisations() {
    let run = |reuse: bool| recorded_step(&[("reuse_factorisation", reuse.into())]);
    let (reused, fresh) = (run(true), run(false));
    let (r, f) = (reported(&reused), reported(&fresh));
    eprintln!(
        "factorisations: reused {} (GMRES iterations {}), fresh {}",
        r.factorisations, r.krylov_iterations, f.factorisations
    );
    assert_eq!(f.krylov_iterations, 0);
    assert_eq!(f.factorisations, f.picard_iterations);
    assert_eq!((r.substeps, f.substeps), (1, 1));
    assert_eq!((r.fallbacks, f.fallbacks), (0, 0));
    assert!(
        r.picard_iterations.abs_diff(f.picard_iterations) <= 2,
        "{} against {}",
        r.picard_iterations,
        f.picard_iterations
    );
    assert!(
        2 * r.factorisations <= f.factorisations,
        "{} against {}",
        r.factorisations,
        f.factorisations
    );
    let difference = largest_difference(&reused, &fresh);
    let speed = largest_speed(&fresh);
    eprintln!("largest speed {speed:.4e} m/s, largest difference {difference:.3e} m/s");
    assert!(difference < 1e-3 * speed, "{difference} against {speed}");
}

/// After a step that the cheap LDLT attempt did not converge and Newton needed many
/// iterations for (the recorded near-yield A1 step: 4 LDLT, then 22 exact), the next step
/// leaves the LDLT attempt out; the flag is in the state, so a restored model takes the
/// next step identically.
#[test]
fn a_flowing_body_leaves_out_the_ldlt_attempt_and_a_restored_one_too() {
    let mut model = recorded_step(&[]);
    let first = reported(&model);
    assert_eq!(first.converged_by, Some(AttemptKind::ExactNewton));
    assert_eq!(first.attempt_iterations[AttemptKind::Ldlt as usize], 4);
    assert!(model.body().unwrap().skip_ldlt_attempt);
    let saved = model.get_state().unwrap();
    let text = std::fs::read_to_string(format!("{DATA}/a1_near_yield_params.json")).unwrap();
    let params: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut restored = SolidModel::new();
    restored.instantiate(&params).unwrap();
    restored.enter_initialization(0.0, 300.0).unwrap();
    restored.exit_initialization().unwrap();
    restored.set_state(&saved).unwrap();
    assert!(restored.body().unwrap().skip_ldlt_attempt);
    model.do_step(52.1, 0.1).unwrap();
    restored.do_step(52.1, 0.1).unwrap();
    let second = reported(&model);
    assert_eq!(second.attempt_iterations[AttemptKind::Ldlt as usize], 0);
    assert_eq!(model.get_state().unwrap(), restored.get_state().unwrap());
}

/// Newton with the exact tangent (the PSPG time scale's dependence on mu included) on two
/// sliding A2.1 steps (lagged countdowns cleared, as the default takes them), against the
/// attempts without it:
/// - t = 64.0 s: both converge implicitly to the same velocities (within 1e-3 of the
///   largest speed, 1.745e-2 m/s): the exact attempt in 6 iterations, without it plain
///   Newton fails (16) and the adaptive weight converges in 44 (measured);
/// - t = 48.4 s: without it every implicit attempt fails and the step falls back to the
///   lagged yield stress (largest speed 2.18e-2 m/s); the exact attempt converges
///   implicitly (measured: 5 iterations, largest speed 2.585e-2 m/s).
#[test]
fn the_exact_tangent_converges_sliding_steps_in_a_few_iterations() {
    let exact_of = |s: &StepStats| s.attempt_iterations[AttemptKind::ExactNewton as usize];
    let run = |file: &str, t: f64, pspg: bool| {
        let state = std::fs::read(format!("{DATA}/{file}")).unwrap();
        let mut model = restored(&[("pspg_tangent", pspg.into())], &state);
        let body = model.body_mut().unwrap();
        body.lagged_steps_left = 0;
        body.lagged_period = 0;
        model.do_step(t, 0.1).unwrap();
        model
    };
    let plateau = |pspg: bool| run("a2_1_plateau_t64.0.bin", 64.0, pspg);
    let (exact, partial) = (plateau(true), plateau(false));
    let (e, p) = (reported(&exact), reported(&partial));
    assert_eq!((e.fallbacks, e.substeps), (0, 1));
    assert_eq!(e.converged_by, Some(AttemptKind::ExactNewton));
    assert!(exact_of(&e) <= 8, "{}", exact_of(&e));
    assert_eq!((p.fallbacks, p.substeps), (0, 1));
    assert_eq!(exact_of(&p), 0);
    assert!(
        3 * e.picard_iterations < p.picard_iterations,
        "{} against {}",
        e.picard_iterations,
        p.picard_iterations
    );
    let difference = largest_difference(&exact, &partial);
    let speed = largest_speed(&partial);
    assert!(difference < 1e-3 * speed, "{difference} against {speed}");

    let failing = |pspg: bool| run("a2_1_failing_t48.4.bin", 48.4, pspg);
    let (e, p) = (reported(&failing(true)), reported(&failing(false)));
    assert_eq!((e.fallbacks, e.substeps), (0, 1));
    assert_eq!(e.converged_by, Some(AttemptKind::ExactNewton));
    assert!(exact_of(&e) <= 8, "{}", exact_of(&e));
    assert_eq!(p.fallbacks, 1, "without it the implicit attempts fail");
}

/// A step of the second A2.1 slide (t = 80.5 s of a coupled run with the exact-tangent
/// attempt) where that attempt, ended as soon as its change grows, leaves Newton's basin at
/// once and the older implicit attempts fail too: without `exact_line_search` the step falls
/// back to the lagged yield stress (measured: 90 iterations, largest speed 1.274e-2 m/s).
/// With it (the default) the exact attempt backtracks along its Newton direction instead and
/// converges implicitly (measured: 19 iterations, 1.128e-2 m/s).
#[test]
fn the_line_search_on_the_exact_attempt_converges_a_step_implicitly() {
    let run = |search: bool| {
        step_from(
            "a2_1_exact_diverges_t80.5.bin",
            80.5,
            // Without the continuation (off by default), which converges this step with either.
            &[
                ("exact_line_search", search.into()),
                ("residual_continuation", false.into()),
            ],
        )
    };
    let (searched, default) = (run(true), run(false));
    let (s, d) = (reported(&searched), reported(&default));
    assert_eq!(
        d.fallbacks, 1,
        "without the line search the step falls back to the lagged yield stress"
    );
    assert_eq!((s.fallbacks, s.substeps), (0, 1));
    assert_eq!(s.converged_by, Some(AttemptKind::ExactNewton));
    assert!(s.picard_iterations <= 30, "{}", s.picard_iterations);
    // The implicit solution creeps slower than the lagged one (by 11 % measured).
    assert!(
        largest_speed(&searched) < 0.95 * largest_speed(&default),
        "{} against {}",
        largest_speed(&searched),
        largest_speed(&default)
    );
}

/// Every recorded hard step of `tests/data` (the near-yield A1 step, the A2.1 slide and the
/// body near rest after it), taken as a default run takes it (lagged countdowns cleared):
/// implicit, whole (no fallback, no halving), converged by the exact attempt or the
/// partial-tangent Newton after it. Before the exact attempt's line search (numerics
/// `exact_line_search = false`) four of the seven fell back to the lagged yield stress.
/// The sliding steps and the near-yield A1 step end in the exact attempt (measured: 4-22
/// iterations of it; the A1 step ended in the partial one, after 12 exact and 20 partial,
/// while the stagnation window of 8 cut the exact attempt); the near-rest one in the
/// partial one, within the 60-iteration cap.
#[test]
fn every_recorded_step_converges_implicitly() {
    let steps = [
        ("a1_near_yield_t52.0.bin", 52.0, AttemptKind::ExactNewton),
        ("a2_1_failing_t48.4.bin", 48.4, AttemptKind::ExactNewton),
        ("a2_1_failing_t57.0.bin", 57.0, AttemptKind::ExactNewton),
        ("a2_1_halving_t60.7.bin", 60.7, AttemptKind::ExactNewton),
        ("a2_1_plateau_t64.0.bin", 64.0, AttemptKind::ExactNewton),
        (
            "a2_1_exact_diverges_t80.5.bin",
            80.5,
            AttemptKind::ExactNewton,
        ),
        ("a2_1_last_halving_t135.5.bin", 135.5, AttemptKind::Newton),
    ];
    for (file, t, by) in steps {
        let state = std::fs::read(format!("{DATA}/{file}")).unwrap();
        let mut model = restored(&[], &state);
        let body = model.body_mut().unwrap();
        body.lagged_steps_left = 0;
        body.lagged_period = 0;
        model.do_step(t, 0.1).unwrap();
        eprint!("{file}: ");
        let last = reported(&model);
        assert_eq!((last.fallbacks, last.substeps), (0, 1), "{file}");
        assert_eq!(last.converged_by, Some(by), "{file}");
        assert!(
            last.picard_iterations <= 40,
            "{file}: {}",
            last.picard_iterations
        );
    }
}

/// The largest nodal velocity difference of two solutions [m/s].
fn velocity_misfit(a: &SolidModel, b: &SolidModel) -> f64 {
    let (va, vb) = (&a.body().unwrap().velocity, &b.body().unwrap().velocity);
    va.iter()
        .zip(vb)
        .map(|(x, y)| (x[0] - y[0]).hypot(x[1] - y[1]))
        .fold(0.0, f64::max)
}

/// The stress-velocity Newton (`numerics.newton_linearisation = "stress_velocity"`,
/// docs/nonlinear-solver.md) solves the same discrete equations. On every recorded hard
/// step of `tests/data` (lagged countdowns cleared) it converges implicitly and whole (no
/// fallback, no halving) within the cap, at the default tolerance and at 1e-6, and the
/// default-tolerance solution is within `own` of the tight one at every node, relative to
/// the larger of the largest speed and the 1e-3 m/s velocity floor: 1e-4 where the exact
/// attempt ends quadratically (measured 7e-9 to 7.1e-7 sliding, 3.9e-6 near rest at 135.5
/// s), 2e-3 on the near-yield A1 step, whose partial-tangent tail converges linearly
/// (measured 1.22e-3; the primal's 1.17e-3). On the sliding A2.1 steps the primal solution
/// is within the same 1e-4 of it (measured 1.9e-9 to 7.0e-6). Near rest it is not (measured
/// 0.41: the primal chain's partial-tangent attempt stops on a slow tail, at a scaled
/// residual of 6.4e-4 against 4.6e-6, and does not converge to 1e-6 implicitly): printed,
/// not asserted. The impact step of B2a.3 is not here: neither converges it implicitly.
#[test]
fn the_stress_velocity_newton_converges_the_recorded_steps_implicitly() {
    let steps = [
        // (state, time, tolerance of its own solution, sliding)
        ("a1_near_yield_t52.0.bin", 52.0, 2e-3, false),
        ("a2_1_failing_t48.4.bin", 48.4, 1e-4, true),
        ("a2_1_failing_t57.0.bin", 57.0, 1e-4, true),
        ("a2_1_halving_t60.7.bin", 60.7, 1e-4, true),
        ("a2_1_plateau_t64.0.bin", 64.0, 1e-4, true),
        ("a2_1_exact_diverges_t80.5.bin", 80.5, 1e-4, true),
        ("a2_1_last_halving_t135.5.bin", 135.5, 1e-4, false),
    ];
    let run = |file: &str, t: f64, linearisation: &str, tolerance: f64| {
        let state = std::fs::read(format!("{DATA}/{file}")).unwrap();
        let mut model = restored(
            &[
                ("newton_linearisation", linearisation.into()),
                ("picard_tolerance", tolerance.into()),
            ],
            &state,
        );
        let body = model.body_mut().unwrap();
        body.lagged_steps_left = 0;
        body.lagged_period = 0;
        model.do_step(t, 0.1).unwrap();
        model
    };
    for (file, t, tolerance, sliding) in steps {
        let dual = run(file, t, "stress_velocity", 1e-4);
        let tight = run(file, t, "stress_velocity", 1e-6);
        let primal = run(file, t, "primal", 1e-4);
        for (name, model) in [("default tolerance", &dual), ("tolerance 1e-6", &tight)] {
            eprint!("{file}, {name}: ");
            let last = reported(model);
            assert_eq!((last.fallbacks, last.substeps), (0, 1), "{file}, {name}");
            assert!(
                last.picard_iterations <= 60,
                "{file}: {}",
                last.picard_iterations
            );
        }
        let scale = largest_speed(&tight).max(1e-3);
        let (own, against_primal) = (
            velocity_misfit(&dual, &tight) / scale,
            velocity_misfit(&primal, &tight) / scale,
        );
        eprintln!(
            "  misfit to the tight solution (of {scale:.3e} m/s): stress-velocity {own:.3e}, primal {against_primal:.3e}"
        );
        assert!(own < tolerance, "{file}: {own:.3e}");
        if sliding {
            assert!(against_primal < 1e-4, "{file}: primal {against_primal:.3e}");
        }
    }
}

/// The exact refinement (`numerics.exact_refinement`, off by default) corrects a damped
/// answer that is not a solution and leaves one that is. Two steps of a coupled A2.1 with
/// the case defaults (`a2_1m_params.json`), both converged by the partial-tangent Newton
/// (1) after the exact attempt's line search ended: at t = 97.3 s (the body nearly at rest
/// after the first slide, largest speed 2e-3 m/s) its answer stopped at a scaled residual
/// of 3.6e-4, where the exact attempt ends at 1e-6 to 1e-9; refined (3 exact iterations)
/// the velocity moves by 2.0e-2 of the largest speed at the node that moves most (the
/// largest speed from 1.928e-3 to 1.961e-3 m/s; the adaptive attempt's answer, 1.745e-3,
/// refined to the same 1.961e-3 in a trial with the attempts' order swapped). At t = 43.9 s
/// (sliding, 7.7e-3 m/s) the damped answer is a solution already: refined in one
/// iteration, it moves by 1.4e-4 of the largest speed. Both stay implicit, converged by (1), refined (not `unrefined`).
#[test]
fn the_exact_refinement_corrects_a_damped_answer_that_is_not_a_solution() {
    let run = |file: &str, t: f64, refine: bool| {
        let state = std::fs::read(format!("{DATA}/{file}")).unwrap();
        let mut model = restored_with(
            "a2_1m_params.json",
            &[("exact_refinement", refine.into())],
            &state,
        );
        model.do_step(t, 0.1).unwrap();
        model
    };
    for (file, t, moved_at_least, moved_at_most) in [
        ("a2_1m_rest_t97.3.bin", 97.3, 1e-2, 3e-2),
        ("a2_1m_slide_t43.9.bin", 43.9, 0.0, 1e-3),
    ] {
        let (damped, refined) = (run(file, t, false), run(file, t, true));
        for model in [&damped, &refined] {
            let last = reported(model);
            assert_eq!((last.fallbacks, last.substeps), (0, 1), "{file}");
            assert_eq!(last.converged_by, Some(AttemptKind::Newton), "{file}");
        }
        assert_eq!(reported(&refined).unrefined, 0, "{file}");
        let moved = velocity_misfit(&damped, &refined) / largest_speed(&refined);
        eprintln!("{file}: the refinement moved the velocity by {moved:.3e} of the largest speed");
        assert!(
            (moved_at_least..=moved_at_most).contains(&moved),
            "{file}: the refinement moved the answer by {moved:.3e} of the largest speed"
        );
    }
}

/// With the exact refinement a damped attempt that reached its cap is finished by the
/// exact Newton from its iterate of smallest update: a slide step of a coupled A2.1 with
/// the case defaults (t = 61.8 s, B = 0.49 m) where (1) and (2) both reached their caps
/// and the lagged yield stress gave the answer (131 iterations) converges implicitly, by
/// (1) and 11 exact iterations after it (74 in all). Its answer is the step's solution: at
/// a hundred times tighter tolerance (1e-6) the same within 1e-3 of the largest speed at
/// every node (measured 2.8e-8: the exact Newton ends quadratically), both implicit. The
/// lagged answer it replaces differs from it by more than 1 % of the largest speed
/// (measured 2.2 %).
#[test]
fn the_exact_refinement_finishes_a_damped_attempt_that_reached_its_cap() {
    let run = |overrides: &[(&str, serde_json::Value)]| {
        let state = std::fs::read(format!("{DATA}/a2_1m_slide_t61.8.bin")).unwrap();
        let mut model = restored_with("a2_1m_params.json", overrides, &state);
        model.do_step(61.8, 0.1).unwrap();
        model
    };
    let lagged = run(&[]);
    let refined = run(&[("exact_refinement", true.into())]);
    let tight = run(&[
        ("exact_refinement", true.into()),
        ("picard_tolerance", 1e-6.into()),
    ]);
    assert_eq!(reported(&lagged).converged_by, Some(AttemptKind::Lagged));
    for model in [&refined, &tight] {
        let last = reported(model);
        assert_eq!((last.fallbacks, last.substeps, last.unrefined), (0, 1, 0));
        assert_eq!(last.converged_by, Some(AttemptKind::Newton));
    }
    let top = largest_speed(&tight);
    let misfit = velocity_misfit(&refined, &tight) / top;
    let lag_error = velocity_misfit(&lagged, &tight) / top;
    eprintln!("against the tight solution: refined {misfit:.3e}, lagged {lag_error:.3e}");
    assert!(misfit < 1e-3, "{misfit:.3e}");
    assert!(lag_error > 1e-2, "{lag_error:.3e}");
}
