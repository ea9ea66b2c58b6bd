//! Figures of a run computed step by step from what the zones reported.

use serde::{Deserialize, Serialize};
use vavswarm_proto::paper::{F_PER_K as K_TO_F, c_to_f};

/// Accumulates the paper's heat-transfer figures: per-zone mean temperature, the mean
/// instantaneous spread between the warmest and the coldest zone (ΔT) and the mean
/// instantaneous variance across zones (σ²T).
#[derive(Debug, Clone, Default)]
pub struct ZoneSpread {
    steps: u64,
    zone_sums_c: Vec<f64>,
    spread_sum_k: f64,
    variance_sum_k2: f64,
}

/// The result of a [`ZoneSpread`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpreadFigures {
    pub steps: u64,
    /// Mean temperature of each zone, °F.
    #[serde(deserialize_with = "crate::nan::vec")]
    pub zone_mean_f: Vec<f64>,
    /// Mean over zones and steps, °F.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub mean_f: f64,
    /// Mean of max − min zone temperature at each step, °F.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub delta_t_f: f64,
    /// Mean of the population variance of zone temperatures at each step, °F².
    #[serde(deserialize_with = "crate::nan::f64")]
    pub variance_f2: f64,
}

impl ZoneSpread {
    /// Adds one step's zone temperatures (°C). Steps with a different zone count than the
    /// first, or with a non-finite value, are skipped and not counted.
    pub fn add(&mut self, temperatures_c: &[f64]) {
        if temperatures_c.is_empty() || temperatures_c.iter().any(|t| !t.is_finite()) {
            return;
        }
        if self.zone_sums_c.is_empty() {
            self.zone_sums_c = vec![0.0; temperatures_c.len()];
        } else if self.zone_sums_c.len() != temperatures_c.len() {
            return;
        }
        let n = temperatures_c.len() as f64;
        let mean = temperatures_c.iter().sum::<f64>() / n;
        let (lo, hi) = temperatures_c
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &t| {
                (lo.min(t), hi.max(t))
            });
        self.spread_sum_k += hi - lo;
        self.variance_sum_k2 += temperatures_c
            .iter()
            .map(|t| (t - mean).powi(2))
            .sum::<f64>()
            / n;
        for (sum, t) in self.zone_sums_c.iter_mut().zip(temperatures_c) {
            *sum += t;
        }
        self.steps += 1;
    }

    /// The figures so far (zeros before the first step).
    pub fn figures(&self) -> SpreadFigures {
        let steps = self.steps.max(1) as f64;
        let zone_mean_f: Vec<f64> = self.zone_sums_c.iter().map(|s| c_to_f(s / steps)).collect();
        let mean_f = if zone_mean_f.is_empty() {
            0.0
        } else {
            zone_mean_f.iter().sum::<f64>() / zone_mean_f.len() as f64
        };
        SpreadFigures {
            steps: self.steps,
            zone_mean_f,
            mean_f,
            delta_t_f: self.spread_sum_k / steps * K_TO_F,
            variance_f2: self.variance_sum_k2 / steps * K_TO_F * K_TO_F,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_and_variance_match_hand_computation() {
        let mut s = ZoneSpread::default();
        s.add(&[20.0, 22.0]); // spread 2 K, variance 1 K²
        s.add(&[21.0, 21.0]); // spread 0, variance 0
        s.add(&[f64::NAN, 1.0]); // skipped
        s.add(&[1.0, 2.0, 3.0]); // wrong zone count: skipped
        let f = s.figures();
        assert_eq!(f.steps, 2);
        assert!((f.delta_t_f - 1.0 * 1.8).abs() < 1e-12);
        assert!((f.variance_f2 - 0.5 * 3.24).abs() < 1e-12);
        assert!((f.zone_mean_f[0] - (20.5 * 1.8 + 32.0)).abs() < 1e-12);
        assert!((f.zone_mean_f[1] - (21.5 * 1.8 + 32.0)).abs() < 1e-12);
        assert!((f.mean_f - (21.0 * 1.8 + 32.0)).abs() < 1e-12);
    }
}
