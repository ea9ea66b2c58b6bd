//! Shadow controllers on record: what each shadow would have commanded, step by step and zone
//! by zone, beside what the commanding controller did command, and how often they agree.
//!
//! Two commands agree when they would put the zone under the same set points: the same comfort
//! policy, or set points within [`AGREE_C`] of each other, heating and cooling. A policy is
//! compared by the set points it stands for (ON the comfort band, OFF the safe band), and set
//! points as the zone applies them (inside the safe band), so a schedule's 71/74 °F agrees
//! with a learner's ON.

use std::collections::BTreeMap;

use serde::Serialize;
use vavswarm_proto::v1::{ComfortPolicy, Setpoints, ZoneCommand};

use crate::band::{clamp_to_safe_band, policy_setpoints};
use crate::controller::ZoneDecision;
use crate::intake::{DropCounts, DropReason, check_header};

/// Set points this close (°C), heating and cooling, are the same command.
pub const AGREE_C: f64 = 0.05;

/// Steps kept open for commands still to come: a step this far behind the newest one heard is
/// written with what it has. A week of 5-minute steps: the plant never waits for a shadow, so
/// a slow one (an MPC in a debug build) falls hundreds of steps behind the commanding
/// controller, and a shorter window dropped its late commands.
const OPEN_STEPS: u64 = 2016;

/// The set points a decision puts its zone under, as the zone agent applies them.
fn applied_setpoints(decision: &ZoneDecision) -> Option<Setpoints> {
    match decision {
        ZoneDecision::Policy(policy) => policy_setpoints(*policy),
        ZoneDecision::Setpoints(sp) => Some(clamp_to_safe_band(*sp).0),
    }
}

/// Whether two decisions would put a zone under the same set points (see the module doc).
pub fn agrees(a: &ZoneDecision, b: &ZoneDecision) -> bool {
    if let (ZoneDecision::Policy(x), ZoneDecision::Policy(y)) = (a, b)
        && x == y
    {
        return true;
    }
    match (applied_setpoints(a), applied_setpoints(b)) {
        (Some(a), Some(b)) => {
            (a.heating_c - b.heating_c).abs() <= AGREE_C
                && (a.cooling_c - b.cooling_c).abs() <= AGREE_C
        }
        _ => false,
    }
}

/// A decision as three columns: the policy (`ON`/`OFF`) or the two set points, whichever the
/// command carried.
fn columns(decision: Option<&ZoneDecision>) -> (Option<&'static str>, Option<f64>, Option<f64>) {
    match decision {
        Some(ZoneDecision::Policy(ComfortPolicy::On)) => (Some("ON"), None, None),
        Some(ZoneDecision::Policy(_)) => (Some("OFF"), None, None),
        Some(ZoneDecision::Setpoints(sp)) => (None, Some(sp.heating_c), Some(sp.cooling_c)),
        None => (None, None, None),
    }
}

/// One row of `shadows.csv`: one shadow's command to one zone at one step, and the commanding
/// controller's. Empty fields: what the command did not carry, or a command that never came.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShadowRow {
    pub step: u64,
    pub zone: u32,
    pub shadow: String,
    pub policy: Option<&'static str>,
    pub heating_c: Option<f64>,
    pub cooling_c: Option<f64>,
    pub commanding_policy: Option<&'static str>,
    pub commanding_heating_c: Option<f64>,
    pub commanding_cooling_c: Option<f64>,
    /// Empty when the commanding controller's command for the step and zone never came.
    pub agrees: Option<bool>,
}

/// One shadow's figures over the run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ShadowAgreement {
    /// Steps it sent at least one command for.
    pub steps: u64,
    /// Commands it sent (one per zone and step).
    pub commands: u64,
    /// Of those, the ones the commanding controller also sent a command for.
    pub compared: u64,
    /// Of those, the ones that agree.
    pub agreeing: u64,
    /// `agreeing` in % of `compared` (0 with nothing compared).
    pub agreement_pct: f64,
}

/// The commands of one step heard so far.
#[derive(Debug, Clone)]
struct OpenStep {
    commanding: Vec<Option<ZoneDecision>>,
    /// Per shadow, per zone.
    shadows: Vec<Vec<Option<ZoneDecision>>>,
}

impl OpenStep {
    fn new(shadows: usize, zones: usize) -> Self {
        OpenStep {
            commanding: vec![None; zones],
            shadows: vec![vec![None; zones]; shadows],
        }
    }

    fn complete(&self) -> bool {
        self.commanding.iter().all(Option::is_some)
            && self.shadows.iter().flatten().all(Option::is_some)
    }
}

/// Gathers the shadows' and the commanding controller's commands of one run's episode, in any
/// order, and hands back `shadows.csv`'s rows in step order once a step has all its commands
/// (or has waited long enough for them), keeping each shadow's agreement.
#[derive(Debug, Clone)]
pub struct ShadowLog {
    run_id: String,
    episode: u32,
    zones: usize,
    names: Vec<String>,
    open: BTreeMap<u64, OpenStep>,
    /// The last step whose rows were handed back.
    written_through: Option<u64>,
    agreement: Vec<ShadowAgreement>,
    drops: DropCounts,
}

impl ShadowLog {
    /// A log of episode `episode` of run `run_id`, for `zones` zones and the shadows `names`.
    pub fn new(run_id: &str, episode: u32, zones: usize, names: Vec<String>) -> Self {
        ShadowLog {
            run_id: run_id.to_string(),
            episode,
            zones,
            agreement: vec![ShadowAgreement::default(); names.len()],
            names,
            open: BTreeMap::new(),
            written_through: None,
            drops: DropCounts::default(),
        }
    }

    /// Takes a command of the commanding controller; returns the rows it releases.
    pub fn add_commanding(&mut self, command: &ZoneCommand) -> Vec<ShadowRow> {
        self.add(None, command)
    }

    /// Takes a command of shadow `name`; returns the rows it releases.
    pub fn add_shadow(&mut self, name: &str, command: &ZoneCommand) -> Vec<ShadowRow> {
        match self.names.iter().position(|n| n == name) {
            Some(index) => self.add(Some(index), command),
            None => {
                self.drops.add(DropReason::Invalid, 1);
                Vec::new()
            }
        }
    }

    /// Whether every step heard of has been handed back.
    pub fn settled(&self) -> bool {
        self.open.is_empty()
    }

    /// The rows of every step still open, with what they have: the episode is over.
    pub fn finish(&mut self) -> Vec<ShadowRow> {
        self.release(Some(u64::MAX))
    }

    /// Each shadow's figures so far, by name.
    pub fn agreement(&self) -> BTreeMap<String, ShadowAgreement> {
        self.names
            .iter()
            .cloned()
            .zip(self.agreement.iter().cloned())
            .collect()
    }

    /// Commands not used, by reason (another run or episode, a zone or shadow there is not,
    /// no command in it, a repeat, or too late).
    pub fn drops(&self) -> DropCounts {
        self.drops
    }

    fn add(&mut self, shadow: Option<usize>, command: &ZoneCommand) -> Vec<ShadowRow> {
        let checked = check_header(command.header.as_ref(), &self.run_id, Some(self.episode))
            .map(|h| h.step)
            .and_then(|step| match self.written_through {
                Some(done) if step <= done => Err(DropReason::Stale),
                _ => Ok(step),
            })
            .and_then(|step| {
                if (command.zone as usize) < self.zones {
                    Ok(step)
                } else {
                    Err(DropReason::WrongZone)
                }
            })
            .and_then(|step| {
                ZoneDecision::from_command(command.command.as_ref())
                    .map(|d| (step, d))
                    .ok_or(DropReason::Invalid)
            });
        let (step, decision) = match checked {
            Ok(taken) => taken,
            Err(reason) => {
                self.drops.add(reason, 1);
                return Vec::new();
            }
        };
        let (shadows, zones) = (self.names.len(), self.zones);
        let open = self
            .open
            .entry(step)
            .or_insert_with(|| OpenStep::new(shadows, zones));
        let slot = match shadow {
            Some(i) => &mut open.shadows[i][command.zone as usize],
            None => &mut open.commanding[command.zone as usize],
        };
        if slot.is_some() {
            self.drops.add(DropReason::Duplicate, 1);
            return Vec::new();
        }
        *slot = Some(decision);
        let newest = self.open.keys().next_back().copied().unwrap_or(step);
        self.release(newest.checked_sub(OPEN_STEPS))
    }

    /// Hands back, in step order, the open steps that are complete or not after `through`,
    /// up to the first that is neither.
    fn release(&mut self, through: Option<u64>) -> Vec<ShadowRow> {
        let mut rows = Vec::new();
        while let Some(entry) = self.open.first_entry() {
            let left_behind = through.is_some_and(|t| *entry.key() <= t);
            if !(entry.get().complete() || left_behind) {
                break;
            }
            let (step, open) = entry.remove_entry();
            self.written_through = Some(step);
            for (index, zones) in open.shadows.iter().enumerate() {
                let sums = &mut self.agreement[index];
                if zones.iter().any(Option::is_some) {
                    sums.steps += 1;
                }
                for (zone, (decision, commanding)) in zones.iter().zip(&open.commanding).enumerate()
                {
                    let Some(decision) = decision else { continue };
                    let agrees = commanding.as_ref().map(|c| agrees(decision, c));
                    sums.commands += 1;
                    if let Some(agrees) = agrees {
                        sums.compared += 1;
                        sums.agreeing += u64::from(agrees);
                    }
                    sums.agreement_pct = if sums.compared == 0 {
                        0.0
                    } else {
                        sums.agreeing as f64 / sums.compared as f64 * 100.0
                    };
                    let (policy, heating_c, cooling_c) = columns(Some(decision));
                    let (commanding_policy, commanding_heating_c, commanding_cooling_c) =
                        columns(commanding.as_ref());
                    rows.push(ShadowRow {
                        step,
                        zone: zone as u32,
                        shadow: self.names[index].clone(),
                        policy,
                        heating_c,
                        cooling_c,
                        commanding_policy,
                        commanding_heating_c,
                        commanding_cooling_c,
                        agrees,
                    });
                }
            }
        }
        rows
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vavswarm_proto::paper::f_to_c;
    use vavswarm_proto::v1::Header;
    use vavswarm_proto::v1::zone_command::Command;

    const RUN: &str = "run-1";

    fn on() -> ZoneDecision {
        ZoneDecision::Policy(ComfortPolicy::On)
    }
    fn off() -> ZoneDecision {
        ZoneDecision::Policy(ComfortPolicy::Off)
    }
    fn band_f(heating_f: f64, cooling_f: f64) -> ZoneDecision {
        ZoneDecision::Setpoints(Setpoints {
            heating_c: f_to_c(heating_f),
            cooling_c: f_to_c(cooling_f),
        })
    }

    fn command(step: u64, zone: u32, decision: ZoneDecision) -> ZoneCommand {
        ZoneCommand {
            header: Some(Header {
                run_id: RUN.into(),
                episode: 0,
                step,
                sim_hours: 0.0,
            }),
            zone,
            command: Some(decision.to_command()),
            controller: "test".into(),
        }
    }

    #[test]
    fn commands_agree_when_they_mean_the_same_set_points() {
        assert!(agrees(&on(), &on()));
        assert!(!agrees(&on(), &off()));
        // The schedule's occupied band is ON's, its setback band is not OFF's safe band.
        assert!(agrees(&band_f(71.0, 74.0), &on()));
        assert!(agrees(&on(), &band_f(71.0, 74.0)));
        assert!(!agrees(&band_f(65.0, 80.0), &off()));
        assert!(agrees(&band_f(60.0, 90.0), &off()));
        // Within 0.05 °C on both, and not beyond.
        let near = |dh: f64, dc: f64| {
            ZoneDecision::Setpoints(Setpoints {
                heating_c: 20.0 + dh,
                cooling_c: 24.0 + dc,
            })
        };
        assert!(agrees(&near(0.0, 0.0), &near(0.04, -0.04)));
        assert!(!agrees(&near(0.0, 0.0), &near(0.06, 0.0)));
        assert!(!agrees(&near(0.0, 0.0), &near(0.0, -0.06)));
        // Set points beyond the safe band are compared as the zone applies them.
        assert!(agrees(&band_f(50.0, 100.0), &off()));
        let nan = ZoneDecision::Setpoints(Setpoints {
            heating_c: f64::NAN,
            cooling_c: f64::NAN,
        });
        assert!(agrees(&nan, &off()), "NaN set points become the safe band");
        assert!(!agrees(
            &ZoneDecision::Policy(ComfortPolicy::Unspecified),
            &on()
        ));
    }

    #[test]
    fn a_step_is_written_once_it_has_every_command_in_step_order() {
        let mut log = ShadowLog::new(RUN, 0, 2, vec!["pid".into(), "mpc".into()]);
        // Step 0 opens, then step 1 comes in full: it waits for step 0.
        assert!(log.add_shadow("pid", &command(0, 0, off())).is_empty());
        for zone in 0..2 {
            assert!(log.add_commanding(&command(1, zone, on())).is_empty());
            assert!(log.add_shadow("pid", &command(1, zone, on())).is_empty());
            assert!(log.add_shadow("mpc", &command(1, zone, off())).is_empty());
        }
        assert!(log.add_shadow("pid", &command(0, 1, off())).is_empty());
        for zone in 0..2 {
            assert!(log.add_shadow("mpc", &command(0, zone, off())).is_empty());
        }
        assert!(log.add_commanding(&command(0, 0, off())).is_empty());
        assert!(!log.settled());
        let rows = log.add_commanding(&command(0, 1, band_f(71.0, 74.0)));
        assert!(log.settled());
        let order: Vec<(u64, u32, &str)> = rows
            .iter()
            .map(|r| (r.step, r.zone, r.shadow.as_str()))
            .collect();
        assert_eq!(
            order,
            [
                (0, 0, "pid"),
                (0, 1, "pid"),
                (0, 0, "mpc"),
                (0, 1, "mpc"),
                (1, 0, "pid"),
                (1, 1, "pid"),
                (1, 0, "mpc"),
                (1, 1, "mpc"),
            ]
        );
        let row = &rows[1];
        assert_eq!(row.policy, Some("OFF"));
        assert_eq!((row.heating_c, row.cooling_c), (None, None));
        assert_eq!(row.commanding_policy, None);
        assert!((row.commanding_heating_c.unwrap() - f_to_c(71.0)).abs() < 1e-12);
        assert_eq!(row.agrees, Some(false));
        let agreement = log.agreement();
        let pid = &agreement["pid"];
        assert_eq!((pid.steps, pid.commands, pid.compared), (2, 4, 4));
        // pid: step 0 agrees on zone 0 (OFF/OFF), not zone 1 (OFF/ON band); step 1 both ON.
        assert_eq!(pid.agreeing, 3);
        assert!((pid.agreement_pct - 75.0).abs() < 1e-12);
        let mpc = &agreement["mpc"];
        assert_eq!((mpc.agreeing, mpc.compared), (1, 4));
    }

    #[test]
    fn strangers_repeats_and_late_commands_are_dropped() {
        let mut log = ShadowLog::new(RUN, 0, 1, vec!["pid".into()]);
        let mut foreign = command(0, 0, on());
        foreign.header.as_mut().unwrap().run_id = "other".into();
        assert!(log.add_shadow("pid", &foreign).is_empty());
        let mut later_episode = command(0, 0, on());
        later_episode.header.as_mut().unwrap().episode = 1;
        assert!(log.add_shadow("pid", &later_episode).is_empty());
        assert!(log.add_shadow("dqn", &command(0, 0, on())).is_empty());
        assert!(log.add_shadow("pid", &command(0, 3, on())).is_empty());
        let mut empty = command(0, 0, on());
        empty.command = Some(Command::Policy(0));
        assert!(log.add_shadow("pid", &empty).is_empty());
        assert!(log.add_commanding(&command(0, 0, on())).is_empty());
        assert!(
            log.add_commanding(&command(0, 0, on())).is_empty(),
            "repeat"
        );
        assert_eq!(log.add_shadow("pid", &command(0, 0, on())).len(), 1);
        assert!(
            log.add_shadow("pid", &command(0, 0, on())).is_empty(),
            "late"
        );
        let d = log.drops();
        assert_eq!(
            (d.foreign_run, d.wrong_episode, d.wrong_zone, d.invalid),
            (1, 1, 1, 2)
        );
        assert_eq!((d.duplicate, d.stale), (1, 1));
        assert_eq!(log.agreement()["pid"].commands, 1);
    }

    #[test]
    fn a_step_missing_a_command_is_written_once_it_is_left_behind_or_at_the_end() {
        let mut log = ShadowLog::new(RUN, 0, 1, vec!["pid".into()]);
        // Step 0: the shadow decided, the commanding command never comes.
        assert!(log.add_shadow("pid", &command(0, 0, on())).is_empty());
        for step in 1..OPEN_STEPS {
            log.add_shadow("pid", &command(step, 0, on()));
        }
        let rows = log.add_shadow("pid", &command(OPEN_STEPS, 0, on()));
        assert_eq!(rows.len(), 1, "step 0 is {OPEN_STEPS} steps behind");
        assert_eq!((rows[0].step, rows[0].agrees), (0, None));
        let rest = log.finish();
        assert_eq!(rest.len() as u64, OPEN_STEPS);
        assert!(log.settled());
        let pid = &log.agreement()["pid"];
        assert_eq!(
            (pid.steps, pid.commands, pid.compared),
            (OPEN_STEPS + 1, OPEN_STEPS + 1, 0)
        );
        assert_eq!(pid.agreement_pct, 0.0);
    }
}
