//! [`DqnController`]: the learner as a [`Controller`]. Each [`Controller::decide`]:
//!
//! 1. builds the state of this step ([`State::from_observation`]);
//! 2. when training, stores the previous step's transition (s, a, r, s') with the reward of
//!    this step's inputs: the zone temperatures and humidities the action led to, this step's
//!    working-hours flag, `site.hvac_energy_j` (the energy of the step just simulated, i.e.
//!    the one the previous action ran) and L_S = the policies switched by the previous action
//!    against the policies of the state it was taken in;
//! 3. picks the joint action ε-greedy from the current network at once (a forward pass), or,
//!    for the first `demonstration.steps` training steps, takes the optimal-start rule's
//!    (ε-greedy around it): the replay then starts with a rule's well-run year, pre-heating
//!    included, that the network learns from like any other transitions;
//! 4. when training, [`Controller::after_decision`] — which the controller node calls once
//!    the step's commands are published — runs `gradient_steps_per_step` gradient steps
//!    ([`DqnController::learn`]).
//!
//! So the action never waits for learning: the gradient steps of step k run while the
//! swarm simulates step k (the controller node is idle then), and the action of step k+1
//! comes from the network they leave. Keeping them in this order, rather than on a thread
//! racing the action path, keeps a seeded run the same run every time.
//!
//! A step that cannot be used (wrong zone count, a NaN reading) repeats the last decision
//! (all zones ON if there is none), stores nothing and breaks the transition chain.

use serde::{Deserialize, Serialize};
use vavswarm_proto::paper::DEFAULT_ZONES;
use vavswarm_proto::v1::ComfortPolicy;

use super::learner::{Learner, LearnerConfig};
use super::replay::Transition;
use super::{LearnError, Result, action};
use crate::band::to_policy;
use crate::controller::{Controller, StepInputs, ZoneDecision};
use crate::optimal_start::{OptimalStartConfig, OptimalStartController};
use crate::reward::{RewardConfig, RewardInputs, RewardTerms, reward_terms, step_readings};
use crate::state::State;

/// Gradient steps per control step.
pub(crate) const DEFAULT_GRADIENT_STEPS_PER_STEP: u32 = 1;

/// The DQN controller's configuration (a section of the swarm file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DqnConfig {
    /// Zones controlled.
    pub zones: usize,
    /// Learn online (ε-greedy, store, train) or act greedily and frozen.
    pub training: bool,
    /// Gradient steps per control step.
    pub gradient_steps_per_step: u32,
    /// The reward.
    pub reward: RewardConfig,
    /// The learner.
    pub learner: LearnerConfig,
    /// Learning from a rule's demonstrations first (none by default: the paper's DQN).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub demonstration: Option<DemonstrationConfig>,
}

/// The optimal-start rule acting for the DQN's first training steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemonstrationConfig {
    /// Training steps the rule acts in, counted over every epoch (105,120: the first year at
    /// 5-minute steps); the DQN acts itself after them.
    pub steps: u64,
    /// The chance of a random joint action instead of the rule's (unset: the learner's ε).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epsilon: Option<f64>,
    /// The rule's settings.
    #[serde(default)]
    pub rule: OptimalStartConfig,
}

impl Default for DqnConfig {
    fn default() -> Self {
        DqnConfig {
            zones: DEFAULT_ZONES,
            training: true,
            gradient_steps_per_step: DEFAULT_GRADIENT_STEPS_PER_STEP,
            reward: RewardConfig::default(),
            learner: LearnerConfig::default(),
            demonstration: None,
        }
    }
}

/// Counters and last values, for logs and the recorder.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct DqnStats {
    /// Steps decided.
    pub steps: u64,
    /// Transitions stored.
    pub transitions: u64,
    /// Steps that could not be used.
    pub bad_steps: u64,
    /// Gradient steps or stores that failed.
    pub learn_errors: u64,
    /// The last TD loss.
    pub last_loss: Option<f32>,
    /// The last reward's terms.
    pub last_terms: Option<RewardTerms>,
    /// The last joint action.
    pub last_action: Option<usize>,
}

/// The DQN as a controller.
pub struct DqnController {
    config: DqnConfig,
    learner: Learner,
    /// The state and action of the previous step, waiting for their next state.
    pending: Option<(State, usize)>,
    last_decision: Option<Vec<ZoneDecision>>,
    stats: DqnStats,
    /// The demonstrating rule, while it still acts.
    teacher: Option<OptimalStartController>,
}

impl DqnController {
    /// A fresh controller.
    pub fn new(config: DqnConfig) -> Result<Self> {
        let learner = Learner::new(config.learner.clone(), config.zones)?;
        Self::with_learner(config, learner)
    }

    /// A controller around a learner (e.g. one loaded from a checkpoint for evaluation);
    /// the learner's own configuration is kept.
    pub fn with_learner(config: DqnConfig, learner: Learner) -> Result<Self> {
        config.reward.validate().map_err(LearnError::Config)?;
        if learner.zones() != config.zones {
            return Err(LearnError::Config(format!(
                "learner has {} zones, config {}",
                learner.zones(),
                config.zones
            )));
        }
        let teacher = match &config.demonstration {
            Some(d) if learner.demonstrated() < d.steps => Some(
                OptimalStartController::new(d.rule.clone())
                    .map_err(|e| LearnError::Config(format!("demonstration.rule: {e}")))?,
            ),
            _ => None,
        };
        Ok(DqnController {
            config,
            learner,
            pending: None,
            last_decision: None,
            stats: DqnStats::default(),
            teacher,
        })
    }

    /// Its configuration.
    pub fn config(&self) -> &DqnConfig {
        &self.config
    }

    /// Its learner (to checkpoint it).
    pub fn learner(&self) -> &Learner {
        &self.learner
    }

    /// Counters and last values.
    pub fn stats(&self) -> DqnStats {
        self.stats
    }

    /// Switches online learning on or off (off: greedy, nothing stored or learned).
    pub fn set_training(&mut self, training: bool) {
        self.config.training = training;
        self.pending = None;
    }

    /// Runs this control step's learning: `gradient_steps_per_step` gradient steps. The seam
    /// for moving learning to another thread.
    pub(crate) fn learn(&mut self) {
        for _ in 0..self.config.gradient_steps_per_step {
            match self.learner.train_step() {
                Ok(Some(loss)) => self.stats.last_loss = Some(loss),
                Ok(None) => break,
                Err(_) => {
                    self.stats.learn_errors += 1;
                    break;
                }
            }
        }
    }

    /// The optimal-start rule's joint action for this step while it demonstrates: training,
    /// and fewer than `demonstration.steps` demonstrated so far (then it is dropped for good).
    fn rule_action(&mut self, inputs: &StepInputs) -> Result<Option<usize>> {
        let steps = self.config.demonstration.as_ref().map_or(0, |d| d.steps);
        if self.learner.demonstrated() >= steps {
            self.teacher = None;
        }
        let Some(teacher) = self.teacher.as_mut().filter(|_| self.config.training) else {
            return Ok(None);
        };
        let on: Vec<bool> = teacher
            .decide(inputs)
            .iter()
            .map(|d| matches!(d, ZoneDecision::Policy(ComfortPolicy::On)))
            .collect();
        action::encode(&on).map(Some)
    }

    /// The reward of the transition from `pending` to this step's inputs.
    fn reward(&self, previous: &State, action: usize, inputs: &StepInputs) -> Result<RewardTerms> {
        let (temperatures_f, humidities_pct) = step_readings(inputs)?;
        let policies = action::decode(action, self.config.zones)?;
        Ok(reward_terms(
            &self.config.reward,
            &RewardInputs {
                working_hours: inputs.site.working_hours,
                temperatures_f: &temperatures_f,
                humidities_pct: &humidities_pct,
                energy_j: inputs.site.hvac_energy_j,
                previous_policies: &previous.policies(),
                policies: &policies,
            },
        ))
    }

    fn try_decide(&mut self, inputs: &StepInputs) -> Result<Vec<ZoneDecision>> {
        if inputs.zones.len() != self.config.zones {
            return Err(LearnError::Input(format!(
                "{} zone states for {} zones",
                inputs.zones.len(),
                self.config.zones
            )));
        }
        let mut state = State::from_observation(inputs.site, inputs.zones)?;
        if self.learner.config().time_features {
            state = state.with_time(inputs.site)?;
        }
        let training = self.config.training;
        if training && let Some((previous, action)) = self.pending.take() {
            let terms = self.reward(&previous, action, inputs)?;
            let transition = Transition {
                state: previous.values,
                action,
                reward: terms.reward() as f32,
                next_state: state.values.clone(),
                terminal: false,
                truncated: false,
            };
            match self.learner.observe(&transition) {
                Ok(()) => self.stats.transitions += 1,
                Err(_) => self.stats.learn_errors += 1,
            }
            self.stats.last_terms = Some(terms);
        }
        let action = match self.rule_action(inputs)? {
            Some(rule) => {
                let epsilon = self.config.demonstration.as_ref().and_then(|d| d.epsilon);
                self.learner.follow(rule, epsilon)
            }
            None => self.learner.act(&state.values, training)?,
        };
        self.stats.last_action = Some(action);
        let decisions = action::decode(action, self.config.zones)?
            .into_iter()
            .map(|on| ZoneDecision::Policy(to_policy(on)))
            .collect();
        if training {
            self.pending = Some((state, action));
        }
        Ok(decisions)
    }
}

impl Controller for DqnController {
    fn name(&self) -> &str {
        "dqn"
    }

    fn start_episode(&mut self, _episode: u32) {
        // The last action of a run has no next state: dropped. The last stored transition
        // ends the run: a truncation, still bootstrapped.
        self.pending = None;
        self.learner.replay_mut().mark_last_truncated();
    }

    fn after_decision(&mut self) {
        if self.config.training {
            self.learn();
        }
    }

    fn report(&self) -> serde_json::Value {
        serde_json::json!({
            "parameters": self.learner.online().parameter_count(),
            "layer_sizes": self.learner.online().sizes(),
            "training": self.config.training,
            "gradient_steps": self.learner.updates(),
            "epsilon": self.learner.epsilon(),
            "demonstrated_steps": self.learner.demonstrated(),
            "replay_len": self.learner.replay().len(),
            "stats": self.stats,
        })
    }

    fn save(&self, dir: &std::path::Path) -> std::result::Result<bool, String> {
        if !self.config.training {
            // Frozen: nothing learned, the checkpoint it came from stands.
            return Ok(false);
        }
        super::checkpoint::save(&self.learner, dir)
            .map(|()| true)
            .map_err(|e| e.to_string())
    }

    fn decide(&mut self, inputs: &StepInputs) -> Vec<ZoneDecision> {
        self.stats.steps += 1;
        match self.try_decide(inputs) {
            Ok(decisions) => {
                self.last_decision = Some(decisions.clone());
                decisions
            }
            Err(_) => {
                self.stats.bad_steps += 1;
                self.pending = None;
                match &self.last_decision {
                    Some(last) if last.len() == inputs.zones.len() => last.clone(),
                    _ => vec![ZoneDecision::Policy(ComfortPolicy::On); inputs.zones.len()],
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dqn::learner::QHead;
    use crate::state::TIME_FEATURES;
    use vavswarm_proto::paper::f_to_c;
    use vavswarm_proto::v1::{SiteObservation, ZoneState};

    fn zones_at(t_f: f64, decisions: &[ZoneDecision]) -> Vec<ZoneState> {
        decisions
            .iter()
            .enumerate()
            .map(|(i, d)| ZoneState {
                zone: i as u32,
                temperature_c: f_to_c(t_f),
                rh_pct: 50.0,
                policy: match d {
                    ZoneDecision::Policy(p) => (*p).into(),
                    ZoneDecision::Setpoints(_) => ComfortPolicy::Unspecified.into(),
                },
                ..ZoneState::default()
            })
            .collect()
    }

    fn ons(decisions: &[ZoneDecision]) -> usize {
        decisions
            .iter()
            .filter(|d| **d == ZoneDecision::Policy(ComfortPolicy::On))
            .count()
    }

    /// A toy plant: every zone stays at 72 °F (in band), nobody is at work, and each zone
    /// ON costs a fifth of the reference step energy. OFF everywhere is then best, and the
    /// controller must learn to prefer joint action 0, whatever its head and state.
    fn learns_to_switch_off_when_in_band_and_nobody_at_work(q_head: QHead, time_features: bool) {
        let config = DqnConfig {
            learner: LearnerConfig {
                hidden: vec![64, 64],
                // Explore all 64 actions first, then mostly exploit.
                epsilon_start: 1.0,
                epsilon_end: 0.05,
                epsilon_decay_steps: 1000,
                seed: 7,
                q_head,
                time_features,
                ..LearnerConfig::default()
            },
            ..DqnConfig::default()
        };
        let reference = config.reward.energy_reference_j;
        let mut c = DqnController::new(config).unwrap();
        c.start_episode(0);
        // A Sunday, five-minute steps from midnight.
        let site_at = |step: usize, energy_j: f64| SiteObservation {
            outdoor_drybulb_c: f_to_c(50.0),
            working_hours: false,
            hvac_energy_j: energy_j,
            zone_count: 6,
            time: Some(vavswarm_proto::v1::SimTime {
                day_of_week: 1,
                hour_of_day: (step % 288) as f64 / 12.0,
                ..Default::default()
            }),
            ..SiteObservation::default()
        };
        let mut decisions = vec![ZoneDecision::Policy(ComfortPolicy::On); 6];
        for step in 0..2000 {
            let site = site_at(step, 0.2 * reference * ons(&decisions) as f64);
            let zones = zones_at(72.0, &decisions);
            decisions = c.decide(&StepInputs {
                site: &site,
                zones: &zones,
            });
            c.after_decision();
        }
        let stats = c.stats();
        assert_eq!(stats.transitions, 1999);
        assert_eq!(stats.bad_steps + stats.learn_errors, 0);
        assert!(c.learner().updates() > 1500);
        let expected_inputs = 14 + if time_features { TIME_FEATURES } else { 0 };
        assert_eq!(c.learner().online().sizes()[0], expected_inputs);
        let off = vec![ZoneDecision::Policy(ComfortPolicy::Off); 6];
        let site = site_at(100, 0.0);
        // Frozen and greedy: every zone OFF, nothing stored.
        c.set_training(false);
        let zones = zones_at(72.0, &off);
        let d = c.decide(&StepInputs {
            site: &site,
            zones: &zones,
        });
        assert_eq!(d, off);
        assert_eq!(c.stats().transitions, 1999);
    }

    #[test]
    fn the_papers_dqn_learns_to_switch_off() {
        learns_to_switch_off_when_in_band_and_nobody_at_work(QHead::Joint, false);
    }

    #[test]
    fn ours_per_zone_with_time_features_learns_to_switch_off() {
        learns_to_switch_off_when_in_band_and_nobody_at_work(QHead::PerZone, true);
    }

    /// With demonstrations, the optimal-start rule acts for the first `steps` training steps
    /// (here: a cold Monday morning, where it starts the zones before 08:00 and keeps them on),
    /// the counter survives a checkpoint, and the learner acts once they are used up.
    #[test]
    fn the_rule_acts_for_the_demonstration_steps_then_the_learner() {
        let config = DqnConfig {
            learner: LearnerConfig {
                epsilon_start: 0.0,
                epsilon_end: 0.0,
                time_features: true,
                q_head: QHead::PerZone,
                seed: 3,
                ..LearnerConfig::default()
            },
            demonstration: Some(DemonstrationConfig {
                steps: 60,
                epsilon: None,
                rule: OptimalStartConfig::default(),
            }),
            ..DqnConfig::default()
        };
        let mut c = DqnController::new(config.clone()).unwrap();
        c.start_episode(0);
        // A Monday from 05:00, 5-minute steps, zones at 65 °F (under the band).
        let site_at = |step: usize| SiteObservation {
            outdoor_drybulb_c: 0.0,
            working_hours: true,
            zone_count: 6,
            time: Some(vavswarm_proto::v1::SimTime {
                day_of_week: 2,
                hour_of_day: 5.0 + step as f64 / 12.0,
                step_hours: 1.0 / 12.0,
                ..Default::default()
            }),
            ..SiteObservation::default()
        };
        let mut rule = OptimalStartController::new(OptimalStartConfig::default()).unwrap();
        let mut decisions = vec![ZoneDecision::Policy(ComfortPolicy::Off); 6];
        for step in 0..40 {
            let site = site_at(step);
            let zones = zones_at(65.0, &decisions);
            let inputs = StepInputs {
                site: &site,
                zones: &zones,
            };
            let expected = rule.decide(&inputs);
            decisions = c.decide(&inputs);
            assert_eq!(decisions, expected, "step {step}: the rule's decisions");
        }
        // It did start the zones before 08:00 (a lead of 6 °F at 4 °F/h plus the margin).
        assert_eq!(ons(&decisions), 6);
        assert_eq!(c.learner().demonstrated(), 40);
        assert_eq!(c.learner().explore_steps(), 0);

        let dir = tempfile::tempdir().unwrap();
        c.save(dir.path()).unwrap();
        let learner = super::super::checkpoint::load(dir.path()).unwrap();
        assert_eq!(learner.demonstrated(), 40);
        let mut resumed = DqnController::with_learner(config, learner).unwrap();
        for step in 40..80 {
            let site = site_at(step);
            let zones = zones_at(65.0, &decisions);
            decisions = resumed.decide(&StepInputs {
                site: &site,
                zones: &zones,
            });
        }
        // 20 more demonstrated (to 60), then 20 of its own.
        assert_eq!(resumed.learner().demonstrated(), 60);
        assert_eq!(resumed.learner().explore_steps(), 20);
        assert!(resumed.stats().transitions >= 39);
    }

    #[test]
    fn reward_of_the_stored_transition() {
        let config = DqnConfig {
            learner: LearnerConfig {
                epsilon_start: 0.0,
                epsilon_end: 0.0,
                ..LearnerConfig::default()
            },
            ..DqnConfig::default()
        };
        let mut c = DqnController::new(config).unwrap();
        let site = SiteObservation {
            working_hours: true,
            ..SiteObservation::default()
        };
        let first_zones = zones_at(72.0, &[ZoneDecision::Policy(ComfortPolicy::Off); 6]);
        let first = c.decide(&StepInputs {
            site: &site,
            zones: &first_zones,
        });
        let switched = ons(&first) as f64;
        // Next step: zone 0 at 70 °F (1 below: 5), zone 1 at 90 % RH (10), 2 × reference (10).
        let mut zones = zones_at(72.0, &first);
        zones[0].temperature_c = f_to_c(70.0);
        zones[1].rh_pct = 90.0;
        let site = SiteObservation {
            working_hours: true,
            hvac_energy_j: 2.0 * c.config().reward.energy_reference_j,
            ..SiteObservation::default()
        };
        c.decide(&StepInputs {
            site: &site,
            zones: &zones,
        });
        let t = c.learner().replay().recent(0).unwrap();
        let first_on: Vec<bool> = first
            .iter()
            .map(|d| *d == ZoneDecision::Policy(ComfortPolicy::On))
            .collect();
        assert_eq!(t.action, action::encode(&first_on).unwrap());
        let want = -(5.0 + 10.0 + 10.0 + switched);
        assert!(
            (f64::from(t.reward) - want).abs() < 1e-3,
            "{} vs {want}",
            t.reward
        );
        c.start_episode(1);
        assert!(c.learner().replay().recent(0).unwrap().truncated);
    }

    #[test]
    fn bad_steps_fall_back_without_panicking() {
        let mut c = DqnController::new(DqnConfig::default()).unwrap();
        let site = SiteObservation::default();
        // Wrong zone count, never decided: all ON.
        let zones = zones_at(72.0, &[ZoneDecision::Policy(ComfortPolicy::Off); 3]);
        let d = c.decide(&StepInputs {
            site: &site,
            zones: &zones,
        });
        assert_eq!(d, vec![ZoneDecision::Policy(ComfortPolicy::On); 3]);
        // A good step, then a NaN temperature: the last decision again.
        let zones = zones_at(72.0, &[ZoneDecision::Policy(ComfortPolicy::Off); 6]);
        let good = c.decide(&StepInputs {
            site: &site,
            zones: &zones,
        });
        let mut nan = zones.clone();
        nan[2].temperature_c = f64::NAN;
        assert_eq!(
            c.decide(&StepInputs {
                site: &site,
                zones: &nan
            }),
            good
        );
        assert_eq!(c.stats().bad_steps, 2);
        assert_eq!(c.stats().transitions, 0);
        assert!(
            DqnController::with_learner(
                DqnConfig::default(),
                Learner::new(LearnerConfig::default(), 3).unwrap()
            )
            .is_err()
        );
        let parsed: DqnConfig =
            serde_json::from_str(r#"{"training": false, "reward": {"eta_s": 2.0}}"#).unwrap();
        assert!(!parsed.training && parsed.reward.eta_s == 2.0);
        assert!(serde_json::from_str::<DqnConfig>(r#"{"zone": 6}"#).is_err());
    }
}
