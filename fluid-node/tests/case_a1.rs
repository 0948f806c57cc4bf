//! Case A1 uncoupled on a coarse grid (5 cm): the steady seepage profile must fall from the
//! reservoir to the toe and the water must balance. The 2 cm run is the `case_a1` example.

use fluid_node::cases::{case_a, run_to_steady};
use fluid_node::FluidModel;
use schemas::Model;

#[test]
fn coarse_a1_reaches_a_steady_falling_head_profile() {
    let params = case_a(0.05, 0.02546, Some(0.6)).expect("case");
    let mut model = FluidModel::new();
    model
        .instantiate(&serde_json::to_value(&params).expect("json"))
        .expect("instantiate");
    model.enter_initialization(0.0, 300.0).expect("enter");
    model.exit_initialization().expect("exit");
    let profile: Vec<f64> = (0..=15).map(|k| 1.90 + 0.10 * k as f64).collect();
    let run = run_to_steady(&mut model, &profile, 300.0, 0.5, 20.0, false).expect("run");
    let s = model.solver().expect("solver");
    let reservoir = s.bottom_head(-0.5);
    println!(
        "A1 at 5 cm: steady {} at {} s, reservoir head {reservoir:.4} m, profile {:?}",
        run.steady, run.time_reached, run.heads
    );
    assert!(run.steady, "not steady by {} s", run.time_reached);
    // Falls from below the reservoir level to the toe, strictly, at every sensor.
    assert!(run.heads[0].1 < reservoir);
    for w in run.heads.windows(2) {
        assert!(
            w[1].1 < w[0].1,
            "head rises from x = {} to {} m",
            w[0].0,
            w[1].0
        );
    }
    // At the toe only a thin sheet is left (the 2 cm run gives 0.03 m).
    assert!(run.heads[15].1 < 0.06, "toe head {}", run.heads[15].1);
    // The balance closes to round-off without a jet (clipping only): 1e-6.
    assert!(
        s.balance_error().abs() < 1e-6,
        "closure {}",
        s.balance_error()
    );
}
