//! The variable-coefficient pressure Poisson equation `div((beta n / rho) grad p) dt = div(u*)`
//! over the wet cells, solved by faer's sparse Cholesky. The matrix is symmetric positive
//! definite as long as every wet region touches a zero-pressure cell (the free surface or an
//! outflow boundary). The symbolic factorisation (ordering and elimination tree) depends only
//! on which cells are wet, so it is kept while that set is unchanged, which is most steps
//! once the flow is established.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{MatMut, Side};

/// The lower triangle of the pressure matrix in compressed columns.
#[derive(Debug, Default, Clone)]
pub struct LowerCsc {
    pub col_ptr: Vec<usize>,
    pub row_idx: Vec<usize>,
    pub values: Vec<f64>,
}

impl LowerCsc {
    pub fn clear(&mut self) {
        self.col_ptr.clear();
        self.row_idx.clear();
        self.values.clear();
        self.col_ptr.push(0);
    }
}

/// Sparse Cholesky with the symbolic analysis cached by wet-cell pattern.
#[derive(Default)]
pub struct PressureSolver {
    /// The wet cells (grid indices, increasing) the cached analysis belongs to.
    pattern: Vec<u32>,
    symbolic: Option<(SymbolicSparseColMat<usize>, SymbolicLlt<usize>)>,
    /// How many symbolic analyses were computed (a statistic for benchmarks).
    pub symbolic_builds: u64,
    /// How many solves reused the cached analysis.
    pub symbolic_reuses: u64,
}

impl PressureSolver {
    /// Solve `A p = rhs` in place, `A` given by its lower triangle. `wet` identifies the
    /// sparsity pattern (the wet cells in grid order).
    pub fn solve(&mut self, wet: &[u32], a: &LowerCsc, rhs: &mut [f64]) -> Result<(), String> {
        let n = rhs.len();
        if n == 0 {
            return Ok(());
        }
        let reuse = self.symbolic.is_some() && self.pattern == wet;
        if !reuse {
            let sym = SymbolicSparseColMat::<usize>::new_checked(
                n,
                n,
                a.col_ptr.clone(),
                None,
                a.row_idx.clone(),
            );
            let llt = SymbolicLlt::try_new(sym.as_ref(), Side::Lower)
                .map_err(|e| format!("symbolic Cholesky analysis failed: {e:?}"))?;
            self.symbolic = Some((sym, llt));
            self.pattern.clear();
            self.pattern.extend_from_slice(wet);
            self.symbolic_builds += 1;
        } else {
            self.symbolic_reuses += 1;
        }
        let Some((sym, llt_sym)) = &self.symbolic else {
            return Err("no symbolic factorisation".into());
        };
        let mat = SparseColMatRef::new(sym.as_ref(), &a.values);
        let llt = Llt::try_new_with_symbolic(llt_sym.clone(), mat, Side::Lower).map_err(|e| {
            format!("Cholesky factorisation failed ({e:?}): a wet region without a free surface or outflow?")
        })?;
        llt.solve_in_place(MatMut::from_column_major_slice_mut(rhs, n, 1));
        Ok(())
    }

    /// Forget the cached analysis (after a state restore, say).
    pub fn reset(&mut self) {
        self.symbolic = None;
        self.pattern.clear();
    }
}
