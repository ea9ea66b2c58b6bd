//! One control step between EnergyPlus and the wire contract, in one place for the swarm's
//! plant node and the in-process run alike: an observation becomes the site observation and
//! each zone's sensors (`step_messages`); the zones' actuations become the set points to
//! apply and the record of the step ([`PlantLedger`]), completed with its energy once
//! EnergyPlus has simulated it.

use vavswarm_plant::energyplus::{
    Observation, RunSummary, SimTime as PlantTime, StepEnergy, ZoneSetpoints,
};
use vavswarm_proto::v1::{
    Header, Mode, OutdoorSource, SimTime, SiteObservation, StepRecord, ZoneActuation, ZoneSensors,
    ZoneStep,
};

/// Why the plant refuses an actuation before it is journaled or applied, if it does: set
/// points that are not finite, crossed (heating above cooling) or outside the safe band
/// every zone agent clamps its commands into. A zone whose actuation is refused is handled
/// as one whose actuation did not come: its previous set points are held.
pub(crate) fn refusal(actuation: &ZoneActuation) -> Option<&'static str> {
    let (heating, cooling) = (actuation.heating_setpoint_c, actuation.cooling_setpoint_c);
    let (low, high) = (
        vavswarm_proto::paper::f_to_c(vavswarm_proto::paper::SAFE_BAND_F.0) - SAFE_BAND_SLACK_C,
        vavswarm_proto::paper::f_to_c(vavswarm_proto::paper::SAFE_BAND_F.1) + SAFE_BAND_SLACK_C,
    );
    if !heating.is_finite() || !cooling.is_finite() {
        Some("set points not finite")
    } else if heating > cooling {
        Some("heating set point above cooling")
    } else if heating < low || cooling > high {
        Some("set points outside the safe band")
    } else {
        None
    }
}

/// Rounding room at the safe band's edges, °C (set points are converted from °F).
const SAFE_BAND_SLACK_C: f64 = 1e-6;

/// The episode a launch runs (one per launch).
pub const EPISODE: u32 = 1;

/// Whether a step starts in the paper's working hours (weekdays 08:00 to 17:00).
pub(crate) fn working_hours(time: &PlantTime) -> bool {
    time.in_working_hours()
}

/// The wire form of the plant's calendar.
pub(crate) fn sim_time(t: &PlantTime) -> SimTime {
    SimTime {
        month: t.month.into(),
        day: t.day.into(),
        day_of_week: t.day_of_week.into(),
        holiday: t.holiday,
        day_of_year: t.day_of_year.into(),
        hour_of_day: t.hour_of_day,
        step_hours: t.step_hours,
    }
}

/// The header of a step's messages.
pub(crate) fn header(run_id: &str, episode: u32, step: u64, t: &PlantTime) -> Header {
    Header {
        run_id: run_id.to_string(),
        episode,
        step,
        sim_hours: (f64::from(t.day_of_year) - 1.0) * 24.0 + t.hour_of_day,
    }
}

/// The site observation of one plant observation (what a step's record opens with).
pub fn site_message(run_id: &str, obs: &Observation) -> SiteObservation {
    SiteObservation {
        header: Some(header(run_id, EPISODE, obs.step, &obs.time)),
        time: Some(sim_time(&obs.time)),
        outdoor_drybulb_c: obs.site.outdoor_drybulb_c,
        outdoor_rh_pct: obs.site.outdoor_rh_pct,
        working_hours: working_hours(&obs.time),
        hvac_energy_j: obs.last_step_energy.hvac_j,
        heating_energy_j: obs.last_step_energy.heating_j,
        cooling_energy_j: obs.last_step_energy.cooling_j,
        fan_energy_j: obs.last_step_energy.fans_j,
        zone_count: obs.zones.len() as u32,
        outdoor_source: OutdoorSource::Simulator as i32,
    }
}

/// The messages the plant publishes for one observation: the site and each zone's sensors.
pub(crate) fn step_messages(
    run_id: &str,
    obs: &Observation,
) -> (SiteObservation, Vec<ZoneSensors>) {
    let site = site_message(run_id, obs);
    let (head, time, working) = (site.header.clone(), site.time, site.working_hours);
    let sensors = (0u32..)
        .zip(&obs.zones)
        .map(|(i, z)| ZoneSensors {
            header: head.clone(),
            zone: i,
            temperature_c: z.temperature_c,
            rh_pct: z.rh_pct,
            heating_setpoint_c: z.heating_setpoint_c,
            cooling_setpoint_c: z.cooling_setpoint_c,
            time,
            working_hours: working,
        })
        .collect();
    (site, sensors)
}

/// The set points an actuation asks for.
pub(crate) fn setpoints_of(a: &ZoneActuation) -> ZoneSetpoints {
    ZoneSetpoints {
        heating_c: a.heating_setpoint_c,
        cooling_c: a.cooling_setpoint_c,
    }
}

/// The plant's side of the steps, bus or no bus: the set points in force per zone, and the
/// record of the step being simulated, which is complete once its energy is known (at the
/// next observation, or from the run's total after the last step).
#[derive(Debug, Default)]
pub struct PlantLedger {
    /// The set points in force, per zone (`None`: the model's own schedule).
    applied: Vec<Option<ZoneSetpoints>>,
    /// Each zone agent's dropped-message count, from its last actuation.
    last_dropped: Vec<u64>,
    /// The record of the step being simulated.
    pending: Option<StepRecord>,
    /// The energy of the records completed so far, J.
    recorded_energy_j: f64,
    /// Records completed.
    records: u64,
    /// Zone-steps whose actuation did not come (previous set points held).
    missed: u64,
    /// Zone-steps whose actuation followed the zone's fall-back schedule.
    fallback: u64,
}

impl PlantLedger {
    /// A ledger for `zones` zones, each on the model's own schedule until actuated.
    pub fn new(zones: usize) -> Self {
        PlantLedger {
            applied: vec![None; zones],
            last_dropped: vec![0; zones],
            ..PlantLedger::default()
        }
    }

    /// The step being simulated is over and used `energy`: its record, complete.
    pub fn close(&mut self, energy: &StepEnergy) -> Option<StepRecord> {
        let mut record = self.pending.take()?;
        record.hvac_energy_j = energy.hvac_j;
        record.heating_energy_j = energy.heating_j;
        record.cooling_energy_j = energy.cooling_j;
        record.fan_energy_j = energy.fans_j;
        self.recorded_energy_j += energy.hvac_j;
        self.records += 1;
        Some(record)
    }

    /// The run has ended: the last step's record, with the energy the run's total leaves for
    /// it (only the HVAC total is known for it).
    pub fn close_last(&mut self, summary: &RunSummary) -> Option<StepRecord> {
        let energy = StepEnergy {
            hvac_j: summary.energy.hvac_j - self.recorded_energy_j,
            ..Default::default()
        };
        self.close(&energy)
    }

    /// Step `obs` begins with these actuations (`None`: the zone's did not come, and its
    /// previous set points hold): opens the step's record and returns the set points to apply.
    pub fn apply(
        &mut self,
        site: &SiteObservation,
        obs: &Observation,
        actuations: &[Option<ZoneActuation>],
    ) -> Vec<Option<ZoneSetpoints>> {
        for (i, actuation) in actuations.iter().enumerate() {
            match actuation {
                Some(a) => {
                    self.applied[i] = Some(setpoints_of(a));
                    self.fallback += u64::from(a.mode == Mode::Fallback as i32);
                }
                None => self.missed += 1,
            }
        }
        self.pending = Some(self.record(site, obs, actuations));
        for (slot, actuation) in self.last_dropped.iter_mut().zip(actuations) {
            if let Some(a) = actuation {
                *slot = a.dropped;
            }
        }
        self.applied.clone()
    }

    /// Marks the zones of the step just opened whose field device was offline.
    pub(crate) fn mark_offline(&mut self, offline: &[bool]) {
        if let Some(record) = self.pending.as_mut() {
            for (zone, &offline) in record.zones.iter_mut().zip(offline) {
                zone.offline = offline;
            }
        }
    }

    /// Records completed so far.
    pub(crate) fn records(&self) -> u64 {
        self.records
    }

    /// Zone-steps whose actuation did not come.
    pub(crate) fn missed(&self) -> u64 {
        self.missed
    }

    /// Zone-steps whose actuation followed the fall-back schedule.
    pub(crate) fn fallback(&self) -> u64 {
        self.fallback
    }

    /// The HVAC energy of the records completed so far, summed in step order, J.
    pub(crate) fn recorded_energy_j(&self) -> f64 {
        self.recorded_energy_j
    }

    /// The record of the step `obs` opens: each zone's readings, the set points in force and
    /// what its actuation said, or that it missed the step.
    fn record(
        &self,
        site: &SiteObservation,
        obs: &Observation,
        actuations: &[Option<ZoneActuation>],
    ) -> StepRecord {
        let zones = obs
            .zones
            .iter()
            .zip(actuations)
            .zip(self.applied.iter().zip(&self.last_dropped))
            .map(|((z, actuation), (applied, last_dropped))| ZoneStep {
                temperature_c: z.temperature_c,
                rh_pct: z.rh_pct,
                heating_setpoint_c: applied.map_or(z.heating_setpoint_c, |s| s.heating_c),
                cooling_setpoint_c: applied.map_or(z.cooling_setpoint_c, |s| s.cooling_c),
                policy: actuation.as_ref().map(|a| a.policy).unwrap_or_default(),
                mode: actuation.as_ref().map(|a| a.mode).unwrap_or_default(),
                missed: actuation.is_none(),
                dropped: actuation.as_ref().map_or(*last_dropped, |a| a.dropped),
                offline: false,
            })
            .collect();
        StepRecord {
            header: site.header.clone(),
            time: site.time,
            outdoor_drybulb_c: obs.site.outdoor_drybulb_c,
            outdoor_rh_pct: obs.site.outdoor_rh_pct,
            working_hours: site.working_hours,
            zones,
            outdoor_source: site.outdoor_source,
            ..Default::default()
        }
    }
}

#[cfg(test)]
mod refusal_tests {
    use super::*;

    fn actuation(heating_c: f64, cooling_c: f64) -> ZoneActuation {
        ZoneActuation {
            heating_setpoint_c: heating_c,
            cooling_setpoint_c: cooling_c,
            ..Default::default()
        }
    }

    #[test]
    fn poison_set_points_are_refused_and_the_safe_band_is_not() {
        assert_eq!(refusal(&actuation(21.0, 23.0)), None);
        let (low, high) = (
            vavswarm_proto::paper::f_to_c(vavswarm_proto::paper::SAFE_BAND_F.0),
            vavswarm_proto::paper::f_to_c(vavswarm_proto::paper::SAFE_BAND_F.1),
        );
        assert_eq!(refusal(&actuation(low, high)), None, "the band's own edges");
        assert_eq!(
            refusal(&actuation(f64::NAN, 23.0)),
            Some("set points not finite")
        );
        assert_eq!(
            refusal(&actuation(21.0, f64::INFINITY)),
            Some("set points not finite")
        );
        assert_eq!(
            refusal(&actuation(24.0, 23.0)),
            Some("heating set point above cooling")
        );
        assert_eq!(
            refusal(&actuation(1.0, 23.0)),
            Some("set points outside the safe band")
        );
        assert_eq!(
            refusal(&actuation(21.0, 45.0)),
            Some("set points outside the safe band")
        );
    }
}
