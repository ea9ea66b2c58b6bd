//! The controller API: what a controller sees each step (the site and every zone's state),
//! what it decides (a comfort policy or explicit set points per zone), how decisions become
//! commands, and [`StepCollector`], which gathers one step's inputs from messages arriving in
//! any order. [`ScheduleController`] is the first controller: the building's own schedule.

use std::collections::BTreeMap;

use vavswarm_proto::v1::{
    ComfortPolicy, Header, Setpoints, SiteObservation, ZoneCommand, ZoneState,
    zone_command::Command,
};

use crate::band::schedule_setpoints;
use crate::intake::{DropCounts, DropReason, check_header};
use crate::schedule::BuildingSchedule;

/// How many steps the collector keeps open at once (later ones wait or are dropped).
const MAX_OPEN_STEPS: usize = 16;
/// Zone numbers the collector accepts (0..this), so a bad zone number cannot allocate much.
const MAX_ZONES: usize = 1024;

/// One step's inputs to a controller.
#[derive(Debug, Clone, Copy)]
pub struct StepInputs<'a> {
    /// The site observation of the step.
    pub site: &'a SiteObservation,
    /// Every zone's state, in zone order (`zones[i].zone == i`).
    pub zones: &'a [ZoneState],
}

/// What a controller decides for one zone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ZoneDecision {
    /// A comfort policy (ON or OFF; `Unspecified` is not a decision and is never sent).
    Policy(ComfortPolicy),
    /// Explicit set points, °C (the zone agent clamps them into the safe band).
    Setpoints(Setpoints),
}

impl ZoneDecision {
    /// The decision a command carries: `None` when it carries none, or a policy that is not
    /// ON or OFF.
    pub fn from_command(command: Option<&Command>) -> Option<ZoneDecision> {
        match command? {
            Command::Policy(raw) => match ComfortPolicy::try_from(*raw) {
                Ok(p @ (ComfortPolicy::On | ComfortPolicy::Off)) => Some(ZoneDecision::Policy(p)),
                _ => None,
            },
            Command::Setpoints(sp) => Some(ZoneDecision::Setpoints(*sp)),
        }
    }

    /// The command that carries this decision.
    pub fn to_command(&self) -> Command {
        match self {
            ZoneDecision::Policy(p) => Command::Policy((*p).into()),
            ZoneDecision::Setpoints(sp) => Command::Setpoints(*sp),
        }
    }
}

/// A controller: one decision per zone, each step.
pub trait Controller: Send {
    /// Its name, carried in every command.
    fn name(&self) -> &str;
    /// An episode begins.
    fn start_episode(&mut self, _episode: u32) {}
    /// One decision per zone of `inputs.zones`, in the same order. Must return at once:
    /// the whole swarm waits for it.
    fn decide(&mut self, inputs: &StepInputs) -> Vec<ZoneDecision>;
    /// Work that can wait until the step's commands are out (learning): a node calls it
    /// right after publishing them, so it runs while the plant simulates the step.
    fn after_decision(&mut self) {}
    /// What the controller wants on record about its run (counters, model size), as JSON.
    fn report(&self) -> serde_json::Value {
        serde_json::Value::Null
    }
    /// Saves what it learned into folder `dir` (a checkpoint); `Ok(false)` if it has nothing
    /// to save.
    fn save(&self, _dir: &std::path::Path) -> Result<bool, String> {
        Ok(false)
    }
}

/// The commands for one step: decision `i` goes to zone `i`, with `header`'s episode, step
/// and time under `run_id`.
pub fn commands(
    run_id: &str,
    header: &Header,
    decisions: &[ZoneDecision],
    controller_name: &str,
) -> Vec<ZoneCommand> {
    let header = Header {
        run_id: run_id.to_string(),
        ..header.clone()
    };
    (0u32..)
        .zip(decisions)
        .map(|(zone, decision)| ZoneCommand {
            header: Some(header.clone()),
            zone,
            command: Some(decision.to_command()),
            controller: controller_name.to_string(),
        })
        .collect()
}

/// The building's own schedule as a controller: the same explicit set points for every zone,
/// from the site's calendar (the setback band if the site has no calendar).
#[derive(Debug, Clone, Default)]
pub struct ScheduleController {
    /// The schedule it follows.
    pub schedule: BuildingSchedule,
}

impl ScheduleController {
    /// A controller following `schedule`.
    pub fn new(schedule: BuildingSchedule) -> Self {
        ScheduleController { schedule }
    }
}

impl Controller for ScheduleController {
    fn name(&self) -> &str {
        "schedule"
    }

    fn decide(&mut self, inputs: &StepInputs) -> Vec<ZoneDecision> {
        // A default calendar has day_of_week 0: not a work day, so the setback band.
        let time = inputs.site.time.unwrap_or_default();
        let setpoints = schedule_setpoints(&self.schedule, &time);
        vec![ZoneDecision::Setpoints(setpoints); inputs.zones.len()]
    }
}

/// A step with the site and every zone's state, in zone order.
pub type CompleteStep = (SiteObservation, Vec<ZoneState>);

/// A step taken at its deadline: the site, one state per zone in zone order (a missing zone
/// has its last known state, with that state's older header, or, if never heard in this
/// episode, a placeholder with no header and NaN readings), and the zones that were missing.
pub type PartialStep = (SiteObservation, Vec<ZoneState>, Vec<u32>);

/// Messages of one step not yet complete.
#[derive(Debug, Clone, Default)]
struct OpenStep {
    site: Option<SiteObservation>,
    /// By zone number; grows as states arrive (the site says how many zones there are).
    zones: Vec<Option<ZoneState>>,
}

impl OpenStep {
    fn messages(&self) -> u64 {
        u64::from(self.site.is_some()) + self.zones.iter().flatten().count() as u64
    }

    /// The step, if the site and the states of all its `zone_count` zones are in.
    fn is_complete(&self) -> bool {
        self.site.as_ref().is_some_and(|site| {
            let n = site.zone_count as usize;
            self.zones.len() >= n && self.zones[..n].iter().all(Option::is_some)
        })
    }
}

/// Gathers one step's site observation and zone states from messages arriving in any order,
/// duplicated, or of other runs, episodes and steps. The site of a step says how many zones
/// it has (`zone_count`, numbered from 0). A step is over once it completes or is taken with
/// `take_partial`: its later messages, and those of older steps, are stale.
///
/// Episodes: a message of a later episode than the current one begins that episode (as
/// `start_episode` would), so the collector follows the plant without hearing
/// `EpisodeControl`; messages of earlier episodes are dropped.
#[derive(Debug, Clone)]
pub struct StepCollector {
    run_id: String,
    episode: u32,
    open: BTreeMap<u64, OpenStep>,
    /// The last step that completed or was taken.
    done_through: Option<u64>,
    last_known: Vec<Option<ZoneState>>,
    drops: DropCounts,
}

impl StepCollector {
    /// A collector for run `run_id`, in episode 0 until told or shown otherwise.
    pub fn new(run_id: impl Into<String>) -> Self {
        StepCollector {
            run_id: run_id.into(),
            episode: 0,
            open: BTreeMap::new(),
            done_through: None,
            last_known: Vec::new(),
            drops: DropCounts::default(),
        }
    }

    /// Begins `episode`: forgets open steps and last known states (drop counts are kept).
    pub fn start_episode(&mut self, episode: u32) {
        self.episode = episode;
        self.open.clear();
        self.done_through = None;
        self.last_known.clear();
    }

    /// The current episode.
    pub fn episode(&self) -> u32 {
        self.episode
    }

    /// Messages dropped so far, by reason.
    pub fn drops(&self) -> DropCounts {
        self.drops
    }

    /// Counts a message whose bytes did not decode.
    pub fn count_undecodable(&mut self) {
        self.drops.add(DropReason::Undecodable, 1);
    }

    /// The newest state heard from `zone` in this episode.
    pub fn last_known(&self, zone: u32) -> Option<&ZoneState> {
        self.last_known.get(zone as usize)?.as_ref()
    }

    /// Takes a site observation; returns its step if that completes it.
    pub fn add_site(&mut self, site: SiteObservation) -> Option<CompleteStep> {
        let step = self.check(site.header.as_ref())?;
        let zone_count = site.zone_count as usize;
        if zone_count > MAX_ZONES {
            self.drops.add(DropReason::Invalid, 1);
            return None;
        }
        let open = self.open_step(step)?;
        if open.site.is_some() {
            self.drops.add(DropReason::Duplicate, 1);
            return None;
        }
        // States of zones the site does not have were addressed to no zone.
        let beyond = open.zones.iter().skip(zone_count).flatten().count() as u64;
        open.zones.truncate(zone_count);
        open.site = Some(site);
        self.drops.add(DropReason::WrongZone, beyond);
        self.complete(step)
    }

    /// Takes a zone state; returns its step if that completes it.
    pub fn add_state(&mut self, state: ZoneState) -> Option<CompleteStep> {
        let step = self.check(state.header.as_ref())?;
        let zone = state.zone as usize;
        let site_zones = self
            .open
            .get(&step)
            .and_then(|o| o.site.as_ref())
            .map(|s| s.zone_count as usize);
        if zone >= site_zones.unwrap_or(MAX_ZONES) {
            self.drops.add(DropReason::WrongZone, 1);
            return None;
        }
        let open = self.open_step(step)?;
        if open.zones.get(zone).is_some_and(Option::is_some) {
            self.drops.add(DropReason::Duplicate, 1);
            return None;
        }
        if open.zones.len() <= zone {
            open.zones.resize(zone + 1, None);
        }
        open.zones[zone] = Some(state.clone());
        self.remember(zone, step, state);
        self.complete(step)
    }

    /// The zones whose states step `step` still lacks, once its site has said how many zones
    /// there are (`None` before that, or if the step is over).
    pub fn missing(&self, step: u64) -> Option<Vec<u32>> {
        let open = self.open.get(&step)?;
        let site = open.site.as_ref()?;
        Some(
            (0..site.zone_count)
                .filter(|&z| !open.zones.get(z as usize).is_some_and(Option::is_some))
                .collect(),
        )
    }

    /// Ends `step` at its deadline with what arrived (see [`PartialStep`]). `None` if the step
    /// is already over, or if its site never arrived (no calendar, no zone count); the step
    /// is over either way.
    /// Gives up every step before `step` undecided: the plant has moved on to `step` (its
    /// site observation came), so no command for an older step would be applied. What they
    /// had gathered counts as stale. Returns whether there was such a step.
    pub fn abandon_before(&mut self, step: u64) -> bool {
        let Some(&oldest) = self.open.keys().next() else {
            return false;
        };
        if oldest >= step {
            return false;
        }
        let last = self.open.remove(&(step - 1)).map_or(0, |o| o.messages());
        self.finish(step - 1);
        self.drops.add(DropReason::Stale, last);
        true
    }

    pub fn take_partial(&mut self, step: u64) -> Option<PartialStep> {
        if self.done_through.is_some_and(|d| step <= d) {
            return None;
        }
        let open = self.open.remove(&step).unwrap_or_default();
        self.finish(step);
        let site = open.site?;
        let mut states = Vec::with_capacity(site.zone_count as usize);
        let mut missing = Vec::new();
        for zone in 0..site.zone_count {
            match open.zones.get(zone as usize).cloned().flatten() {
                Some(state) => states.push(state),
                None => {
                    missing.push(zone);
                    states.push(self.last_known(zone).cloned().unwrap_or(ZoneState {
                        zone,
                        temperature_c: f64::NAN,
                        rh_pct: f64::NAN,
                        ..Default::default()
                    }));
                }
            }
        }
        Some((site, states, missing))
    }

    /// The step of a message that is of this run and episode (a later episode begins) and not
    /// over, or `None` (counted).
    fn check(&mut self, header: Option<&Header>) -> Option<u64> {
        if let Some(h) = header
            && h.run_id == self.run_id
            && h.episode > self.episode
        {
            self.start_episode(h.episode);
        }
        let checked = check_header(header, &self.run_id, Some(self.episode)).and_then(|h| {
            if self.done_through.is_some_and(|d| h.step <= d) {
                Err(DropReason::Stale)
            } else {
                Ok(h.step)
            }
        });
        checked.map_err(|reason| self.drops.add(reason, 1)).ok()
    }

    /// A step decided before, given again (a restarted controller re-reading its journal):
    /// remembers its zones' states and ends it, as collecting it would have.
    pub fn replay(&mut self, site: &SiteObservation, states: &[ZoneState]) {
        let Some(step) = self.check(site.header.as_ref()) else {
            return;
        };
        for state in states.iter().filter(|s| s.zone < site.zone_count) {
            if let Some(h) = state.header.as_ref() {
                self.remember(state.zone as usize, h.step, state.clone());
            }
        }
        self.open.remove(&step);
        self.finish(step);
    }

    /// Keeps `state` as zone `zone`'s last known one if it is the newest.
    fn remember(&mut self, zone: usize, step: u64, state: ZoneState) {
        if self.last_known.len() <= zone {
            self.last_known.resize(zone + 1, None);
        }
        let newer = self.last_known[zone]
            .as_ref()
            .and_then(|s| s.header.as_ref())
            .is_none_or(|h| h.step < step);
        if newer {
            self.last_known[zone] = Some(state);
        }
    }

    /// The open step `step`, opened if needed; `None` (counted) when too many are open and
    /// it is the latest: the earliest steps are the ones worth completing.
    fn open_step(&mut self, step: u64) -> Option<&mut OpenStep> {
        if !self.open.contains_key(&step) && self.open.len() >= MAX_OPEN_STEPS {
            let latest = self.open.keys().next_back().copied().unwrap_or(step);
            if step > latest {
                self.drops.add(DropReason::TooEarly, 1);
                return None;
            }
            if let Some(evicted) = self.open.remove(&latest) {
                self.drops.add(DropReason::TooEarly, evicted.messages());
            }
        }
        Some(self.open.entry(step).or_default())
    }

    /// The step, if everything of it is in (which ends it).
    fn complete(&mut self, step: u64) -> Option<CompleteStep> {
        if !self.open.get(&step)?.is_complete() {
            return None;
        }
        let open = self.open.remove(&step)?;
        self.finish(step);
        let site = open.site?;
        let zones = open.zones.into_iter().flatten().collect();
        Some((site, zones))
    }

    /// Ends `step`: older open steps can no longer be used (their messages count as stale).
    fn finish(&mut self, step: u64) {
        self.done_through = Some(step);
        let newer = self.open.split_off(&step);
        let abandoned: u64 = self.open.values().map(OpenStep::messages).sum();
        self.drops.add(DropReason::Stale, abandoned);
        self.open = newer;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vavswarm_proto::paper::c_to_f;
    use vavswarm_proto::v1::SimTime;

    const RUN: &str = "run-1";
    const ZONES: u32 = 3;

    /// A calendar of the given day (1 Sunday .. 7 Saturday) and hour.
    fn sim_time(day_of_week: u32, hour_of_day: f64) -> SimTime {
        SimTime {
            day_of_week,
            hour_of_day,
            ..Default::default()
        }
    }

    fn header(step: u64) -> Header {
        Header {
            run_id: RUN.into(),
            episode: 0,
            step,
            sim_hours: 0.0,
        }
    }

    fn site(step: u64) -> SiteObservation {
        SiteObservation {
            header: Some(header(step)),
            time: Some(sim_time(2, 10.0)),
            zone_count: ZONES,
            ..Default::default()
        }
    }

    fn zone(step: u64, zone: u32) -> ZoneState {
        ZoneState {
            header: Some(header(step)),
            zone,
            temperature_c: 20.0 + zone as f64,
            ..Default::default()
        }
    }

    fn band_f(decision: &ZoneDecision) -> (f64, f64) {
        match decision {
            ZoneDecision::Setpoints(sp) => (
                (c_to_f(sp.heating_c) * 1e6).round() / 1e6,
                (c_to_f(sp.cooling_c) * 1e6).round() / 1e6,
            ),
            other => panic!("expected set points, got {other:?}"),
        }
    }

    #[test]
    fn the_schedule_controller_follows_the_site_calendar() {
        let mut c = ScheduleController::default();
        let zones: Vec<ZoneState> = (0..ZONES).map(|z| zone(0, z)).collect();
        let weekday = site(0);
        let d = c.decide(&StepInputs {
            site: &weekday,
            zones: &zones,
        });
        assert_eq!(d.len(), 3);
        assert!(d.iter().all(|d| band_f(d) == (71.0, 74.0)), "{d:?}");

        let saturday = SiteObservation {
            time: Some(sim_time(7, 10.0)),
            ..site(0)
        };
        let d = c.decide(&StepInputs {
            site: &saturday,
            zones: &zones,
        });
        assert!(d.iter().all(|d| band_f(d) == (65.0, 80.0)), "{d:?}");

        let no_calendar = SiteObservation {
            time: None,
            ..site(0)
        };
        let d = c.decide(&StepInputs {
            site: &no_calendar,
            zones: &zones,
        });
        assert_eq!(band_f(&d[0]), (65.0, 80.0), "setback without a calendar");
    }

    #[test]
    fn decisions_become_one_command_per_zone() {
        let decisions = [
            ZoneDecision::Policy(ComfortPolicy::On),
            ZoneDecision::Setpoints(Setpoints {
                heating_c: 20.0,
                cooling_c: 25.0,
            }),
        ];
        let h = Header {
            run_id: "ignored".into(),
            episode: 3,
            step: 9,
            sim_hours: 1.5,
        };
        let cmds = commands(RUN, &h, &decisions, "dqn");
        assert_eq!(cmds.len(), 2);
        assert_eq!(cmds[1].zone, 1);
        assert_eq!(cmds[0].controller, "dqn");
        let sent = cmds[0].header.as_ref().unwrap();
        assert_eq!((sent.run_id.as_str(), sent.episode, sent.step), (RUN, 3, 9));
        for (cmd, decision) in cmds.iter().zip(&decisions) {
            assert_eq!(
                ZoneDecision::from_command(cmd.command.as_ref()),
                Some(*decision)
            );
        }
        assert_eq!(
            ZoneDecision::from_command(Some(&Command::Policy(0))),
            None,
            "unspecified is not a decision"
        );
    }

    #[test]
    fn a_step_completes_only_with_the_site_and_every_zone() {
        let mut c = StepCollector::new(RUN);
        assert_eq!(c.add_state(zone(0, 2)), None);
        assert_eq!(c.add_state(zone(0, 0)), None);
        assert_eq!(c.add_state(zone(0, 0)), None, "duplicate");
        assert_eq!(c.add_site(site(0)), None, "zone 1 missing");
        let (s, zones) = c.add_state(zone(0, 1)).expect("complete");
        assert_eq!(s, site(0));
        let order: Vec<u32> = zones.iter().map(|z| z.zone).collect();
        assert_eq!(order, vec![0, 1, 2], "in zone order");
        assert_eq!(c.add_state(zone(0, 1)), None, "the step is over: stale");
        assert_eq!(c.drops().duplicate, 1);
        assert_eq!(c.drops().stale, 1);

        // The site can come last too, and a site of zero zones is complete alone.
        for z in 0..ZONES {
            assert_eq!(c.add_state(zone(1, z)), None);
        }
        assert!(c.add_site(site(1)).is_some());
        let empty = SiteObservation {
            zone_count: 0,
            ..site(2)
        };
        assert_eq!(c.add_site(empty).map(|(_, z)| z.len()), Some(0));
    }

    #[test]
    fn other_runs_episodes_zones_and_stale_steps_are_ignored() {
        let mut c = StepCollector::new(RUN);
        let mut foreign = zone(1, 0);
        foreign.header.as_mut().unwrap().run_id = "other".into();
        assert_eq!(c.add_state(foreign), None);
        // Zone 7 before the site is kept, then dropped when the site says 3 zones.
        assert_eq!(c.add_state(zone(1, 7)), None);
        assert_eq!(c.add_state(zone(1, u32::MAX)), None, "beyond any zone");
        let huge = SiteObservation {
            zone_count: u32::MAX,
            ..site(1)
        };
        assert_eq!(c.add_site(huge), None);

        // Step 0 half in, then step 1 completes: step 0 is abandoned, its messages stale.
        c.add_site(site(0));
        c.add_state(zone(0, 0));
        c.add_site(site(1));
        assert_eq!(c.add_state(zone(1, 3)), None, "the site has 3 zones");
        for z in 0..2 {
            assert_eq!(c.add_state(zone(1, z)), None);
        }
        assert!(c.add_state(zone(1, 2)).is_some());
        assert_eq!(c.add_state(zone(0, 1)), None, "stale");
        let d = c.drops();
        assert_eq!(
            (d.foreign_run, d.wrong_zone, d.invalid, d.stale),
            (1, 3, 1, 3)
        );
        assert_eq!(c.take_partial(0), None, "over");
    }

    #[test]
    fn steps_before_a_newer_site_are_given_up_undecided() {
        let mut c = StepCollector::new(RUN);
        // Steps 3 and 5 half in; the plant's site of step 9 comes (it went on without them).
        c.add_site(site(3));
        c.add_state(zone(3, 0));
        c.add_state(zone(5, 1));
        assert!(!c.abandon_before(3), "nothing before 3");
        assert!(c.abandon_before(9));
        assert_eq!(c.drops().stale, 3, "what steps 3 and 5 had gathered");
        assert_eq!(c.take_partial(5), None, "given up");
        assert_eq!(c.add_state(zone(5, 2)), None);
        assert_eq!(c.drops().stale, 4, "late for a step given up");
        assert!(!c.abandon_before(9), "nothing open any more");
        // Step 9 itself is collected as usual.
        assert_eq!(c.add_site(site(9)), None);
        for z in 0..ZONES - 1 {
            assert_eq!(c.add_state(zone(9, z)), None);
        }
        assert!(c.add_state(zone(9, ZONES - 1)).is_some());
    }

    #[test]
    fn a_later_episode_begins_and_an_earlier_one_is_dropped() {
        let mut c = StepCollector::new(RUN);
        c.add_site(site(5));
        let later = |step| {
            let mut s = site(step);
            s.header.as_mut().unwrap().episode = 2;
            s
        };
        assert_eq!(c.add_site(later(0)), None, "zones of step 0 to come");
        assert_eq!(c.episode(), 2);
        assert_eq!(c.add_state(zone(0, 0)), None, "episode 0 is over");
        assert_eq!(c.drops().wrong_episode, 1);
    }

    #[test]
    fn a_deadline_reports_the_missing_zones() {
        let mut c = StepCollector::new(RUN);
        // Step 4: only zone 1 heard. Step 5: zones 0 and 2 heard; zone 1 missing.
        c.add_site(site(4));
        c.add_state(zone(4, 1));
        c.add_site(site(5));
        c.add_state(zone(5, 0));
        c.add_state(zone(5, 2));
        assert_eq!(c.missing(5), Some(vec![1]));
        assert_eq!(c.missing(3), None, "never opened");
        let (s, zones, missing) = c.take_partial(5).expect("step 5 not over");
        assert_eq!(s, site(5));
        assert_eq!(missing, vec![1]);
        let order: Vec<u32> = zones.iter().map(|z| z.zone).collect();
        assert_eq!(order, vec![0, 1, 2], "one state per zone, in zone order");
        assert_eq!(zones[1], zone(4, 1), "the last known state stands in");
        assert_eq!(zones[2], zone(5, 2));
        assert_eq!(c.add_state(zone(5, 1)), None, "too late");
        assert_eq!(c.take_partial(5), None);
        assert_eq!(
            c.drops().stale,
            3,
            "step 4 abandoned (2 messages), and the late one"
        );

        // Step 6: zone 2 never heard in this episode → a placeholder; no site → nothing.
        c.start_episode(0);
        c.add_site(site(6));
        c.add_state(zone(6, 0));
        let (_, zones, missing) = c.take_partial(6).unwrap();
        assert_eq!(missing, vec![1, 2]);
        assert!(zones[2].header.is_none() && zones[2].temperature_c.is_nan());
        assert_eq!(zones[2].zone, 2);
        c.add_state(zone(7, 0));
        assert_eq!(c.take_partial(7), None, "no site");
        assert_eq!(c.add_site(site(7)), None, "and the step is over");
    }

    #[test]
    fn far_future_steps_cannot_crowd_out_the_current_one() {
        let mut c = StepCollector::new(RUN);
        for s in 100..100 + MAX_OPEN_STEPS as u64 + 5 {
            c.add_site(site(s));
        }
        assert_eq!(c.drops().too_early, 5);
        // Step 0 evicts the latest far-future step and still completes.
        c.add_site(site(0));
        for z in 0..ZONES - 1 {
            c.add_state(zone(0, z));
        }
        assert!(c.add_state(zone(0, ZONES - 1)).is_some());
        assert_eq!(c.drops().too_early, 6);
    }
}
