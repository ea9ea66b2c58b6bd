//! Identification: for `identification_days` an exciting policy (ON in working hours, OFF
//! otherwise, each zone inverted during random spells), every transition that crossed the
//! bus stored as a [`Sample`], then the fit on all but the last `holdout_days` (reported),
//! the refit on all of them, and while controlling a re-identification every
//! `refit_every_days` on the last `refit_window_days`.

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::MpcError;
use super::controller::{MpcController, Seen};
use super::model::{self, Features, PredictionErrors, Sample, ThermalModel};

/// How well the identified model predicts the held-out days.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IdentificationReport {
    /// The feature set.
    pub features: Features,
    /// Samples the reported model was fitted on (the control model is then refitted on
    /// these and the held-out ones).
    pub training_samples: usize,
    /// One-step errors on the held-out days.
    pub held_out: PredictionErrors,
    /// Transitions that could not be used (NaN, a zone not under our policy, a gap).
    pub skipped_samples: u64,
}

impl MpcController {
    /// Fits on the samples: reports the held-out errors, then refits on all of them.
    pub(super) fn identify(&mut self) -> Result<(), MpcError> {
        let c = &self.config;
        let (training, held_out) = self.split_samples(self.elapsed_h - c.holdout_days * 24.0);
        let reported = ThermalModel::fit_with(&training, c.features, c.energy_terms, c.ridge)?;
        let all: Vec<Sample> = training
            .into_iter()
            .chain(held_out.iter().cloned())
            .collect();
        let model = ThermalModel::fit_with(&all, c.features, c.energy_terms, c.ridge)?;
        self.report = Some(IdentificationReport {
            features: c.features,
            training_samples: all.len() - held_out.len(),
            held_out: model::prediction_errors(&reported, &held_out),
            skipped_samples: self.stats.skipped_samples,
        });
        self.model = Some(model);
        self.refit_at_h = self.elapsed_h + c.refit_every_days * 24.0;
        if c.refit_every_days == 0.0 {
            self.samples = Vec::new();
        }
        Ok(())
    }

    /// The stored samples completed up to `split_h` and those after it.
    fn split_samples(&self, split_h: f64) -> (Vec<Sample>, Vec<Sample>) {
        let (before, after): (Vec<_>, Vec<_>) =
            self.samples.iter().partition(|(h, _)| *h <= split_h);
        let strip = |v: Vec<&(f64, Sample)>| v.into_iter().map(|(_, s)| s.clone()).collect();
        (strip(before), strip(after))
    }

    /// Re-identification on the recent window: a model fitted on all of it but its last
    /// `refit_every_days` replaces the current one if it predicts those days at least as
    /// well (one-step temperature error over persistence's, plus the relative energy
    /// error), and is then refitted on the whole window. Closed-loop data can be poor in
    /// excitation; the comparison keeps a fit on it from making the model worse.
    pub(super) fn refit(&mut self) {
        let c = &self.config;
        self.refit_at_h = self.elapsed_h + c.refit_every_days * 24.0;
        let oldest = self.elapsed_h - c.refit_window_days * 24.0;
        self.samples.retain(|(h, _)| *h > oldest);
        let (older, latest) = self.split_samples(self.elapsed_h - c.refit_every_days * 24.0);
        let Some(current) = &self.model else { return };
        let score = |e: &PredictionErrors| {
            e.temperature_rmse_f / e.persistence_rmse_f.max(1e-9) + e.energy_relative_error
        };
        let candidate = ThermalModel::fit_with(&older, c.features, c.energy_terms, c.ridge);
        let (now, new) = match &candidate {
            Ok(m) if !latest.is_empty() => (
                model::prediction_errors(current, &latest),
                model::prediction_errors(m, &latest),
            ),
            _ => {
                self.stats.refits_dropped += 1;
                return;
            }
        };
        let refitted = if score(&new) <= score(&now) {
            let all: Vec<Sample> = older.into_iter().chain(latest).collect();
            ThermalModel::fit_with(&all, c.features, c.energy_terms, c.ridge).ok()
        } else {
            None
        };
        match refitted {
            Some(m) => {
                self.model = Some(m);
                self.last_refit = Some(new);
                self.stats.refits += 1;
            }
            None => self.stats.refits_dropped += 1,
        }
    }

    /// Stores the transition from the previous step to `seen` (policies as reported).
    pub(super) fn record(&mut self, seen: &Seen, reported: &[Option<bool>], energy_j: f64) {
        let Some(previous) = self.previous.take() else {
            return;
        };
        let consecutive = match (previous.step, seen.step) {
            (Some(a), Some(b)) => b == a + 1,
            _ => true,
        };
        let finite = seen.temperatures_f.iter().all(|t| t.is_finite()) && energy_j.is_finite();
        let action = reported
            .iter()
            .enumerate()
            .try_fold(0usize, |a, (i, p)| p.map(|on| a | (usize::from(on) << i)));
        match action {
            Some(action) if consecutive && finite => {
                self.samples.push((
                    self.elapsed_h,
                    Sample {
                        temperatures_f: previous.temperatures_f,
                        outdoor_f: previous.outdoor_f,
                        working: previous.working,
                        action,
                        next_temperatures_f: seen.temperatures_f.clone(),
                        energy_j,
                    },
                ));
                self.stats.samples += 1;
            }
            _ => self.stats.skipped_samples += 1,
        }
    }

    /// The exciting policy of the identification.
    pub(super) fn excite(&mut self, working: bool) -> usize {
        let (start, stop) = (self.config.excite_start_prob, self.config.excite_stop_prob);
        let mut action = 0;
        for (i, spell) in self.spells.iter_mut().enumerate() {
            let flip: f64 = self.rng.random();
            if flip < if *spell { stop } else { start } {
                *spell = !*spell;
            }
            if working != *spell {
                action |= 1 << i;
            }
        }
        action
    }
}
