//! The MPC's configuration (a section of the swarm file), its defaults and its errors.

use serde::{Deserialize, Serialize};
use vavswarm_proto::paper::DEFAULT_ZONES;

use super::model::{self, EnergyTerms, Features};
use crate::reward::RewardConfig;

/// Steps per block of the horizon: 1 + 2 + 3 + 6 = 12 steps, one hour of 5-minute steps.
pub(crate) const DEFAULT_BLOCKS: [usize; 4] = [1, 2, 3, 6];
/// Most search sweeps per decision.
pub(crate) const DEFAULT_MAX_SWEEPS: u32 = 3;
/// Ridge factor of the fits (on standardised features, per sample).
pub(crate) const DEFAULT_RIDGE: f64 = 1e-6;
/// Simulated days of identification.
pub const DEFAULT_IDENTIFICATION_DAYS: f64 = 14.0;
/// Of those, the last days held out to report the model's errors.
pub(crate) const DEFAULT_HOLDOUT_DAYS: f64 = 3.0;
/// Simulated days between re-identifications while controlling.
pub(crate) const DEFAULT_REFIT_EVERY_DAYS: f64 = 1.0;
/// The window of recent days a re-identification fits on.
pub(crate) const DEFAULT_REFIT_WINDOW_DAYS: f64 = 14.0;
/// Per-step probability that a zone's excitation spell starts.
pub(crate) const DEFAULT_EXCITE_START_PROB: f64 = 0.05;
/// Per-step probability that a spell ends.
pub(crate) const DEFAULT_EXCITE_STOP_PROB: f64 = 0.15;
/// Step length used when the site's calendar does not carry one, h.
pub(crate) const DEFAULT_STEP_HOURS: f64 = 5.0 / 60.0;

/// What can go wrong in the MPC code.
#[derive(Debug, thiserror::Error)]
pub enum MpcError {
    /// A configuration value is out of its range.
    #[error("bad configuration: {0}")]
    Config(String),
    /// A model that does not fit the controller or is malformed.
    #[error("bad model: {0}")]
    Model(String),
    /// A fit that had too little (or degenerate) data.
    #[error("cannot fit: {0}")]
    NotEnoughData(String),
    /// A model's JSON could not be read or written.
    #[error("model JSON: {0}")]
    Json(#[from] serde_json::Error),
}

impl MpcError {
    /// The same error with what was being done in front.
    pub(crate) fn context(self, what: String) -> MpcError {
        match self {
            MpcError::NotEnoughData(m) => MpcError::NotEnoughData(format!("{what}: {m}")),
            MpcError::Model(m) => MpcError::Model(format!("{what}: {m}")),
            other => other,
        }
    }
}

/// The MPC controller's configuration (a section of the swarm file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcConfig {
    /// Zones controlled.
    pub zones: usize,
    /// The loss minimised: the DQN reward's weights and bands.
    pub reward: RewardConfig,
    /// Steps per block of the horizon (the horizon is their sum).
    pub blocks: Vec<usize>,
    /// Most search sweeps per decision.
    pub max_sweeps: u32,
    /// The identification's feature set.
    pub features: Features,
    /// The energy model's zone terms: shared by the zones or each its own.
    pub energy_terms: EnergyTerms,
    /// Ridge factor of the fits.
    pub ridge: f64,
    /// Simulated days of identification.
    pub identification_days: f64,
    /// The last days of identification held out for the report.
    pub holdout_days: f64,
    /// Re-identify while controlling every so many simulated days (0: keep the first
    /// model for good). A model identified in January does not know July.
    pub refit_every_days: f64,
    /// The recent days a re-identification fits on.
    pub refit_window_days: f64,
    /// Per-step probability that a zone's excitation spell starts.
    pub excite_start_prob: f64,
    /// Per-step probability that a spell ends.
    pub excite_stop_prob: f64,
    /// Seed of the excitation.
    pub seed: u64,
    /// Step length when the site's calendar has none, h.
    pub step_hours: f64,
}

impl Default for MpcConfig {
    fn default() -> Self {
        MpcConfig {
            zones: DEFAULT_ZONES,
            reward: RewardConfig::default(),
            blocks: DEFAULT_BLOCKS.to_vec(),
            max_sweeps: DEFAULT_MAX_SWEEPS,
            features: Features::Thermostat,
            energy_terms: EnergyTerms::Shared,
            ridge: DEFAULT_RIDGE,
            identification_days: DEFAULT_IDENTIFICATION_DAYS,
            holdout_days: DEFAULT_HOLDOUT_DAYS,
            refit_every_days: DEFAULT_REFIT_EVERY_DAYS,
            refit_window_days: DEFAULT_REFIT_WINDOW_DAYS,
            excite_start_prob: DEFAULT_EXCITE_START_PROB,
            excite_stop_prob: DEFAULT_EXCITE_STOP_PROB,
            seed: 0,
            step_hours: DEFAULT_STEP_HOURS,
        }
    }
}

impl MpcConfig {
    /// Checks the values; the error names the bad field.
    pub fn validate(&self) -> Result<(), MpcError> {
        let bad = |m: String| Err(MpcError::Config(m));
        if self.zones == 0 || self.zones > model::MAX_ZONES {
            return bad(format!("zones must be 1 to {}", model::MAX_ZONES));
        }
        self.reward
            .validate()
            .map_err(|m| MpcError::Config(format!("reward: {m}")))?;
        if self.blocks.is_empty() || self.blocks.contains(&0) {
            return bad("blocks must be a non-empty list of steps > 0".into());
        }
        if self.max_sweeps == 0 {
            return bad("max_sweeps must be > 0".into());
        }
        if !(self.ridge.is_finite() && self.ridge >= 0.0) {
            return bad("ridge must be finite and ≥ 0".into());
        }
        let days_ok = self.holdout_days.is_finite()
            && self.identification_days.is_finite()
            && 0.0 < self.holdout_days
            && self.holdout_days < self.identification_days;
        if !days_ok {
            return bad("holdout_days must be > 0 and < identification_days".into());
        }
        if !(self.refit_every_days.is_finite() && self.refit_every_days >= 0.0) {
            return bad("refit_every_days must be ≥ 0 (0: never re-identify)".into());
        }
        if self.refit_every_days > 0.0
            && !(self.refit_window_days.is_finite()
                && self.refit_window_days > self.refit_every_days)
        {
            return bad(
                "refit_window_days must be longer than refit_every_days (its last \
                 refit_every_days judge the refit)"
                    .into(),
            );
        }
        for (name, p) in [
            ("excite_start_prob", self.excite_start_prob),
            ("excite_stop_prob", self.excite_stop_prob),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return bad(format!("{name} must be in [0, 1]"));
            }
        }
        if !(self.step_hours.is_finite() && self.step_hours > 0.0) {
            return bad("step_hours must be finite and > 0".into());
        }
        Ok(())
    }

    /// The horizon, steps.
    pub fn horizon(&self) -> usize {
        self.blocks.iter().sum()
    }
}
