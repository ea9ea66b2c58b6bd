//! The zone agent: one per zone, between the plant (sensors in, actuation out) and the
//! controllers (state out, commands in). It checks everything it hears, turns a command's
//! comfort policy or set points into safe set points, holds the last command for a few
//! steps when none arrives, and then follows its own copy of the building schedule.
//!
//! One step, as the adapter drives it:
//! 1. `on_sensors` → publish the returned `ZoneState`; the step becomes current.
//! 2. `on_command` for each command heard; when it returns true, publish `actuation()`. Also
//!    check `command_ready()` right after `on_sensors`: a command that arrived before its
//!    step's sensors was kept and is already in.
//! 3. At the adapter's deadline, if `awaiting_actuation()`, publish `actuation()` anyway
//!    (held command or schedule).
//!
//! The agent never blocks or keeps time: the adapter decides when each call happens.

use std::collections::BTreeMap;

use serde::Serialize;
use vavswarm_proto::v1::{
    ComfortPolicy, Fault, Header, Mode, Setpoints, SimTime, ZoneActuation, ZoneCommand,
    ZoneSensors, ZoneState,
};

use crate::band::{clamp_to_safe_band, physical_status, policy_setpoints, schedule_setpoints};
use crate::controller::ZoneDecision;
use crate::intake::{DropCounts, DropReason, check_header};
use crate::schedule::BuildingSchedule;

/// Consecutive steps without a command after which the agent follows the schedule.
pub(crate) const DEFAULT_FALLBACK_AFTER_STEPS: u32 = 3;
/// Lowest zone air temperature taken as a real reading, °C.
const MIN_TEMPERATURE_C: f64 = -50.0;
/// Highest zone air temperature taken as a real reading, °C.
const MAX_TEMPERATURE_C: f64 = 70.0;
/// Lowest relative humidity taken as a real reading, %.
const MIN_RH_PCT: f64 = 0.0;
/// Highest relative humidity taken as a real reading, %.
const MAX_RH_PCT: f64 = 100.0;
/// How many steps ahead of the current one a command is kept (commands can overtake the
/// sensors of their own step when a controller decides on a partial step).
const MAX_COMMAND_LEAD_STEPS: u64 = 4;

/// What a zone agent needs to know.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ZoneAgentConfig {
    /// The run this agent belongs to; messages of other runs are dropped.
    pub run_id: String,
    /// This agent's zone, from 0 in the plant's zone order.
    pub zone: u32,
    /// Consecutive steps without a command after which the schedule takes over: the last
    /// command is held for `fallback_after_steps − 1` steps.
    pub fallback_after_steps: u32,
    /// The local copy of the building schedule, followed in fallback.
    pub schedule: BuildingSchedule,
}

impl ZoneAgentConfig {
    /// A config with the default fallback (3 steps) and the default building schedule.
    pub fn new(run_id: impl Into<String>, zone: u32) -> Self {
        ZoneAgentConfig {
            run_id: run_id.into(),
            zone,
            fallback_after_steps: DEFAULT_FALLBACK_AFTER_STEPS,
            schedule: BuildingSchedule::default(),
        }
    }
}

/// What a zone agent did so far. Counters are lifetime (they survive `start_episode`), so
/// `ZoneState.dropped` only ever grows.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct ZoneCounters {
    /// The current episode.
    pub episode: u32,
    /// Dropped sensors and commands, by reason.
    pub dropped: DropCounts,
    /// Sensors accepted (steps that became current).
    pub accepted_sensors: u64,
    /// Commands accepted for the current step.
    pub accepted_commands: u64,
    /// Commands that arrived before their step's sensors and were kept for it.
    pub early_commands: u64,
    /// Actuations with no command for their step after a command had arrived in the episode
    /// (held or fallback). Steps before the episode's first command are not missed: they
    /// count as fallback steps only.
    pub missed_commands: u64,
    /// Actuations that followed the schedule (mode FALLBACK).
    pub fallback_steps: u64,
    /// Commands whose explicit set points had to be clamped into the safe band.
    pub clamped_commands: u64,
}

/// Set points the agent applies, and the policy they came from (`Unspecified` for explicit
/// set points and for the schedule).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Applied {
    setpoints: Setpoints,
    policy: ComfortPolicy,
}

/// The step whose sensors were accepted last.
#[derive(Debug, Clone)]
struct CurrentStep {
    header: Header,
    time: SimTime,
    command: Option<ZoneDecision>,
    /// Set once `actuation()` ran for this step; later calls return it unchanged.
    actuation: Option<ZoneActuation>,
}

/// One zone's agent. See the module docs for the call sequence.
#[derive(Debug, Clone)]
pub struct ZoneAgent {
    config: ZoneAgentConfig,
    counters: ZoneCounters,
    // Per-episode state, reset by `start_episode`.
    current: Option<CurrentStep>,
    pending: BTreeMap<u64, ZoneDecision>,
    held: Option<Applied>,
    missed_in_row: u32,
    last_actuation: Option<ZoneActuation>,
    last_faults: u32,
    bad_sensors_since_state: bool,
}

impl ZoneAgent {
    /// A new agent, in episode 0 until `start_episode` says otherwise.
    pub fn new(config: ZoneAgentConfig) -> Self {
        ZoneAgent {
            config,
            counters: ZoneCounters::default(),
            current: None,
            pending: BTreeMap::new(),
            held: None,
            missed_in_row: 0,
            last_actuation: None,
            last_faults: 0,
            bad_sensors_since_state: false,
        }
    }

    /// The agent's config.
    pub fn config(&self) -> &ZoneAgentConfig {
        &self.config
    }

    /// Begins `episode`: forgets the current step, early commands, the held command and the
    /// last actuation (so the schedule applies until the episode's first command). Counters
    /// are kept.
    pub fn start_episode(&mut self, episode: u32) {
        self.counters.episode = episode;
        self.current = None;
        self.pending.clear();
        self.held = None;
        self.missed_in_row = 0;
        self.last_actuation = None;
        self.last_faults = 0;
        self.bad_sensors_since_state = false;
    }

    /// The current episode.
    pub fn episode(&self) -> u32 {
        self.counters.episode
    }

    /// The current step (the last accepted sensors' step), if any in this episode.
    pub fn current_step(&self) -> Option<u64> {
        self.current.as_ref().map(|c| c.header.step)
    }

    /// Whether the current step has its command and no actuation yet: publish `actuation()`.
    pub fn command_ready(&self) -> bool {
        self.current
            .as_ref()
            .is_some_and(|c| c.command.is_some() && c.actuation.is_none())
    }

    /// Whether the current step has no actuation yet (what to check at the deadline).
    pub fn awaiting_actuation(&self) -> bool {
        self.current.as_ref().is_some_and(|c| c.actuation.is_none())
    }

    /// What the agent did so far.
    pub fn counters(&self) -> ZoneCounters {
        self.counters
    }

    /// Counts a message whose bytes did not decode (the adapter calls this).
    pub fn count_undecodable(&mut self) {
        self.counters.dropped.add(DropReason::Undecodable, 1);
    }

    /// Takes this step's sensors. Valid sensors (this run, zone and episode, a step after the
    /// current one, finite and plausible readings, a calendar) make their step current and
    /// give the state to publish; anything else is dropped, counted and gives `None`.
    pub fn on_sensors(&mut self, msg: &ZoneSensors) -> Option<ZoneState> {
        let (header, time) = match self.check_sensors(msg) {
            Ok(ok) => ok,
            Err(reason) => {
                self.counters.dropped.add(reason, 1);
                return None;
            }
        };
        self.counters.accepted_sensors += 1;
        let step = header.step;
        // Early commands for steps this one skipped will never apply.
        let skipped = self.pending.range(..step).count() as u64;
        self.counters.dropped.add(DropReason::Stale, skipped);
        self.pending.retain(|&s, _| s >= step);
        self.current = Some(CurrentStep {
            header: header.clone(),
            time,
            command: self.pending.remove(&step),
            actuation: None,
        });
        Some(self.state(msg, header))
    }

    /// Takes a command; returns true when it became the current step's command (publish
    /// `actuation()` now). It must be of this run, zone and episode and carry ON/OFF or set
    /// points. The first command of the current step before its actuation is taken; the
    /// first for a step at most 4 ahead is kept until that step's sensors arrive (returns
    /// false, counted as early). Late (after the step's actuation, or for an older step) is
    /// stale; a second command for a step is a duplicate; both dropped (false).
    pub fn on_command(&mut self, msg: &ZoneCommand) -> bool {
        match self.check_command(msg) {
            Ok(true) => {
                self.counters.accepted_commands += 1;
                true
            }
            Ok(false) => {
                self.counters.early_commands += 1;
                false
            }
            Err(reason) => {
                self.counters.dropped.add(reason, 1);
                false
            }
        }
    }

    /// The set points for the current step: its command if one arrived; else the last
    /// command held (fault MISSED_COMMAND) for `fallback_after_steps − 1` steps; then, and
    /// before the episode's first command, the building schedule (mode FALLBACK). Calling it
    /// again for the same step returns the same actuation without counting anything twice.
    ///
    /// Before the episode's first accepted sensors there is no step: the actuation has no
    /// header (receivers drop it), the schedule's setback band, and nothing is counted.
    pub fn actuation(&mut self) -> ZoneActuation {
        let Some(current) = self.current.as_ref() else {
            let setback = schedule_setpoints(&self.config.schedule, &SimTime::default());
            return ZoneActuation {
                header: None,
                zone: self.config.zone,
                heating_setpoint_c: setback.heating_c,
                cooling_setpoint_c: setback.cooling_c,
                policy: ComfortPolicy::Unspecified.into(),
                mode: Mode::Fallback.into(),
                dropped: self.counters.dropped.total(),
            };
        };
        if let Some(done) = &current.actuation {
            return ZoneActuation {
                dropped: self.counters.dropped.total(),
                ..done.clone()
            };
        }
        let command = current.command;
        let schedule = Applied {
            setpoints: schedule_setpoints(&self.config.schedule, &current.time),
            policy: ComfortPolicy::Unspecified,
        };
        let (applied, mode, faults) = match (command, self.held) {
            (Some(decision), _) => {
                let (applied, clamped) = resolve(decision);
                self.missed_in_row = 0;
                self.held = Some(applied);
                if clamped {
                    self.counters.clamped_commands += 1;
                    (applied, Mode::Commanded, Fault::Clamped as u32)
                } else {
                    (applied, Mode::Commanded, Fault::None as u32)
                }
            }
            (None, Some(held)) => {
                self.missed_in_row = self.missed_in_row.saturating_add(1);
                self.counters.missed_commands += 1;
                let missed = Fault::MissedCommand as u32;
                if self.missed_in_row < self.config.fallback_after_steps {
                    (held, Mode::Commanded, missed)
                } else {
                    (schedule, Mode::Fallback, missed)
                }
            }
            (None, None) => (schedule, Mode::Fallback, Fault::None as u32),
        };
        if mode == Mode::Fallback {
            self.counters.fallback_steps += 1;
        }
        let actuation = ZoneActuation {
            header: Some(current.header.clone()),
            zone: self.config.zone,
            heating_setpoint_c: applied.setpoints.heating_c,
            cooling_setpoint_c: applied.setpoints.cooling_c,
            policy: applied.policy.into(),
            mode: mode.into(),
            dropped: self.counters.dropped.total(),
        };
        self.last_faults = faults;
        self.last_actuation = Some(actuation.clone());
        if let Some(current) = self.current.as_mut() {
            current.actuation = Some(actuation.clone());
        }
        actuation
    }

    /// The header and calendar of usable sensors, or why they are not.
    /// Whether a message with `header`, for `zone`, is of this agent's run, episode and zone.
    /// One that is not changes nothing but a drop counter ([`Self::on_sensors`] and
    /// [`Self::on_command`] count it), so a journal need not keep it.
    pub fn is_ours(&self, header: Option<&Header>, zone: u32) -> bool {
        zone == self.config.zone
            && check_header(header, &self.config.run_id, Some(self.counters.episode)).is_ok()
    }

    fn check_sensors(&mut self, msg: &ZoneSensors) -> Result<(Header, SimTime), DropReason> {
        let header = check_header(
            msg.header.as_ref(),
            &self.config.run_id,
            Some(self.counters.episode),
        )?;
        if msg.zone != self.config.zone {
            return Err(DropReason::WrongZone);
        }
        if let Some(current) = &self.current {
            if header.step < current.header.step {
                return Err(DropReason::Stale);
            }
            if header.step == current.header.step {
                return Err(DropReason::Duplicate);
            }
        }
        let plausible = (MIN_TEMPERATURE_C..=MAX_TEMPERATURE_C).contains(&msg.temperature_c)
            && (MIN_RH_PCT..=MAX_RH_PCT).contains(&msg.rh_pct);
        let time = msg.time.filter(|t| t.hour_of_day.is_finite());
        match time {
            Some(time) if plausible => Ok((header.clone(), time)),
            _ => {
                // Reported on the next published state (this step's is never published).
                self.bad_sensors_since_state = true;
                Err(DropReason::Invalid)
            }
        }
    }

    /// Takes a usable command into the current step (`Ok(true)`) or the early ones
    /// (`Ok(false)`), or says why not.
    fn check_command(&mut self, msg: &ZoneCommand) -> Result<bool, DropReason> {
        let header = check_header(
            msg.header.as_ref(),
            &self.config.run_id,
            Some(self.counters.episode),
        )?;
        if msg.zone != self.config.zone {
            return Err(DropReason::WrongZone);
        }
        let decision =
            ZoneDecision::from_command(msg.command.as_ref()).ok_or(DropReason::Invalid)?;
        let step = header.step;
        // Steps ahead of the current one (before the episode's first sensors, step 0 is 1 ahead).
        let lead = match &mut self.current {
            Some(current) if step < current.header.step => return Err(DropReason::Stale),
            Some(current) if step == current.header.step => {
                if current.actuation.is_some() {
                    return Err(DropReason::Stale);
                }
                if current.command.is_some() {
                    return Err(DropReason::Duplicate);
                }
                current.command = Some(decision);
                return Ok(true);
            }
            Some(current) => step - current.header.step,
            None => step.saturating_add(1),
        };
        if lead > MAX_COMMAND_LEAD_STEPS {
            return Err(DropReason::TooEarly);
        }
        if self.pending.contains_key(&step) {
            return Err(DropReason::Duplicate);
        }
        self.pending.insert(step, decision);
        Ok(false)
    }

    /// The state to publish for accepted sensors: the readings, and what was in force during
    /// the previous step (policy, mode and faults of the last actuation).
    fn state(&mut self, msg: &ZoneSensors, header: Header) -> ZoneState {
        let last = self.last_actuation.as_ref();
        // The plant's own set points are the truth; the last actuation if they are unusable.
        let setpoints = if msg.heating_setpoint_c.is_finite() && msg.cooling_setpoint_c.is_finite()
        {
            Setpoints {
                heating_c: msg.heating_setpoint_c,
                cooling_c: msg.cooling_setpoint_c,
            }
        } else {
            last.map_or(
                Setpoints {
                    heating_c: f64::NAN,
                    cooling_c: f64::NAN,
                },
                |a| Setpoints {
                    heating_c: a.heating_setpoint_c,
                    cooling_c: a.cooling_setpoint_c,
                },
            )
        };
        let mut faults = self.last_faults;
        if std::mem::take(&mut self.bad_sensors_since_state) {
            faults |= Fault::BadSensors as u32;
        }
        ZoneState {
            header: Some(header),
            zone: self.config.zone,
            temperature_c: msg.temperature_c,
            rh_pct: msg.rh_pct,
            policy: last.map_or(ComfortPolicy::Unspecified.into(), |a| a.policy),
            status: physical_status(msg.temperature_c, &setpoints).into(),
            mode: last.map_or(Mode::Fallback.into(), |a| a.mode),
            fault_flags: faults,
            dropped: self.counters.dropped.total(),
        }
    }
}

/// The safe set points of a decision, and whether they had to be clamped.
fn resolve(decision: ZoneDecision) -> (Applied, bool) {
    match decision {
        ZoneDecision::Policy(policy) => {
            // `from_command` lets only ON and OFF through; OFF's band is the safe fallback.
            let setpoints = policy_setpoints(policy).unwrap_or_else(crate::band::safe_band);
            (Applied { setpoints, policy }, false)
        }
        ZoneDecision::Setpoints(requested) => {
            let (setpoints, clamped) = clamp_to_safe_band(requested);
            let policy = ComfortPolicy::Unspecified;
            (Applied { setpoints, policy }, clamped)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vavswarm_proto::paper::{c_to_f, f_to_c};
    use vavswarm_proto::v1::{PhysicalStatus, zone_command::Command};

    const RUN: &str = "run-1";
    const ZONE: u32 = 2;
    /// Monday.
    const WEEKDAY: u32 = 2;
    /// Saturday.
    const SATURDAY: u32 = 7;

    fn header(step: u64) -> Header {
        Header {
            run_id: RUN.into(),
            episode: 0,
            step,
            sim_hours: step as f64 / 12.0,
        }
    }

    fn sensors_at(step: u64, day_of_week: u32, hour_of_day: f64) -> ZoneSensors {
        ZoneSensors {
            header: Some(header(step)),
            zone: ZONE,
            temperature_c: 22.0,
            rh_pct: 45.0,
            heating_setpoint_c: f_to_c(71.0),
            cooling_setpoint_c: f_to_c(74.0),
            time: Some(SimTime {
                day_of_week,
                hour_of_day,
                step_hours: 1.0 / 12.0,
                ..Default::default()
            }),
            working_hours: true,
        }
    }

    fn sensors(step: u64) -> ZoneSensors {
        sensors_at(step, WEEKDAY, 10.0)
    }

    fn command(step: u64, command: Command) -> ZoneCommand {
        ZoneCommand {
            header: Some(header(step)),
            zone: ZONE,
            command: Some(command),
            controller: "test".into(),
        }
    }

    fn policy(step: u64, p: ComfortPolicy) -> ZoneCommand {
        command(step, Command::Policy(p.into()))
    }

    fn agent() -> ZoneAgent {
        ZoneAgent::new(ZoneAgentConfig::new(RUN, ZONE))
    }

    fn band_f(a: &ZoneActuation) -> (f64, f64) {
        let round = |c: f64| (c_to_f(c) * 1e6).round() / 1e6;
        (round(a.heating_setpoint_c), round(a.cooling_setpoint_c))
    }

    /// Runs one step: sensors, an optional command, the actuation.
    fn step(agent: &mut ZoneAgent, s: ZoneSensors, cmd: Option<ZoneCommand>) -> ZoneActuation {
        agent.on_sensors(&s).expect("sensors accepted");
        if let Some(cmd) = cmd {
            assert!(agent.on_command(&cmd), "command accepted");
            assert!(agent.command_ready());
        }
        agent.actuation()
    }

    #[test]
    fn policies_give_their_set_points() {
        let mut a = agent();
        let on = step(&mut a, sensors(0), Some(policy(0, ComfortPolicy::On)));
        assert_eq!(band_f(&on), (71.0, 74.0));
        assert_eq!(on.mode(), Mode::Commanded);
        assert_eq!(on.policy(), ComfortPolicy::On);
        assert_eq!(on.header, Some(header(0)));
        assert_eq!(on.zone, ZONE);
        let off = step(&mut a, sensors(1), Some(policy(1, ComfortPolicy::Off)));
        assert_eq!(band_f(&off), (60.0, 90.0));
        assert_eq!(off.policy(), ComfortPolicy::Off);

        // The next state reports the policy in force during the previous step.
        let state = a.on_sensors(&sensors(2)).unwrap();
        assert_eq!(state.policy(), ComfortPolicy::Off);
        assert_eq!(state.mode(), Mode::Commanded);
        assert_eq!(state.fault_flags, 0);
    }

    #[test]
    fn explicit_set_points_are_clamped_into_the_safe_band() {
        let mut a = agent();
        let sp = Setpoints {
            heating_c: f_to_c(50.0),
            cooling_c: f_to_c(100.0),
        };
        let act = step(&mut a, sensors(0), Some(command(0, Command::Setpoints(sp))));
        assert_eq!(band_f(&act), (60.0, 90.0));
        assert_eq!(act.policy(), ComfortPolicy::Unspecified);
        assert_eq!(a.counters().clamped_commands, 1);
        let state = a.on_sensors(&sensors(1)).unwrap();
        assert_eq!(state.fault_flags, Fault::Clamped as u32);
    }

    #[test]
    fn bad_sensors_are_dropped_and_counted() {
        let mut a = agent();
        let bad = [
            ZoneSensors {
                temperature_c: f64::NAN,
                ..sensors(0)
            },
            ZoneSensors {
                temperature_c: 80.0,
                ..sensors(0)
            },
            ZoneSensors {
                rh_pct: -1.0,
                ..sensors(0)
            },
            ZoneSensors {
                rh_pct: f64::INFINITY,
                ..sensors(0)
            },
            ZoneSensors {
                time: None,
                ..sensors(0)
            },
            ZoneSensors {
                header: None,
                ..sensors(0)
            },
        ];
        for s in &bad {
            assert_eq!(a.on_sensors(s), None);
        }
        assert_eq!(a.counters().dropped.invalid, 6);
        assert_eq!(a.current_step(), None);
        let none = a.actuation();
        assert_eq!(none.header, None, "no step to actuate yet");
        assert_eq!(band_f(&none), (65.0, 80.0));
        assert_eq!(a.counters().fallback_steps, 0, "nothing counted");
        // Good sensors of the same step are still taken, and report the bad ones.
        let state = a.on_sensors(&sensors(0)).unwrap();
        assert_eq!(state.fault_flags, Fault::BadSensors as u32);
        assert_eq!(state.dropped, 6);
        let state = a.on_sensors(&sensors(1)).unwrap();
        assert_eq!(state.fault_flags, 0, "reported once");
    }

    #[test]
    fn foreign_wrong_stale_and_duplicate_messages_are_dropped() {
        let mut a = agent();
        let foreign = ZoneSensors {
            header: Some(Header {
                run_id: "other".into(),
                ..header(0)
            }),
            ..sensors(0)
        };
        assert_eq!(a.on_sensors(&foreign), None);
        let wrong_zone = ZoneSensors {
            zone: ZONE + 1,
            ..sensors(0)
        };
        assert_eq!(a.on_sensors(&wrong_zone), None);
        let wrong_episode = ZoneSensors {
            header: Some(Header {
                episode: 1,
                ..header(0)
            }),
            ..sensors(0)
        };
        assert_eq!(a.on_sensors(&wrong_episode), None);
        assert!(a.on_sensors(&sensors(5)).is_some());
        assert_eq!(a.on_sensors(&sensors(5)), None, "duplicate");
        assert_eq!(a.on_sensors(&sensors(4)), None, "stale");

        // Commands: the same checks, plus stale, duplicate, late, too early and empty.
        let mut foreign_cmd = policy(5, ComfortPolicy::On);
        foreign_cmd.header.as_mut().unwrap().run_id = "other".into();
        assert!(!a.on_command(&foreign_cmd));
        let mut wrong_zone_cmd = policy(5, ComfortPolicy::On);
        wrong_zone_cmd.zone = 0;
        assert!(!a.on_command(&wrong_zone_cmd));
        assert!(!a.on_command(&policy(4, ComfortPolicy::On)), "stale");
        let empty = ZoneCommand {
            command: None,
            ..policy(5, ComfortPolicy::On)
        };
        assert!(!a.on_command(&empty));
        assert!(!a.on_command(&policy(5, ComfortPolicy::Unspecified)));
        assert!(!a.on_command(&command(5, Command::Policy(99))));
        assert!(a.on_command(&policy(5, ComfortPolicy::On)));
        assert!(!a.on_command(&policy(5, ComfortPolicy::Off)), "duplicate");
        assert_eq!(a.actuation().policy(), ComfortPolicy::On);
        assert!(!a.on_command(&policy(5, ComfortPolicy::Off)), "late");
        assert!(!a.on_command(&policy(10, ComfortPolicy::Off)), "too early");
        a.count_undecodable();

        let c = a.counters();
        let d = c.dropped;
        assert_eq!(
            (d.foreign_run, d.wrong_zone, d.wrong_episode),
            (2, 2, 1),
            "{d:?}"
        );
        assert_eq!((d.stale, d.duplicate, d.too_early), (3, 2, 1), "{d:?}");
        assert_eq!((d.invalid, d.undecodable), (3, 1), "{d:?}");
        assert_eq!(d.total(), 15);
        assert_eq!((c.accepted_sensors, c.accepted_commands), (1, 1));
    }

    #[test]
    fn missing_commands_are_held_then_the_schedule_takes_over() {
        let mut a = agent(); // falls back after 3 steps
        let first = step(&mut a, sensors(0), Some(policy(0, ComfortPolicy::Off)));
        assert_eq!(band_f(&first), (60.0, 90.0));

        // Steps 1 and 2 (N − 1 = 2): the OFF command is held.
        for s in 1..=2 {
            let held = step(&mut a, sensors(s), None);
            assert_eq!(band_f(&held), (60.0, 90.0), "step {s}");
            assert_eq!(held.mode(), Mode::Commanded);
            assert_eq!(held.policy(), ComfortPolicy::Off);
        }
        let state = a.on_sensors(&sensors_at(3, WEEKDAY, 10.0)).unwrap();
        assert_eq!(state.fault_flags, Fault::MissedCommand as u32);

        // Step 3: the schedule, weekday 10:00 → 71/74 °F.
        let fb = a.actuation();
        assert_eq!(fb.mode(), Mode::Fallback);
        assert_eq!(fb.policy(), ComfortPolicy::Unspecified);
        assert_eq!(band_f(&fb), (71.0, 74.0));
        // Still fallback, following the calendar: weekday 20:00 and Saturday → 65/80 °F.
        let night = step(&mut a, sensors_at(4, WEEKDAY, 20.0), None);
        assert_eq!(
            (night.mode(), band_f(&night)),
            (Mode::Fallback, (65.0, 80.0))
        );
        let sat = step(&mut a, sensors_at(5, SATURDAY, 10.0), None);
        assert_eq!((sat.mode(), band_f(&sat)), (Mode::Fallback, (65.0, 80.0)));
        assert_eq!(a.on_sensors(&sensors(6)).unwrap().mode(), Mode::Fallback);

        // A new command takes over again.
        assert!(a.on_command(&policy(6, ComfortPolicy::On)));
        let back = a.actuation();
        assert_eq!(
            (back.mode(), band_f(&back)),
            (Mode::Commanded, (71.0, 74.0))
        );
        // And the count of missed steps restarts: one miss is held again.
        let held = step(&mut a, sensors(7), None);
        assert_eq!(
            (held.mode(), held.policy()),
            (Mode::Commanded, ComfortPolicy::On)
        );

        let c = a.counters();
        assert_eq!((c.missed_commands, c.fallback_steps), (6, 3));
    }

    #[test]
    fn before_any_command_the_schedule_applies() {
        let mut a = agent();
        let weekday = step(&mut a, sensors_at(0, WEEKDAY, 10.0), None);
        assert_eq!(
            (weekday.mode(), band_f(&weekday)),
            (Mode::Fallback, (71.0, 74.0))
        );
        let early = step(&mut a, sensors_at(1, WEEKDAY, 2.0), None);
        assert_eq!(band_f(&early), (65.0, 80.0));
        let state = a.on_sensors(&sensors(2)).unwrap();
        assert_eq!(state.mode(), Mode::Fallback);
        assert_eq!(state.fault_flags, 0, "no command was ever expected");
        let c = a.counters();
        assert_eq!((c.missed_commands, c.fallback_steps), (0, 2));
    }

    #[test]
    fn actuation_is_idempotent_within_a_step() {
        let mut a = agent();
        let first = step(&mut a, sensors(0), None);
        assert!(!a.awaiting_actuation());
        assert_eq!(a.actuation(), first);
        assert_eq!(a.counters().fallback_steps, 1);
    }

    #[test]
    fn early_commands_wait_for_their_step() {
        let mut a = agent();
        // Kept, but nothing to actuate yet: false.
        assert!(
            !a.on_command(&policy(0, ComfortPolicy::Off)),
            "before step 0"
        );
        assert!(!a.on_command(&policy(2, ComfortPolicy::On)));
        assert!(!a.on_command(&policy(2, ComfortPolicy::Off)), "duplicate");
        a.on_sensors(&sensors(0)).unwrap();
        assert!(a.command_ready(), "step 0's command came early");
        assert_eq!(a.actuation().policy(), ComfortPolicy::Off);
        a.on_sensors(&sensors(1)).unwrap();
        assert!(!a.command_ready());
        assert!(a.awaiting_actuation());
        a.actuation();
        a.on_sensors(&sensors(2)).unwrap();
        assert_eq!(a.actuation().policy(), ComfortPolicy::On);
        // An early command whose step is skipped is stale.
        assert!(!a.on_command(&policy(3, ComfortPolicy::On)));
        a.on_sensors(&sensors(4)).unwrap();
        assert!(!a.command_ready());
        let c = a.counters();
        assert_eq!(
            (c.early_commands, c.dropped.duplicate, c.dropped.stale),
            (3, 1, 1)
        );
    }

    #[test]
    fn status_compares_the_temperature_with_the_set_points_in_force() {
        let mut a = agent();
        let cold = ZoneSensors {
            temperature_c: 18.0,
            ..sensors(0)
        };
        let state = a.on_sensors(&cold).unwrap();
        assert_eq!(state.status(), PhysicalStatus::Heating);
        let hot = ZoneSensors {
            temperature_c: 26.0,
            ..sensors(1)
        };
        assert_eq!(
            a.on_sensors(&hot).unwrap().status(),
            PhysicalStatus::Cooling
        );
        assert_eq!(
            a.on_sensors(&sensors(2)).unwrap().status(),
            PhysicalStatus::Idle
        );
    }

    #[test]
    fn a_new_episode_resets_the_step_and_the_held_command() {
        let mut a = agent();
        step(&mut a, sensors(7), Some(policy(7, ComfortPolicy::Off)));
        a.start_episode(1);
        assert_eq!(a.episode(), 1);
        assert_eq!(a.on_sensors(&sensors(0)), None, "episode 0 is over");
        let mut s = sensors(0);
        s.header.as_mut().unwrap().episode = 1;
        let state = a.on_sensors(&s).unwrap();
        assert_eq!(state.mode(), Mode::Fallback);
        let act = a.actuation();
        assert_eq!(
            act.mode(),
            Mode::Fallback,
            "no held command from the last episode"
        );
        assert_eq!(a.counters().missed_commands, 0);
        assert_eq!(
            a.counters().dropped.wrong_episode,
            1,
            "counters are lifetime"
        );
    }
}
