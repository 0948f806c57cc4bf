//! Resistance of the rockfill to the flow through it (docs/MODEL.md section 1):
//! `D(u) = (a + b |u|) u` per unit volume, which the fluid loses as `n D`.

use serde::{Deserialize, Serialize};

/// The resistance law, a case choice.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum ResistanceLaw {
    /// Ergun coefficients from the porosity and the grain size (the default):
    /// `k = n^3 D50^2 / (150 (1 - n)^2)`, `D = mu/k u + 1.75/sqrt(150) rho/(sqrt(k) n^1.5) |u| u`.
    Ergun {
        /// Mean grain size D50 \[m\].
        #[serde(default = "default_d50")]
        d50: f64,
    },
    /// A user quadratic law `D = alpha mu u + beta rho |u| u` (from permeameter data).
    Quadratic {
        /// Linear coefficient alpha [1/m^2].
        alpha: f64,
        /// Quadratic coefficient beta [1/m].
        beta: f64,
    },
    /// No resistance (D = 0 everywhere).
    None,
}

/// D50 of the reference rockfill \[m\] (docs/MODEL.md section 5).
pub fn default_d50() -> f64 {
    0.03504
}

impl Default for ResistanceLaw {
    fn default() -> Self {
        ResistanceLaw::Ergun { d50: default_d50() }
    }
}

/// Porosity above which a cell counts as open water, with no resistance. The Ergun
/// permeability grows without bound as n -> 1; the law vanishes there (docs/MODEL.md).
pub const OPEN_WATER_POROSITY: f64 = 1.0 - 1e-9;

impl ResistanceLaw {
    /// Check the coefficients; a message naming the bad one.
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            ResistanceLaw::Ergun { d50 } if !(d50.is_finite() && d50 > 0.0) => {
                Err(format!("resistance.d50 must be a positive length in m, got {d50}"))
            }
            ResistanceLaw::Quadratic { alpha, beta }
                if !(alpha.is_finite() && alpha >= 0.0 && beta.is_finite() && beta >= 0.0) =>
            {
                Err(format!(
                    "resistance.alpha [1/m2] and resistance.beta [1/m] must be finite and >= 0, got {alpha}, {beta}"
                ))
            }
            _ => Ok(()),
        }
    }

    /// Coefficients `(a, b)` of `D = (a + b |u|) u` [Pa s/m^2, kg/m^4] at porosity `n`.
    pub fn coefficients(&self, n: f64, mu: f64, rho: f64) -> (f64, f64) {
        if n >= OPEN_WATER_POROSITY {
            return (0.0, 0.0);
        }
        match *self {
            ResistanceLaw::Ergun { d50 } => {
                let n = n.max(1e-3);
                let k = n.powi(3) * d50 * d50 / (150.0 * (1.0 - n).powi(2));
                let a = mu / k;
                let b = 1.75 / 150f64.sqrt() * rho / (k.sqrt() * n.powf(1.5));
                (a, b)
            }
            ResistanceLaw::Quadratic { alpha, beta } => (alpha * mu, beta * rho),
            ResistanceLaw::None => (0.0, 0.0),
        }
    }

    /// `D(u)` per unit volume for a Darcy velocity `u` [N/m^3].
    pub fn force<const D: usize>(&self, n: f64, mu: f64, rho: f64, u: [f64; D]) -> [f64; D] {
        let (a, b) = self.coefficients(n, mu, rho);
        let mut speed_sq = u[0] * u[0];
        for v in &u[1..] {
            speed_sq += v * v;
        }
        let c = a + b * speed_sq.sqrt();
        u.map(|v| c * v)
    }
}

/// A piecewise-linear hydrograph Q(t), held constant outside its table.
#[derive(Debug, Clone, PartialEq)]
pub struct Hydrograph {
    /// (time [s], discharge of the whole flume [m^3/s]), strictly increasing in time.
    points: Vec<(f64, f64)>,
}

impl Hydrograph {
    pub fn new(points: &[[f64; 2]]) -> Result<Self, String> {
        if points.is_empty() {
            return Err("hydrograph needs at least one (t, Q) row".into());
        }
        for (k, p) in points.iter().enumerate() {
            if !(p[0].is_finite() && p[1].is_finite() && p[1] >= 0.0) {
                return Err(format!(
                    "hydrograph row {k} = {p:?}: t must be finite and Q >= 0 m3/s"
                ));
            }
            if k > 0 && p[0] <= points[k - 1][0] {
                return Err(format!("hydrograph row {k}: times must increase strictly"));
            }
        }
        Ok(Hydrograph {
            points: points.iter().map(|p| (p[0], p[1])).collect(),
        })
    }

    /// Discharge at time t [m^3/s].
    pub fn discharge(&self, t: f64) -> f64 {
        let p = &self.points;
        if t <= p[0].0 {
            return p[0].1;
        }
        for w in p.windows(2) {
            let ((t0, q0), (t1, q1)) = (w[0], w[1]);
            if t <= t1 {
                return q0 + (q1 - q0) * (t - t0) / (t1 - t0);
            }
        }
        p[p.len() - 1].1
    }

    /// Exact integral of Q over [t0, t1] [m^3].
    pub fn volume(&self, t0: f64, t1: f64) -> f64 {
        // Break points inside the interval make the trapezoid rule exact piecewise.
        let mut ts = vec![t0];
        ts.extend(
            self.points
                .iter()
                .map(|p| p.0)
                .filter(|&t| t > t0 && t < t1),
        );
        ts.push(t1);
        ts.windows(2)
            .map(|w| 0.5 * (self.discharge(w[0]) + self.discharge(w[1])) * (w[1] - w[0]))
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ergun_coefficients_match_a_hand_computation() {
        // n = 0.41, D50 = 35.04 mm: k = 0.41^3 0.03504^2 / (150 0.59^2) = 1.6206e-6 m^2.
        let (a, b) = ResistanceLaw::default().coefficients(0.41, 1e-3, 1000.0);
        let k = 0.41f64.powi(3) * 0.03504f64.powi(2) / (150.0 * 0.59f64.powi(2));
        assert!((k - 1.6206e-6).abs() / 1.6206e-6 < 1e-4, "k = {k}");
        assert!((a - 1e-3 / k).abs() / a < 1e-12);
        let b_hand = 1.75 / 150f64.sqrt() * 1000.0 / (k.sqrt() * 0.41f64.powf(1.5));
        assert!((b - b_hand).abs() / b < 1e-12);
        assert_eq!(
            ResistanceLaw::default().coefficients(1.0, 1e-3, 1000.0),
            (0.0, 0.0)
        );
    }

    #[test]
    fn hydrograph_is_piecewise_linear_and_integrates_exactly() {
        let h = Hydrograph::new(&[[0.0, 0.0], [10.0, 1.0], [20.0, 1.0]]).expect("valid");
        assert_eq!(h.discharge(5.0), 0.5);
        assert_eq!(h.discharge(30.0), 1.0);
        assert!((h.volume(0.0, 20.0) - 15.0).abs() < 1e-12);
        // t/10 from 5 to 10 s gives 3.75, then 1 m3/s for 5 s.
        assert!((h.volume(5.0, 15.0) - 8.75).abs() < 1e-12);
        assert!(Hydrograph::new(&[[1.0, 0.0], [1.0, 1.0]]).is_err());
    }
}
