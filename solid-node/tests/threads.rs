//! Determinism across thread counts: the element loops run on rayon's pool, but the element
//! systems are collected and scattered in element order, so a step gives the same bytes on 1
//! and on 2 threads.

use schemas::Model;
use solid_node::component::SolidModel;

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");

/// The state after one step from the recorded sliding A2.1 state at t = 57.0 s (several
/// Newton iterations, line searches and GMRES solves), on a pool of `threads` threads.
fn state_after_step(threads: usize) -> Vec<u8> {
    state_after("a2_1_failing_t57.0.bin", 57.0, "primal", threads)
}

/// The state after one step from the recorded state `file` at time `t`, with the Newton
/// linearisation `linearisation`, on a pool of `threads` threads.
fn state_after(file: &str, t: f64, linearisation: &str, threads: usize) -> Vec<u8> {
    let mut params: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(format!("{DATA}/a1_near_yield_params.json")).unwrap(),
    )
    .unwrap();
    params["numerics"]["newton_linearisation"] = linearisation.into();
    let state = std::fs::read(format!("{DATA}/{file}")).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut model = SolidModel::new();
        model.instantiate(&params).unwrap();
        model.enter_initialization(0.0, 300.0).unwrap();
        model.exit_initialization().unwrap();
        model.set_state(&state).unwrap();
        model.do_step(t, 0.1).unwrap();
        let last = model.body().unwrap().last;
        assert!(last.picard_iterations > 2, "{last:?}");
        model.get_state().unwrap()
    })
}

#[test]
fn a_step_gives_the_same_bytes_on_one_and_two_threads() {
    let one = state_after_step(1);
    let two = state_after_step(2);
    assert_eq!(one.len(), two.len());
    assert!(
        one == two,
        "the states after the step differ between 1 and 2 threads"
    );
}

/// The same with the stress-velocity Newton (its S per element, updated in parallel) on the
/// near-rest A2.1 step at t = 135.5 s, which its exact attempt converges in 11 iterations
/// after 4 of LDLT, both carrying S.
#[test]
fn a_stress_velocity_step_gives_the_same_bytes_on_one_and_two_threads() {
    let file = "a2_1_last_halving_t135.5.bin";
    let one = state_after(file, 135.5, "stress_velocity", 1);
    let two = state_after(file, 135.5, "stress_velocity", 2);
    assert!(
        one == two,
        "the states after the step differ between 1 and 2 threads"
    );
}
