//! The constitutive law of the rockfill (docs/MODEL.md section 2): a Bingham plastic regularised
//! after Papanastasiou, with a Mohr-Coulomb yield stress tau_0 = p'_s tan(phi') + c,
//! cohesionless (c = 0) as docs/MODEL.md has it unless the case sets `material.cohesion`.
//!
//! Two optional laws replace the two constants (docs/decisions/0013): [`friction`], the
//! Barton-Kjaernsli friction angle that falls with the normal stress, in the yield stress;
//! [`mu_i`], the rate-dependent friction of a flowing granular material, added to the
//! viscosity. With neither ([`Laws::default`]) every function here evaluates the same
//! expressions, in the same order, as the two-constant law.

pub mod friction;
pub mod mu_i;

pub use friction::{AngleToSlope, BartonKjaernsli};
pub use mu_i::MuI;

/// The optional laws of the rockfill; `None` keeps the two-constant law's part.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Laws {
    /// The friction angle as a function of the normal stress (replaces `tan_friction`).
    pub friction: Option<BartonKjaernsli>,
    /// The rate-dependent part of the friction of the flowing material, added to the
    /// regularised yield stress (its static friction mu_1 is the yield slope).
    pub flow: Option<MuI>,
}

/// Material constants of the regularised Bingham law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rheology {
    /// Fluidised (post-yield) viscosity mu_s [Pa s].
    pub fluidised_viscosity: f64,
    /// Papanastasiou regularisation m \[s\]: the larger, the more rigid the unyielded material.
    pub regularisation: f64,
    /// tan(phi'), phi' the internal friction angle \[1\].
    pub tan_friction: f64,
    /// Cohesion c added to the yield stress \[Pa\]. docs/MODEL.md's rockfill is cohesionless (0);
    /// a constant yield stress (tan_friction = 0) gives the classical Bingham fluid, which
    /// the plane-Poiseuille verification uses.
    pub cohesion: f64,
    /// The optional laws; the default is the two-constant law above.
    pub laws: Laws,
}

/// Equivalent shear rate gamma_dot = sqrt(2 eps:eps) [1/s] of a 2D strain-rate tensor
/// (eps_xx, eps_zz, eps_xz). docs/MODEL.md fixes this form so that gamma_dot equals the shear
/// rate S in simple shear (the source's sqrt(eps:eps/2) is a misprint).
pub fn shear_rate(eps_xx: f64, eps_zz: f64, eps_xz: f64) -> f64 {
    (2.0 * (eps_xx * eps_xx + eps_zz * eps_zz + 2.0 * eps_xz * eps_xz)).sqrt()
}

impl Rheology {
    /// Yield stress tau_0 = max(p'_s, 0) k + c \[Pa\]; tension carries no friction. k is
    /// tan(phi') (`tan_friction`), or the Barton-Kjaernsli slope at sigma'_n = p'_s.
    pub fn yield_stress(&self, effective_pressure: f64) -> f64 {
        match self.laws.friction {
            None => effective_pressure.max(0.0) * self.tan_friction + self.cohesion,
            Some(bk) => {
                let p = effective_pressure.max(0.0);
                p * bk.yield_slope(p) + self.cohesion
            }
        }
    }

    /// d tau_0 / d p'_s for p'_s > 0 \[1\]: tan(phi'), or the Barton-Kjaernsli envelope's
    /// slope k + p' dk/dp' (smaller than k where the angle falls with the stress).
    pub fn yield_stress_slope(&self, effective_pressure: f64) -> f64 {
        match self.laws.friction {
            None => self.tan_friction,
            Some(bk) => bk.yield_stress_slope(effective_pressure),
        }
    }

    /// Apparent viscosity mu_app = mu_s + tau_0 (1 - exp(-m gamma_dot)) / gamma_dot [Pa s].
    /// With the mu(I) law, plus (mu(I) - mu_1) p'_s / gamma_dot ([`MuI::excess_viscosity`]).
    ///
    /// At gamma_dot -> 0 the limit mu_s + m tau_0 is taken; below gamma_dot m = 1e-6 the
    /// series 1 - x/2 of (1 - e^-x)/x avoids the cancellation of 1 - exp(-x) for tiny x.
    pub fn apparent_viscosity(&self, effective_pressure: f64, shear_rate: f64) -> f64 {
        let tau0 = self.yield_stress(effective_pressure);
        let m = self.regularisation;
        let x = m * shear_rate.abs();
        let factor = if x < 1e-6 {
            m * (1.0 - 0.5 * x)
        } else {
            -(-x).exp_m1() / shear_rate.abs()
        };
        let bingham = self.fluidised_viscosity + tau0 * factor;
        match self.laws.flow {
            None => bingham,
            Some(flow) => bingham + flow.excess_viscosity(effective_pressure, shear_rate.abs()),
        }
    }

    /// d mu_app / d gamma_dot [Pa s^2] at gamma_dot > 0, for Newton's tangent.
    ///
    /// d/dg [(1 - e^-mg)/g] = (x e^-x - (1 - e^-x)) / g^2, x = m g; the series -x^2/2 +
    /// x^3/3 avoids cancellation for small x.
    pub fn viscosity_rate_slope(&self, effective_pressure: f64, shear_rate: f64) -> f64 {
        let tau0 = self.yield_stress(effective_pressure);
        let x = self.regularisation * shear_rate;
        let num = if x < 1e-4 {
            -0.5 * x * x + x * x * x / 3.0
        } else {
            x * (-x).exp() + (-x).exp_m1()
        };
        let bingham = tau0 * num / (shear_rate * shear_rate);
        match self.laws.flow {
            None => bingham,
            Some(flow) => {
                bingham + flow.excess_viscosity_rate_slope(effective_pressure, shear_rate)
            }
        }
    }

    /// d mu_app / d p'_s \[s\] at gamma_dot > 0 and p'_s > 0, for Newton's tangent: the yield
    /// stress's slope times (1 - e^-x) / gamma_dot, plus the mu(I) term's.
    pub fn viscosity_pressure_slope(&self, effective_pressure: f64, shear_rate: f64) -> f64 {
        let x = self.regularisation * shear_rate;
        let bingham = self.yield_stress_slope(effective_pressure) * -(-x).exp_m1() / shear_rate;
        match self.laws.flow {
            None => bingham,
            Some(flow) => {
                bingham + flow.excess_viscosity_pressure_slope(effective_pressure, shear_rate)
            }
        }
    }

    /// phi(gamma_dot) = (1 - exp(-m gamma_dot)) / gamma_dot \[s\], the yield part of mu_app per
    /// unit yield stress (its limit m at rest; the series of [`Self::apparent_viscosity`]
    /// below m gamma_dot = 1e-6).
    pub fn regularised_factor(&self, shear_rate: f64) -> f64 {
        let m = self.regularisation;
        let x = m * shear_rate.abs();
        if x < 1e-6 {
            m * (1.0 - 0.5 * x)
        } else {
            -(-x).exp_m1() / shear_rate.abs()
        }
    }

    /// psi'(gamma_dot) = m exp(-m gamma_dot) \[s\], the slope of the mobilised fraction
    /// psi = 1 - exp(-m gamma_dot) (the equivalent yield-part stress per unit yield stress).
    pub fn mobilised_fraction_slope(&self, shear_rate: f64) -> f64 {
        self.regularisation * (-self.regularisation * shear_rate.abs()).exp()
    }

    /// The mu(I) law's parts of d mu_app / d gamma_dot and d mu_app / d p'_s (zero without
    /// it): the stress-velocity tangent treats the yield part on its own.
    pub fn flow_slopes(&self, effective_pressure: f64, shear_rate: f64) -> (f64, f64) {
        match self.laws.flow {
            None => (0.0, 0.0),
            Some(flow) => (
                flow.excess_viscosity_rate_slope(effective_pressure, shear_rate),
                flow.excess_viscosity_pressure_slope(effective_pressure, shear_rate),
            ),
        }
    }

    /// Equivalent shear stress tau = mu_app gamma_dot \[Pa\] (in simple shear, tau_xz).
    pub fn shear_stress(&self, effective_pressure: f64, shear_rate: f64) -> f64 {
        self.apparent_viscosity(effective_pressure, shear_rate) * shear_rate
    }

    /// Fraction of the yield stress mobilised by the regularisation, 1 - exp(-m gamma_dot).
    pub fn mobilised_fraction(&self, shear_rate: f64) -> f64 {
        -(-self.regularisation * shear_rate.abs()).exp_m1()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law() -> Rheology {
        Rheology {
            fluidised_viscosity: 50.0,
            regularisation: 1.0e4,
            tan_friction: 41f64.to_radians().tan(),
            cohesion: 0.0,
            laws: Laws::default(),
        }
    }

    /// Simple shear u = (S z, 0): eps_xz = S / 2, so gamma_dot = S and tau_xz = 2 mu_app eps_xz
    /// must equal mu_s S + p' tan(phi') (1 - exp(-m S)). Both sides are evaluated independently
    /// (the stress through the tensor, the reference in closed form), so the tolerance is a few
    /// ulps of the largest term: 1e-12 relative.
    #[test]
    fn simple_shear_stress_matches_papanastasiou_formula() {
        let law = law();
        for &p in &[0.0, 10.0, 7.3e3, 2.0e4] {
            for &s in &[1e-9, 1e-6, 1e-5, 1e-4, 1e-3, 0.1, 1.0, 30.0] {
                let eps_xz = 0.5 * s;
                let gd = shear_rate(0.0, 0.0, eps_xz);
                assert!((gd - s).abs() <= 1e-15 * s, "gamma_dot {gd} vs S {s}");
                let tau_xz = 2.0 * law.apparent_viscosity(p, gd) * eps_xz;
                let exact = law.fluidised_viscosity * s
                    + p * law.tan_friction * (1.0 - (-law.regularisation * s).exp());
                let rel = (tau_xz - exact).abs() / exact.abs().max(1e-300);
                assert!(
                    rel < 1e-12,
                    "p {p} S {s}: tau {tau_xz} exact {exact} rel {rel}"
                );
            }
        }
    }

    /// As S -> infinity the stress tends to the Bingham line mu_s S + tau_0: the yield stress is
    /// exactly p' tan(phi'), not twice it (the misprinted gamma_dot would give 2 tau_0).
    #[test]
    fn yield_stress_is_p_tan_phi_not_twice() {
        let law = law();
        let p = 1.0e4;
        let s = 10.0;
        let excess = law.shear_stress(p, s) - law.fluidised_viscosity * s;
        assert!((excess - p * law.tan_friction).abs() < 1e-9 * p);
    }

    /// Tension carries no friction: p' < 0 gives the plain Newtonian mu_s; the limit at rest is
    /// mu_s + m tau_0 (continuous: the series branch agrees with the exact branch to 1e-12).
    #[test]
    fn clipping_and_rest_limit() {
        let law = law();
        assert_eq!(
            law.apparent_viscosity(-5.0e3, 1e-3),
            law.fluidised_viscosity
        );
        let p = 5.0e3;
        let rest = law.apparent_viscosity(p, 0.0);
        assert!(
            (rest - (law.fluidised_viscosity + law.regularisation * p * law.tan_friction)).abs()
                < 1e-9 * rest
        );
        let below = law.apparent_viscosity(p, 0.999e-10);
        let above = law.apparent_viscosity(p, 1.001e-10);
        assert!((below - above).abs() < 1e-9 * rest);
    }

    /// Pure extension eps = diag(e, -e) has gamma_dot = 2 e (the invariant is frame-independent:
    /// it is the simple-shear rate rotated by 45 degrees, S = 2 e).
    #[test]
    fn shear_rate_is_invariant_under_rotation() {
        let e = 0.3;
        let a = shear_rate(e, -e, 0.0);
        let b = shear_rate(0.0, 0.0, e);
        assert!((a - b).abs() < 1e-15 && (a - 2.0 * e).abs() < 1e-15);
    }
}
