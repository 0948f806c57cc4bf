//! Compensated summation for the reported totals: a grid of 1e5 cells summed naively loses
//! up to ~1e-12 relative (many additions of the same full-cell area round the same way),
//! which would hide the mapping's own accuracy behind the report's.

/// Neumaier's compensated sum: error about one rounding of the result, independent of the
/// number of terms; sequential, so the same inputs give the same bytes.
#[derive(Debug, Clone, Copy, Default)]
pub struct Sum {
    sum: f64,
    compensation: f64,
}

impl Sum {
    pub fn add(&mut self, x: f64) {
        let t = self.sum + x;
        if self.sum.abs() >= x.abs() {
            self.compensation += (self.sum - t) + x;
        } else {
            self.compensation += (x - t) + self.sum;
        }
        self.sum = t;
    }

    /// Add another compensated sum (its total and its correction).
    pub fn merge(&mut self, other: &Sum) {
        self.add(other.sum);
        self.compensation += other.compensation;
    }

    pub fn value(&self) -> f64 {
        self.sum + self.compensation
    }
}

/// Compensated sum of an iterator.
pub fn sum(values: impl IntoIterator<Item = f64>) -> f64 {
    let mut s = Sum::default();
    for v in values {
        s.add(v);
    }
    s.value()
}

#[cfg(test)]
mod tests {
    #[test]
    fn recovers_what_naive_summation_loses() {
        // 1 + 1e6 times 1e-16: naive summation keeps 1 (each addition rounds away).
        let values = std::iter::once(1.0).chain(std::iter::repeat_n(1e-16, 1_000_000));
        let s = super::sum(values);
        assert!((s - (1.0 + 1e-10)).abs() < 1e-15, "{s}");
    }
}
