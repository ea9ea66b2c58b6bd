//! [`MpcController`]: the paper's MPC row, a model-predictive controller over the same joint
//! ON/OFF action and the same loss as the DQN. Read in this order:
//!
//! - this file: the configuration, the protocol (identify, then control), the controller;
//! - [`model`]: the thermal and energy model and its ridge least-squares fit;
//! - [`search`]: the loss of a plan over the horizon and the move-blocked search.
//!
//! **Protocol.** For `identification_days` of simulated time it applies an exciting policy:
//! ON in working hours and OFF otherwise, with each zone's policy inverted during random
//! spells (a seeded two-state Markov chain per zone: a spell starts with probability
//! `excite_start_prob` per step and ends with `excite_stop_prob`, about a quarter of the
//! time in spells of some 35 minutes). Each step's transition, as it crossed the bus, is a
//! sample: the temperatures, outdoor dry-bulb and working hours of the previous step, the
//! policies the zones report were in force during it, and this step's temperatures and
//! `hvac_energy_j`. At the end it fits the model on all but the last `holdout_days`, reports
//! the one-step errors on those ([`IdentificationReport`]), refits on every sample and
//! controls. A fit that fails (too few usable samples) is retried a simulated day later.
//! While controlling it keeps recording, and every `refit_every_days` re-identifies on the
//! last `refit_window_days` ([`MpcController::refit`]'s rule keeps a worse fit out): the
//! building of January is not the building of July (a model identified in January let
//! the zones overheat in summer, 70–86 % of working-hour zone-steps above 74 °F).
//! [`MpcController::with_model`] skips identification with a model saved from another run
//! ([`ThermalModel::to_json`] / [`ThermalModel::from_json`]).
//!
//! **Control.** Each step: the forecast (outdoor dry-bulb by persistence, the current value
//! held over the horizon; working hours from the site's flag now and from the calendar,
//! weekdays 08:00–17:00, ahead), then [`search::search`] over the joint action; the first
//! block's action is applied. Working hours ahead are what makes it pre-condition: within
//! the horizon of 8:00 the comfort loss appears in the plan.
//!
//! A step whose zone count is wrong, or (when controlling) with a reading that is not a
//! number, repeats the last decision (ON in working hours, OFF otherwise, if there is none)
//! and is counted; an unusable transition is not stored and counted.

pub mod model;
pub mod search;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use vavswarm_proto::v1::ComfortPolicy;

use crate::band::{c_to_f, working_hours_ahead};
use crate::controller::{Controller, StepInputs, ZoneDecision};
use crate::dqn::reward::RewardConfig;
pub use model::{EnergyTerms, Features, PredictionErrors, Sample, ThermalModel};

/// Zones of the paper's office.
pub const DEFAULT_ZONES: usize = 6;
/// Steps per block of the horizon: 1 + 2 + 3 + 6 = 12 steps, one hour of 5-minute steps.
pub const DEFAULT_BLOCKS: [usize; 4] = [1, 2, 3, 6];
/// Most search sweeps per decision.
pub const DEFAULT_MAX_SWEEPS: u32 = 3;
/// Ridge factor of the fits (on standardised features, per sample).
pub const DEFAULT_RIDGE: f64 = 1e-6;
/// Simulated days of identification.
pub const DEFAULT_IDENTIFICATION_DAYS: f64 = 14.0;
/// Of those, the last days held out to report the model's errors.
pub const DEFAULT_HOLDOUT_DAYS: f64 = 3.0;
/// Simulated days between re-identifications while controlling.
pub const DEFAULT_REFIT_EVERY_DAYS: f64 = 1.0;
/// The window of recent days a re-identification fits on.
pub const DEFAULT_REFIT_WINDOW_DAYS: f64 = 14.0;
/// Per-step probability that a zone's excitation spell starts.
pub const DEFAULT_EXCITE_START_PROB: f64 = 0.05;
/// Per-step probability that a spell ends.
pub const DEFAULT_EXCITE_STOP_PROB: f64 = 0.15;
/// Step length used when the site's calendar does not carry one, h.
pub const DEFAULT_STEP_HOURS: f64 = 5.0 / 60.0;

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
    fn context(self, what: String) -> MpcError {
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

/// Counters, for logs and the recorder.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct MpcStats {
    /// Steps decided.
    pub steps: u64,
    /// Steps that could not be used (the last decision repeated).
    pub bad_steps: u64,
    /// Transitions stored for identification.
    pub samples: u64,
    /// Transitions that could not be used.
    pub skipped_samples: u64,
    /// Fits that failed (retried a day later).
    pub fit_failures: u64,
    /// Plans rolled out by the last decision's search.
    pub last_evaluations: u32,
    /// Re-identifications that replaced the model.
    pub refits: u64,
    /// Re-identifications dropped: the fit failed, or it predicted the latest days worse.
    pub refits_dropped: u64,
}

/// What one step showed, kept until the next one closes the transition.
#[derive(Debug, Clone)]
struct Seen {
    temperatures_f: Vec<f64>,
    outdoor_f: f64,
    working: bool,
    step: Option<u64>,
}

/// The MPC as a controller.
pub struct MpcController {
    config: MpcConfig,
    model: Option<ThermalModel>,
    report: Option<IdentificationReport>,
    /// Identification samples and the simulated hour each was completed at.
    samples: Vec<(f64, Sample)>,
    previous: Option<Seen>,
    elapsed_h: f64,
    fit_at_h: f64,
    refit_at_h: f64,
    /// The adopted model's errors on the latest days, at the last re-identification.
    last_refit: Option<PredictionErrors>,
    rng: ChaCha8Rng,
    /// Per zone: inside an excitation spell.
    spells: Vec<bool>,
    last_action: Option<usize>,
    stats: MpcStats,
}

impl MpcController {
    /// A controller that identifies its model first.
    pub fn new(config: MpcConfig) -> Result<Self, MpcError> {
        config.validate()?;
        Ok(MpcController {
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            spells: vec![false; config.zones],
            fit_at_h: config.identification_days * 24.0,
            refit_at_h: config.refit_every_days * 24.0,
            last_refit: None,
            config,
            model: None,
            report: None,
            samples: Vec::new(),
            previous: None,
            elapsed_h: 0.0,
            last_action: None,
            stats: MpcStats::default(),
        })
    }

    /// A controller that controls from the first step with `model` (e.g. loaded from a
    /// training run's JSON); it must cover `config.zones` zones.
    pub fn with_model(config: MpcConfig, model: ThermalModel) -> Result<Self, MpcError> {
        model.validate()?;
        if model.zone_count() != config.zones {
            return Err(MpcError::Model(format!(
                "model of {} zones for {} zones",
                model.zone_count(),
                config.zones
            )));
        }
        let mut c = MpcController::new(config)?;
        c.model = Some(model);
        Ok(c)
    }

    /// Its configuration.
    pub fn config(&self) -> &MpcConfig {
        &self.config
    }

    /// The model it controls with, once identified or given.
    pub fn model(&self) -> Option<&ThermalModel> {
        self.model.as_ref()
    }

    /// The identification's report, once identified (`None` with a given model).
    pub fn report(&self) -> Option<&IdentificationReport> {
        self.report.as_ref()
    }

    /// Counters.
    pub fn stats(&self) -> MpcStats {
        self.stats
    }

    /// Fits on the samples: reports the held-out errors, then refits on all of them.
    fn identify(&mut self) -> Result<(), MpcError> {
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
    fn refit(&mut self) {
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
    fn record(&mut self, seen: &Seen, reported: &[Option<bool>], energy_j: f64) {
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
    fn excite(&mut self, working: bool) -> usize {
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

    /// The first action of the best plan from `seen`.
    fn control(&mut self, seen: &Seen, previous: usize, time: &vavswarm_proto::v1::SimTime) {
        let Some(model) = &self.model else { return };
        let c = &self.config;
        let horizon = c.horizon();
        let step_h = step_hours(time, c.step_hours);
        let outdoor = vec![seen.outdoor_f; horizon];
        let working: Vec<bool> = std::iter::once(seen.working)
            .chain((1..=horizon).map(|k| working_hours_ahead(time, k as f64 * step_h)))
            .collect();
        let problem = search::Problem {
            model,
            reward: &c.reward,
            temperatures_f: &seen.temperatures_f,
            previous,
            outdoor_f: &outdoor,
            working: &working,
        };
        let plan = search::search(&problem, &c.blocks, c.max_sweeps);
        self.stats.last_evaluations = plan.evaluations;
        self.last_action = Some(plan.actions[0]);
    }

    /// The last decision again (or ON in working hours, OFF otherwise).
    fn fallback(&self, inputs: &StepInputs) -> Vec<ZoneDecision> {
        let n = inputs.zones.len();
        let all = if inputs.site.working_hours {
            usize::MAX
        } else {
            0
        };
        let action = match self.last_action {
            Some(a) if n == self.config.zones => a,
            _ => all,
        };
        decisions(action, n)
    }
}

/// The step length of `time`, or `default` if it carries none.
fn step_hours(time: &vavswarm_proto::v1::SimTime, default: f64) -> f64 {
    if time.step_hours.is_finite() && time.step_hours > 0.0 {
        time.step_hours
    } else {
        default
    }
}

/// One policy per zone from a joint action.
fn decisions(action: usize, n: usize) -> Vec<ZoneDecision> {
    (0..n)
        .map(|i| {
            ZoneDecision::Policy(if action & (1 << i) != 0 {
                ComfortPolicy::On
            } else {
                ComfortPolicy::Off
            })
        })
        .collect()
}

/// The file a saved MPC model goes into, inside its checkpoint folder.
pub const MODEL_FILE: &str = "mpc-model.json";

impl MpcController {
    /// An MPC controlling with the model saved in checkpoint folder `dir` ([`MODEL_FILE`]).
    pub fn load(config: MpcConfig, dir: &std::path::Path) -> Result<Self, MpcError> {
        let path = dir.join(MODEL_FILE);
        let json = std::fs::read_to_string(&path)
            .map_err(|e| MpcError::Model(format!("cannot read {}: {e}", path.display())))?;
        MpcController::with_model(config, ThermalModel::from_json(&json)?)
    }
}

impl Controller for MpcController {
    fn name(&self) -> &str {
        "mpc"
    }

    fn report(&self) -> serde_json::Value {
        serde_json::json!({
            "identified": self.model.is_some(),
            "identification": self.report,
            "last_refit_latest_days": self.last_refit,
            "horizon_steps": self.config.horizon(),
            "stats": self.stats,
        })
    }

    fn save(&self, dir: &std::path::Path) -> Result<bool, String> {
        let Some(model) = &self.model else {
            return Ok(false);
        };
        let json = model.to_json().map_err(|e| e.to_string())?;
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let path = dir.join(MODEL_FILE);
        std::fs::write(&path, json).map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(true)
    }

    fn start_episode(&mut self, _episode: u32) {
        // No transition across episodes; identification, if unfinished, carries on.
        self.previous = None;
        self.last_action = None;
    }

    fn decide(&mut self, inputs: &StepInputs) -> Vec<ZoneDecision> {
        self.stats.steps += 1;
        let n = self.config.zones;
        if inputs.zones.len() != n {
            self.stats.bad_steps += 1;
            self.previous = None;
            return self.fallback(inputs);
        }
        let site = inputs.site;
        let time = site.time.unwrap_or_default();
        let seen = Seen {
            temperatures_f: inputs
                .zones
                .iter()
                .map(|z| c_to_f(z.temperature_c))
                .collect(),
            outdoor_f: c_to_f(site.outdoor_drybulb_c),
            working: site.working_hours,
            step: site.header.as_ref().map(|h| h.step),
        };
        let usable =
            seen.outdoor_f.is_finite() && seen.temperatures_f.iter().all(|t| t.is_finite());
        // What was in force during the previous step, as the zones report it.
        let reported: Vec<Option<bool>> = inputs
            .zones
            .iter()
            .map(|z| match ComfortPolicy::try_from(z.policy) {
                Ok(ComfortPolicy::On) => Some(true),
                Ok(ComfortPolicy::Off) => Some(false),
                _ => None,
            })
            .collect();
        let adapting = self.config.refit_every_days > 0.0;
        if self.model.is_none() || adapting {
            self.record(&seen, &reported, site.hvac_energy_j);
        }
        self.elapsed_h += step_hours(&time, self.config.step_hours);
        if self.model.is_none() {
            if self.elapsed_h >= self.fit_at_h - 1e-9 && self.identify().is_err() {
                self.stats.fit_failures += 1;
                self.fit_at_h += 24.0;
            }
        } else if adapting && self.elapsed_h >= self.refit_at_h - 1e-9 {
            self.refit();
        }
        self.previous = usable.then(|| seen.clone());
        if self.model.is_none() {
            let action = self.excite(site.working_hours);
            self.last_action = Some(action);
            return decisions(action, n);
        }
        if !usable {
            self.stats.bad_steps += 1;
            return self.fallback(inputs);
        }
        // Switching is counted against the policies in force; a zone not under a policy
        // (fallback) counts as what we last asked of it.
        let asked = self.last_action.unwrap_or(0);
        let previous = reported.iter().enumerate().fold(0, |a, (i, p)| {
            let on = p.unwrap_or(asked & (1 << i) != 0);
            a | (usize::from(on) << i)
        });
        self.control(&seen, previous, &time);
        decisions(self.last_action.unwrap_or(previous), n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::band::f_to_c;
    use crate::dqn::reward::{energy_loss, smoothness_loss, temperature_loss};
    use vavswarm_proto::v1::{Header, SimTime, SiteObservation, ZoneState};

    const STEP_H: f64 = 5.0 / 60.0;
    const STEPS_PER_DAY: u64 = 288;

    /// A six-zone open office as the plant behaves: each zone drifts first order towards
    /// the outdoors, warms with working-hours gains, exchanges heat with its neighbours, and
    /// under ON its thermostat (limited capacity) pulls it into 71–74 °F. Energy: a base
    /// load, a fan share per zone ON, and the heat or cold delivered.
    struct Office {
        t_f: Vec<f64>,
        last_action: usize,
        energy_j: f64,
        step: u64,
        /// From this step on, "summer": 20 °F warmer outdoors, 2 °F/h more gains and three
        /// times faster drift (open windows, sun).
        summer_from: u64,
    }

    impl Office {
        fn new() -> Self {
            Office {
                t_f: vec![66.0; 6],
                last_action: 0,
                energy_j: 0.0,
                step: 0,
                summer_from: u64::MAX,
            }
        }

        fn summer(&self) -> bool {
            self.step >= self.summer_from
        }

        fn time(&self) -> SimTime {
            let day = self.step / STEPS_PER_DAY;
            SimTime {
                // Day 0 is a Monday.
                day_of_week: (day % 7 + 1) as u32 % 7 + 1,
                hour_of_day: (self.step % STEPS_PER_DAY) as f64 * STEP_H,
                step_hours: STEP_H,
                ..Default::default()
            }
        }

        fn outdoor_f(&self) -> f64 {
            let h = self.step as f64 * STEP_H;
            let season = if self.summer() { 20.0 } else { 0.0 };
            55.0 + season
                + 12.0 * ((h - 9.0) / 24.0 * std::f64::consts::TAU).sin()
                + 3.0 * (h / 70.0).sin()
        }

        /// This step's inputs: site (with the previous step's energy) and zone states.
        fn observe(&self) -> (SiteObservation, Vec<ZoneState>) {
            let header = Header {
                step: self.step,
                ..Default::default()
            };
            let time = self.time();
            let site = SiteObservation {
                header: Some(header.clone()),
                time: Some(time),
                outdoor_drybulb_c: f_to_c(self.outdoor_f()),
                working_hours: working_hours_ahead(&time, 0.0),
                hvac_energy_j: self.energy_j,
                zone_count: 6,
                ..Default::default()
            };
            let zones = (0..6)
                .map(|i| ZoneState {
                    header: Some(header.clone()),
                    zone: i as u32,
                    temperature_c: f_to_c(self.t_f[i]),
                    rh_pct: 50.0,
                    policy: if self.step == 0 {
                        ComfortPolicy::Unspecified
                    } else if self.last_action & (1 << i) != 0 {
                        ComfortPolicy::On
                    } else {
                        ComfortPolicy::Off
                    }
                    .into(),
                    ..Default::default()
                })
                .collect();
            (site, zones)
        }

        fn advance(&mut self, action: usize) {
            let o = self.outdoor_f();
            let w = f64::from(u8::from(working_hours_ahead(&self.time(), 0.0)));
            let mut energy = 3e5;
            let before = self.t_f.clone();
            for i in 0..6usize {
                let tau = (3.0 + 0.5 * i as f64) / if self.summer() { 3.0 } else { 1.0 };
                let neighbours: f64 = [i.wrapping_sub(1), i + 1]
                    .iter()
                    .filter_map(|j| before.get(*j))
                    .map(|tj| 0.3 * (tj - before[i]))
                    .sum();
                let solar = if self.summer() { 2.0 } else { 0.0 };
                let gains = (1.5 + 0.3 * i as f64) * w + 0.8 + solar;
                let free = before[i] + STEP_H * ((o - before[i]) / tau + gains + neighbours);
                let capacity = 1.2;
                self.t_f[i] = free;
                if action & (1 << i) != 0 {
                    energy += 1e5;
                    if free < 71.0 {
                        self.t_f[i] = (free + capacity).min(71.0);
                        energy += 5e5 * (self.t_f[i] - free);
                    } else if free > 74.0 {
                        self.t_f[i] = (free - capacity).max(74.0);
                        energy += 7e5 * (free - self.t_f[i]);
                    }
                }
            }
            self.energy_j = energy;
            self.last_action = action;
            self.step += 1;
        }
    }

    fn action_of(decisions: &[ZoneDecision]) -> usize {
        decisions.iter().enumerate().fold(0, |a, (i, d)| match d {
            ZoneDecision::Policy(ComfortPolicy::On) => a | (1 << i),
            _ => a,
        })
    }

    /// Runs `policy` on a fresh office for `steps`; the loss summed from `from` on.
    fn run(
        steps: u64,
        from: u64,
        policy: impl FnMut(&SiteObservation, &[ZoneState]) -> usize,
    ) -> f64 {
        run_on(Office::new(), steps, from, policy)
    }

    /// [`run`] on `office`.
    fn run_on(
        mut office: Office,
        steps: u64,
        from: u64,
        mut policy: impl FnMut(&SiteObservation, &[ZoneState]) -> usize,
    ) -> f64 {
        let reward = RewardConfig::default();
        let mut loss = 0.0;
        for _ in 0..steps {
            let (site, zones) = office.observe();
            let action = policy(&site, &zones);
            let before = office.last_action;
            office.advance(action);
            if office.step > from {
                let (after, _) = office.observe();
                let p = |a: usize| -> Vec<bool> { (0..6).map(|i| a & (1 << i) != 0).collect() };
                loss += energy_loss(&reward, office.energy_j)
                    + smoothness_loss(&reward, &p(before), &p(action))
                    + office
                        .t_f
                        .iter()
                        .map(|t| temperature_loss(&reward, after.working_hours, *t))
                        .sum::<f64>();
            }
        }
        loss
    }

    fn drive(mpc: &mut MpcController, steps: u64) {
        run(steps, u64::MAX, |site, zones| {
            action_of(&mpc.decide(&StepInputs { site, zones }))
        });
    }

    fn short_identification(features: Features) -> MpcConfig {
        MpcConfig {
            identification_days: 5.0,
            holdout_days: 1.0,
            features,
            seed: 11,
            ..MpcConfig::default()
        }
    }

    #[test]
    fn identifies_then_controls_better_than_on_in_working_hours() {
        let mut mpc = MpcController::new(short_identification(Features::Thermostat)).unwrap();
        let identification = 5 * STEPS_PER_DAY;
        let steps = identification + 3 * STEPS_PER_DAY;
        let mut step = 0;
        let mpc_loss = run(steps, identification, |site, zones| {
            let d = mpc.decide(&StepInputs { site, zones });
            assert_eq!(d.len(), 6);
            step += 1;
            assert_eq!(mpc.model().is_some(), step >= identification, "step {step}");
            action_of(&d)
        });
        let report = mpc.report().expect("identified").clone();
        assert_eq!(report.held_out.samples, STEPS_PER_DAY as usize);
        let errors = &report.held_out;
        assert!(
            errors.temperature_rmse_f < 0.5 * errors.persistence_rmse_f,
            "{report:?}"
        );
        assert!(errors.energy_relative_error < 0.1, "{report:?}");
        let all = usize::MAX;
        let baseline = run(steps, identification, |site, _| {
            if site.working_hours { all } else { 0 }
        });
        eprintln!(
            "loss over the control days: MPC {mpc_loss:.0}, ON in working hours {baseline:.0}"
        );
        assert!(
            mpc_loss < 0.8 * baseline,
            "MPC loss {mpc_loss:.0} vs ON in working hours {baseline:.0}"
        );
        let stats = mpc.stats();
        assert_eq!(stats.bad_steps, 0);
        assert_eq!(stats.skipped_samples, 0);
        assert_eq!(stats.samples, steps - 1, "the first step closes none");
        assert!(stats.refits + stats.refits_dropped >= 2, "{stats:?}");
        assert!(stats.last_evaluations > 64);
    }

    #[test]
    fn re_identification_follows_the_season() {
        // Identified over five "winter" days, then summer from day 7 for ten days: the
        // model in use at the end, with and without re-identification, on the last days.
        let (identification, summer) = (5 * STEPS_PER_DAY, 7 * STEPS_PER_DAY);
        let steps = summer + 10 * STEPS_PER_DAY;
        let season = |refit_every_days: f64| {
            let config = MpcConfig {
                refit_every_days,
                refit_window_days: 4.0,
                ..short_identification(Features::Thermostat)
            };
            let mut mpc = MpcController::new(config).unwrap();
            let office = Office {
                summer_from: summer,
                ..Office::new()
            };
            run_on(office, steps, steps, |site, zones| {
                action_of(&mpc.decide(&StepInputs { site, zones }))
            });
            mpc
        };
        let (adapted, frozen) = (season(1.0), season(0.0));
        let stats = adapted.stats();
        assert!(stats.refits >= 3, "{stats:?}");
        let frozen_stats = frozen.stats();
        assert_eq!(frozen_stats.refits + frozen_stats.refits_dropped, 0);
        assert_eq!(
            frozen_stats.samples,
            identification - 1,
            "frozen: stops recording"
        );
        // The adapted controller's window: the last four summer days, as they crossed the bus.
        let latest: Vec<Sample> = adapted.samples.iter().map(|(_, s)| s.clone()).collect();
        assert!(
            latest.len() >= 3 * STEPS_PER_DAY as usize,
            "{}",
            latest.len()
        );
        let error = |m: &MpcController| model::prediction_errors(m.model().unwrap(), &latest);
        let (now, then) = (error(&adapted), error(&frozen));
        eprintln!("summer one-step error: re-identified {now:?}\nfrozen {then:?}");
        assert!(
            now.temperature_rmse_f < 0.5 * then.temperature_rmse_f,
            "re-identified {} °F vs frozen {} °F",
            now.temperature_rmse_f,
            then.temperature_rmse_f
        );
    }

    #[test]
    fn thermostat_features_fit_the_office_better_than_linear_ones() {
        let held_out = |features| {
            let mut mpc = MpcController::new(short_identification(features)).unwrap();
            drive(&mut mpc, 5 * STEPS_PER_DAY);
            mpc.report().unwrap().held_out.clone()
        };
        let thermostat = held_out(Features::Thermostat);
        let linear = held_out(Features::Linear);
        eprintln!("thermostat {thermostat:?}\nlinear {linear:?}");
        assert!(thermostat.temperature_rmse_f < 0.5 * linear.temperature_rmse_f);
        assert!(thermostat.energy_rmse_j < 0.5 * linear.energy_rmse_j);
    }

    #[test]
    fn a_saved_model_controls_at_once_and_bad_readings_do_not_panic() {
        let mut mpc = MpcController::new(short_identification(Features::Thermostat)).unwrap();
        drive(&mut mpc, 5 * STEPS_PER_DAY);
        let json = mpc.model().unwrap().to_json().unwrap();
        let model = ThermalModel::from_json(&json).unwrap();
        let mut c = MpcController::with_model(MpcConfig::default(), model.clone()).unwrap();
        assert!(c.report().is_none());
        let mut office = Office::new();
        for _ in 0..300 {
            let (site, zones) = office.observe();
            let d = c.decide(&StepInputs {
                site: &site,
                zones: &zones,
            });
            assert_eq!(d.len(), 6);
            office.advance(action_of(&d));
        }
        let (site, mut zones) = office.observe();
        let last = decisions(c.last_action.unwrap(), 6);
        zones[2].temperature_c = f64::NAN;
        let d = c.decide(&StepInputs {
            site: &site,
            zones: &zones,
        });
        assert_eq!(d, last, "the last decision again");
        let d = c.decide(&StepInputs {
            site: &site,
            zones: &zones[..5],
        });
        assert_eq!(d.len(), 5);
        assert_eq!(c.stats().bad_steps, 2);
        // During identification a NaN only costs the sample.
        let mut fresh = MpcController::new(MpcConfig::default()).unwrap();
        for _ in 0..3 {
            fresh.decide(&StepInputs {
                site: &site,
                zones: &zones,
            });
        }
        assert_eq!(fresh.stats().samples, 0);
        assert!(
            MpcController::with_model(
                MpcConfig {
                    zones: 5,
                    ..MpcConfig::default()
                },
                model
            )
            .is_err()
        );
        let err = MpcController::new(MpcConfig {
            holdout_days: 20.0,
            ..MpcConfig::default()
        })
        .err()
        .unwrap();
        assert!(err.to_string().contains("holdout_days"), "{err}");
        let err = MpcController::new(MpcConfig {
            refit_window_days: 1.0,
            ..MpcConfig::default()
        })
        .err()
        .unwrap();
        assert!(err.to_string().contains("refit_window_days"), "{err}");
        assert!(serde_json::from_str::<MpcConfig>(r#"{"blocks": [2, 10], "seed": 3}"#).is_ok());
        assert!(serde_json::from_str::<MpcConfig>(r#"{"horizon": 12}"#).is_err());
    }
}
