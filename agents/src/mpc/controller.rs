//! [`MpcController`]: identification first ([`super::identify`]), then each step the
//! forecast and the move-blocked search ([`super::search`]) over the joint action.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use vavswarm_proto::paper::c_to_f;
use vavswarm_proto::v1::ComfortPolicy;

use super::config::{MpcConfig, MpcError};
use super::identify::IdentificationReport;
use super::model::{PredictionErrors, Sample, ThermalModel};
use super::search;
use crate::band::working_hours_ahead;
use crate::controller::{Controller, StepInputs, ZoneDecision};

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
pub(super) struct Seen {
    pub(super) temperatures_f: Vec<f64>,
    pub(super) outdoor_f: f64,
    pub(super) working: bool,
    pub(super) step: Option<u64>,
}

/// The MPC as a controller.
pub struct MpcController {
    pub(super) config: MpcConfig,
    pub(super) model: Option<ThermalModel>,
    pub(super) report: Option<IdentificationReport>,
    /// Identification samples and the simulated hour each was completed at.
    pub(super) samples: Vec<(f64, Sample)>,
    pub(super) previous: Option<Seen>,
    pub(super) elapsed_h: f64,
    pub(super) fit_at_h: f64,
    pub(super) refit_at_h: f64,
    /// The adopted model's errors on the latest days, at the last re-identification.
    pub(super) last_refit: Option<PredictionErrors>,
    pub(super) rng: ChaCha8Rng,
    /// Per zone: inside an excitation spell.
    pub(super) spells: Vec<bool>,
    pub(super) last_action: Option<usize>,
    pub(super) stats: MpcStats,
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
    use crate::mpc::model::{self, Features};
    use crate::reward::{RewardConfig, energy_loss, smoothness_loss, temperature_loss};
    use vavswarm_proto::paper::f_to_c;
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
