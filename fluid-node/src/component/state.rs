//! The fluid's saved state (`get_state` / `set_state`): the bytes of the whole solver
//! state, and their restoring into a fluid of the same dimension and grid.

use crate::solver::FluidSolver;
use schemas::ModelError;

/// The first bytes of a saved state, by dimension: a state restores only into a fluid of
/// its own dimension (and grid).
const STATE_MAGIC: &[u8; 8] = b"FLUIDST1";
const STATE_MAGIC_3D: &[u8; 8] = b"FLUIDST3";

fn state_magic(dimension: usize) -> &'static [u8; 8] {
    if dimension == 3 {
        STATE_MAGIC_3D
    } else {
        STATE_MAGIC
    }
}

/// A grid's cell counts as `nx x nz` (2D) or `nx x ny x nz` (3D).
fn cells_text(cells: &[usize]) -> String {
    cells
        .iter()
        .map(|n| n.to_string())
        .collect::<Vec<_>>()
        .join(" x ")
}

/// The whole state, little-endian: the magic of the dimension, the cell counts, the
/// sub-step counter, the balance, porosity, f, the face velocities of each axis, pressure,
/// and the pressure pattern (one byte per cell).
pub(super) fn save<const D: usize>(s: &FluidSolver<D>) -> Vec<u8> {
    let faces: usize = s.u.iter().map(Vec::len).sum();
    let mut out = Vec::with_capacity(8 * (4 * s.porosity.len() + faces) + 128);
    out.extend_from_slice(state_magic(D));
    for n in s.grid().cells {
        out.extend_from_slice(&(n as u64).to_le_bytes());
    }
    out.extend_from_slice(&s.substeps.to_le_bytes());
    let b = &s.balance;
    for v in [
        b.inflow,
        b.outflow,
        b.stored_initial,
        b.porosity_exchange,
        b.clipping,
    ] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    let arrays = [&s.porosity, &s.fraction]
        .into_iter()
        .chain(s.u.iter())
        .chain([&s.pressure]);
    for arr in arrays {
        for v in arr.iter() {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out.extend(s.pattern_mask().iter().map(|&m| u8::from(m)));
    out
}

/// Restore what [`save`] wrote, refusing a state of another dimension or grid.
pub(super) fn restore<const D: usize>(
    s: &mut FluidSolver<D>,
    state: &[u8],
) -> Result<(), ModelError> {
    let cells = s.grid().cells;
    let magic = state_magic(D);
    let other = 5 - D;
    if state.len() >= 8 && &state[..8] == state_magic(other) {
        return Err(ModelError::BadState(format!(
            "this is a {other}D fluid state ({:?}), but this fluid is {D}D ({} cells)",
            std::str::from_utf8(state_magic(other)).unwrap_or("?"),
            cells_text(&cells)
        )));
    }
    let ncell = s.porosity.len();
    let faces: usize = s.u.iter().map(Vec::len).sum();
    let expected = 8 + 8 * (D + 1) + 8 * 5 + 8 * (ncell * 3 + faces) + ncell;
    if state.len() != expected || &state[..8] != magic {
        return Err(ModelError::BadState(format!(
            "fluid state must be {expected} bytes starting with {:?}, got {} bytes",
            std::str::from_utf8(magic).unwrap_or("?"),
            state.len()
        )));
    }
    let word = |k: usize| -> [u8; 8] {
        let mut w = [0u8; 8];
        w.copy_from_slice(&state[8 + 8 * k..16 + 8 * k]);
        w
    };
    if (0..D).any(|a| u64::from_le_bytes(word(a)) != cells[a] as u64) {
        return Err(ModelError::BadState(format!(
            "state is for another grid (this one is {})",
            cells_text(&cells)
        )));
    }
    s.substeps = u64::from_le_bytes(word(D));
    let f = |k: usize| f64::from_le_bytes(word(k));
    s.balance.inflow = f(D + 1);
    s.balance.outflow = f(D + 2);
    s.balance.stored_initial = f(D + 3);
    s.balance.porosity_exchange = f(D + 4);
    s.balance.clipping = f(D + 5);
    let mut k = D + 6;
    let FluidSolver {
        porosity,
        fraction,
        u,
        pressure,
        ..
    } = s;
    let arrays = [porosity, fraction]
        .into_iter()
        .chain(u.iter_mut())
        .chain([pressure]);
    for arr in arrays {
        for v in arr.iter_mut() {
            *v = f(k);
            k += 1;
        }
    }
    let mask: Vec<bool> = state[8 + 8 * k..].iter().map(|&b| b != 0).collect();
    s.set_pattern_mask(&mask)
        .map_err(|e| ModelError::BadState(e.to_string()))
}
