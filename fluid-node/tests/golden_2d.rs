//! The 2D results pinned bit for bit: the solver is one source for 2D and 3D (the dimension
//! a const parameter), and its 2D instantiation must do the same floating-point operations
//! in the same order as the 2D-only solver it replaced. The hashes below were produced by
//! that 2D-only solver through this same code path (the component, in process); any change
//! of a bit in any field, the balance or the saved state fails here.

use fluid_node::cases::{case_a, case_b, CoreDam};
use fluid_node::{FluidModel, FluidParams};
use schemas::{Model, Value};

/// FNV-1a over the little-endian bytes: a fixed, dependency-free hash.
fn fnv1a(bytes: impl IntoIterator<Item = u8>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn hash_f64(values: &[f64]) -> u64 {
    fnv1a(values.iter().flat_map(|v| v.to_bits().to_le_bytes()))
}

/// Run `params` until at least `substeps` sub-steps are done (coupling steps of 0.1 s) and
/// hash every output: (sub-steps, [pressure, f, u_x faces, u_z faces, balance, state]).
fn run(params: &FluidParams, substeps: u64) -> (u64, [u64; 6]) {
    let mut model = FluidModel::new();
    model
        .instantiate(&serde_json::to_value(params).expect("json"))
        .expect("instantiate");
    model.enter_initialization(0.0, 1e3).expect("enter");
    model.exit_initialization().expect("exit");
    let (mut t, mut done) = (0.0, 0u64);
    while done < substeps {
        done += model.do_step(t, 0.1).expect("step").substeps as u64;
        t += 0.1;
    }
    let mut field = |name: &str| match model.get(name).expect(name) {
        Value::Field(f) => hash_f64(&f.data),
        other => panic!("{name}: not a field: {other:?}"),
    };
    let fields = [
        field("pressure"),
        field("wet_fraction"),
        field("velocity_faces_x"),
        field("velocity_faces_z"),
    ];
    let balance: Vec<f64> = [
        "inflow_volume",
        "outflow_volume",
        "stored_volume",
        "porosity_exchange_volume",
        "clipping_volume",
        "water_balance_error",
    ]
    .iter()
    .map(|name| match model.get(name).expect(name) {
        Value::F64 { value } => value,
        other => panic!("{name}: not a number: {other:?}"),
    })
    .collect();
    let state = fnv1a(model.get_state().expect("state"));
    (
        done,
        [
            fields[0],
            fields[1],
            fields[2],
            fields[3],
            hash_f64(&balance),
            state,
        ],
    )
}

fn check(name: &str, got: (u64, [u64; 6]), expected: (u64, [u64; 6])) {
    println!("{name}: {got:?}");
    assert_eq!(
        got, expected,
        "{name}: the 2D bits changed (sub-steps, [pressure, f, u_x, u_z, balance, state])"
    );
}

/// A1 at 5 cm: the porous rockfill, a rising hydrograph through the inlet, outflow at the
/// toe and the top, filling from still water at 0.3 m.
fn a1() -> FluidParams {
    let mut p = case_a(0.05, 0.02546, Some(0.3)).expect("case A1");
    p.hydrograph = vec![[0.0, 0.0], [4.0, 0.05], [100.0, 0.05]];
    p
}

#[test]
fn a1_in_2d_keeps_its_bits() {
    check("A1 cholesky", run(&a1(), 600), GOLDEN_A1_CHOLESKY);
}

#[test]
fn a1_in_2d_with_the_multigrid_keeps_its_bits() {
    let mut p = a1();
    p.pressure_solver = fluid_node::pressure::PressureMethod::Multigrid;
    check("A1 multigrid", run(&p, 600), GOLDEN_A1_MULTIGRID);
}

#[test]
fn b1a_in_2d_keeps_its_bits() {
    // The core (an obstacle), the jet entering above it, outflow above the inlet.
    let p = case_b(0.05, 0.00593, CoreDam::High).expect("case B1a");
    check("B1a cholesky", run(&p, 600), GOLDEN_B1A);
}

const GOLDEN_A1_CHOLESKY: (u64, [u64; 6]) = (
    602,
    [
        17911697262844676971,
        5848550811546278474,
        13565838093807699199,
        13616883921170295529,
        16162879390654557508,
        10154848249669806254,
    ],
);
const GOLDEN_A1_MULTIGRID: (u64, [u64; 6]) = (
    602,
    [
        11208681067556518279,
        8335838003079395677,
        816191894200017079,
        13769185271399208916,
        16446113358342928999,
        10587527656446227836,
    ],
);
const GOLDEN_B1A: (u64, [u64; 6]) = (
    601,
    [
        3130407723979823659,
        6869654786102952050,
        4176853256310222937,
        8615659229275378289,
        5523061259088848536,
        14837064913124866403,
    ],
);
