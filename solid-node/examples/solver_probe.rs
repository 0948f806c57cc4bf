//! The cost of faer's sparse factorisations on the solid's monolithic pattern (3 unknowns
//! per node, Case A and Case B sized meshes), with benign quasi-definite values, so that the
//! figures do not depend on the physics:
//!
//!     CARGO_TARGET_DIR=/work/target-solid cargo run -p solid-node --no-default-features --example solver_probe
//!
//! SUPERNODAL=1 forces faer's supernodal LDLT (the solid's choice); without it faer picks
//! (simplicial at Case A's size).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymmetricOrdering,
};
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{Pair, SparseColMat, SymbolicSparseColMat};
use faer::Side;
use std::time::Instant;

fn main() {
    faer::set_global_parallelism(faer::Par::Seq);
    let par = faer::Par::Seq;
    for tris in [3400usize, 8000] {
        let mesh =
            solid_node::mesh::mesh_polygon(&[[0.0, 0.0], [3.4, 0.0], [1.9, 1.0], [1.5, 1.0]], tris)
                .expect("mesh");
        let n = 3 * mesh.nodes.len();
        let mut pairs = vec![];
        for t in &mesh.triangles {
            for &i in t {
                for ci in 0..3 {
                    for &j in t {
                        for cj in 0..3 {
                            pairs.push(Pair::new(3 * i + ci, 3 * j + cj));
                        }
                    }
                }
            }
        }
        let (sym, argsort) =
            SymbolicSparseColMat::try_new_from_indices(n, n, &pairs).expect("pattern");
        let vals: Vec<f64> = pairs
            .iter()
            .map(|p| {
                if p.row == p.col {
                    if p.row % 3 == 2 {
                        -10.0
                    } else {
                        10.0
                    }
                } else {
                    -0.1
                }
            })
            .collect();
        let m = SparseColMat::new_from_argsort(sym.clone(), &argsort, &vals).expect("matrix");

        let t0 = Instant::now();
        let slu = SymbolicLu::try_new(sym.as_ref()).expect("symbolic LU");
        let lu_symbolic = t0.elapsed();
        let t1 = Instant::now();
        let lu = Lu::try_new_with_symbolic(slu, m.as_ref()).expect("LU");
        let lu_numeric = t1.elapsed();
        let mut x = faer::Mat::<f64>::from_fn(n, 1, |i, _| i as f64);
        let ts = Instant::now();
        lu.solve_in_place(x.as_mut());
        let lu_solve = ts.elapsed();

        let t2 = Instant::now();
        let s = factorize_symbolic_cholesky(
            sym.as_ref(),
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams {
                supernodal_flop_ratio_threshold: if std::env::var_os("SUPERNODAL").is_some() {
                    faer::sparse::linalg::SupernodalThreshold::FORCE_SUPERNODAL
                } else {
                    faer::sparse::linalg::SupernodalThreshold::AUTO
                },
                ..Default::default()
            },
        )
        .expect("symbolic LDLT");
        let ldlt_symbolic = t2.elapsed();
        let mut l = vec![0.0f64; s.len_val()];
        let t3 = Instant::now();
        let mut mem =
            MemBuffer::new(s.factorize_numeric_ldlt_scratch::<f64>(par, Default::default()));
        let ldlt = s
            .factorize_numeric_ldlt::<f64>(
                &mut l,
                m.as_ref(),
                Side::Lower,
                LdltRegularization::default(),
                par,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .expect("LDLT");
        let ldlt_numeric = t3.elapsed();
        let mut y = faer::Mat::<f64>::from_fn(n, 1, |i, _| i as f64);
        let ts = Instant::now();
        ldlt.solve_in_place_with_conj(
            faer::Conj::No,
            y.as_mut(),
            par,
            MemStack::new(&mut MemBuffer::new(s.solve_in_place_scratch::<f64>(1, par))),
        );
        let ldlt_solve = ts.elapsed();
        let diff = (0..n)
            .map(|i| (x[(i, 0)] - y[(i, 0)]).abs())
            .fold(0.0, f64::max);
        println!(
            "{} triangles, {n} unknowns, {} non-zeros: LU symbolic {lu_symbolic:?} numeric {lu_numeric:?} solve {lu_solve:?}; LDLT symbolic {ldlt_symbolic:?} numeric {ldlt_numeric:?} solve {ldlt_solve:?}; max |x_lu - x_ldlt| {diff:.1e}",
            mesh.triangles.len(),
            m.compute_nnz()
        );
    }
}
