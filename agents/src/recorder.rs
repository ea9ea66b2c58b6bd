//! The KPIs of a run, computed from the step records that crossed the bus: HVAC electricity
//! and its split, comfort violations against the comfort and the relaxed band, humidity
//! violations, signal changes, BOPTEST-style thermal discomfort, missed and fallback steps,
//! and the paper's heat-transfer figures, per episode.
//!
//! Temperature and humidity figures count (zone, step) pairs in working hours (the record's
//! `working_hours` flag); energy, signal changes and heat-transfer figures count every step.
//! Shares are percentages; a share with nothing to count is 0.
//!
//! A record whose energy is NaN has no meter behind it (a site without an energy meter): the
//! episode's energy is then unknown, `null` in the summary, never zero.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use vavswarm_proto::paper::{COMFORT_BAND_F, F_PER_K, RELAXED_BAND_F, c_to_f};
use vavswarm_proto::v1::{ComfortPolicy, Mode, StepRecord};

use crate::intake::{DropCounts, DropReason, check_header};
use crate::kpi::{SpreadFigures, ZoneSpread};

/// Joules in a megajoule.
const J_PER_MJ: f64 = 1e6;
/// Joules in a kilowatt-hour.
const J_PER_KWH: f64 = 3.6e6;
/// °F differences to kelvin differences.
const F_TO_K: f64 = 1.0 / F_PER_K;
/// A set point change smaller than this (°C) is float noise, not a change.
const SETPOINT_CHANGE_C: f64 = 1e-6;
/// A temperature this close to a band edge (°F) is inside: °C → °F round trips lose bits.
const BAND_TOLERANCE_F: f64 = 1e-9;

/// What the KPIs are measured against.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KpiConfig {
    /// The comfort band (heating, cooling), °F: the paper's 71–74 °F.
    pub comfort_band_f: (f64, f64),
    /// A wider band for a second violation figure, °F.
    pub relaxed_band_f: (f64, f64),
    /// Acceptable relative humidity, %.
    pub humidity_band_pct: (f64, f64),
    /// Conditioned floor area, m² (kWh/m² is left out when not positive).
    pub floor_area_m2: f64,
    /// Zone names in zone order; when given, records must have exactly these zones.
    pub zone_names: Vec<String>,
}

impl Default for KpiConfig {
    fn default() -> Self {
        KpiConfig {
            comfort_band_f: COMFORT_BAND_F,
            relaxed_band_f: RELAXED_BAND_F,
            humidity_band_pct: (20.0, 80.0),
            floor_area_m2: 0.0,
            zone_names: Vec::new(),
        }
    }
}

impl KpiConfig {
    /// The default bands for a building of `floor_area_m2` with these zones.
    pub fn new(floor_area_m2: f64, zone_names: Vec<String>) -> Self {
        KpiConfig {
            floor_area_m2,
            zone_names,
            ..KpiConfig::default()
        }
    }
}

/// The KPIs of a run, per episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KpiSummary {
    pub run_id: String,
    pub zone_names: Vec<String>,
    /// Records not used: foreign run, duplicate step, invalid (no header or calendar,
    /// non-finite or negative energy, wrong zone count), undecodable.
    pub dropped: DropCounts,
    pub episodes: Vec<EpisodeKpis>,
}

/// The KPIs of one episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeKpis {
    pub episode: u32,
    /// Records used.
    pub steps: u64,
    /// Records in working hours.
    pub working_steps: u64,
    /// Simulated hours covered (sum of step lengths).
    #[serde(deserialize_with = "crate::nan::f64")]
    pub hours: f64,
    pub energy: EnergyKpis,
    /// Violations of the comfort band.
    pub comfort: BandKpis,
    /// Violations of the relaxed band.
    pub relaxed: BandKpis,
    /// Share of working-hour (zone, step) pairs outside the humidity band, %.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub humidity_violation_pct: f64,
    /// The same per zone, %.
    #[serde(deserialize_with = "crate::nan::vec")]
    pub zone_humidity_violation_pct: Vec<f64>,
    /// Comfort-policy flips (ON ↔ OFF between consecutive records of a zone) over all zones.
    /// A step without a policy (explicit set points, schedule fallback) is no policy: a flip
    /// needs ON/OFF at both steps, so ON → set points → OFF counts none.
    pub signal_changes: u64,
    /// The same per zone.
    pub zone_signal_changes: Vec<u64>,
    /// Set point changes between consecutive records, over all zones (counts every kind of
    /// controller, explicit set points included).
    pub setpoint_changes: u64,
    /// Thermal discomfort per zone, K·h: the integral over working hours of the distance
    /// outside the comfort band.
    #[serde(deserialize_with = "crate::nan::vec")]
    pub zone_discomfort_kh: Vec<f64>,
    /// The mean of `zone_discomfort_kh` over zones, K·h.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub discomfort_kh: f64,
    /// (zone, step) pairs whose actuation did not arrive in time.
    pub missed_zone_steps: u64,
    /// (zone, step) pairs the zone agent ran on the schedule (mode FALLBACK).
    pub fallback_zone_steps: u64,
    /// (zone, step) pairs with a non-finite temperature or humidity (left out of those
    /// figures).
    pub invalid_zone_steps: u64,
    /// Zone means, ΔT and σ²T over every step (°F).
    pub heat_transfer: SpreadFigures,
}

/// HVAC electricity of an episode; `None` (null) where a record did not know it (NaN: no
/// meter), never a zero.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnergyKpis {
    pub hvac_mj: Option<f64>,
    pub heating_mj: Option<f64>,
    pub cooling_mj: Option<f64>,
    pub fan_mj: Option<f64>,
    /// HVAC electricity per floor area, kWh/m² (`None` without a floor area).
    pub hvac_kwh_per_m2: Option<f64>,
}

/// Violations of one temperature band.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BandKpis {
    /// The band (heating, cooling), °F.
    #[serde(deserialize_with = "crate::nan::pair")]
    pub band_f: (f64, f64),
    /// Share of working-hour (zone, step) pairs outside the band, %.
    #[serde(deserialize_with = "crate::nan::f64")]
    pub violation_pct: f64,
    /// The same per zone, %.
    #[serde(deserialize_with = "crate::nan::vec")]
    pub zone_violation_pct: Vec<f64>,
    /// Mean distance of the violating pairs from the band, °F (0 without violations).
    #[serde(deserialize_with = "crate::nan::f64")]
    pub mean_offset_f: f64,
}

/// The saving of a run against a baseline, % of the baseline (NaN when the baseline is not
/// a positive finite number or the run's figure is not finite).
pub fn saving_pct(run_mj: f64, baseline_mj: f64) -> f64 {
    if run_mj.is_finite() && baseline_mj.is_finite() && baseline_mj > 0.0 {
        (baseline_mj - run_mj) / baseline_mj * 100.0
    } else {
        f64::NAN
    }
}

/// A sum of joules in MJ, `None` when a NaN (an unknown step's energy) went into it.
fn known_mj(sum_j: f64) -> Option<f64> {
    sum_j.is_finite().then_some(sum_j / J_PER_MJ)
}

/// Distance (°F) of `t_f` outside `band`, 0 inside.
fn offset_f(t_f: f64, band: (f64, f64)) -> f64 {
    if t_f < band.0 - BAND_TOLERANCE_F {
        band.0 - t_f
    } else if t_f > band.1 + BAND_TOLERANCE_F {
        t_f - band.1
    } else {
        0.0
    }
}

/// Share in %, 0 of nothing.
fn pct(part: u64, whole: u64) -> f64 {
    if whole == 0 {
        0.0
    } else {
        part as f64 / whole as f64 * 100.0
    }
}

/// Violations of one band by one zone.
#[derive(Debug, Clone, Copy, Default)]
struct BandCount {
    violations: u64,
    offset_sum_f: f64,
}

impl BandCount {
    fn add(&mut self, offset_f: f64) {
        if offset_f > 0.0 {
            self.violations += 1;
            self.offset_sum_f += offset_f;
        }
    }
}

/// One zone's working-hour sums.
#[derive(Debug, Clone, Copy, Default)]
struct ZoneSums {
    temperature_pairs: u64,
    comfort: BandCount,
    relaxed: BandCount,
    humidity_pairs: u64,
    humidity_violations: u64,
    discomfort_kh: f64,
}

/// What a zone's actuation was at one step, for signal and set point changes.
#[derive(Debug, Clone, Copy)]
struct Applied {
    policy: ComfortPolicy,
    heating_c: f64,
    cooling_c: f64,
}

/// One episode's sums.
#[derive(Debug, Clone, Default)]
struct EpisodeSums {
    zone_count: usize,
    working_steps: u64,
    hours: f64,
    hvac_j: f64,
    heating_j: f64,
    cooling_j: f64,
    fan_j: f64,
    zones: Vec<ZoneSums>,
    missed: u64,
    fallback: u64,
    invalid_pairs: u64,
    spread: ZoneSpread,
    /// Each step's actuations; also tells duplicates, and orders records that arrived out
    /// of order.
    applied: BTreeMap<u64, Vec<Applied>>,
}

/// Accumulates the KPIs of a run from its step records.
#[derive(Debug, Clone)]
pub struct Kpis {
    run_id: String,
    config: KpiConfig,
    episodes: BTreeMap<u32, EpisodeSums>,
    dropped: DropCounts,
}

impl Kpis {
    /// An empty accumulator for run `run_id`.
    pub fn new(run_id: impl Into<String>, config: KpiConfig) -> Self {
        Kpis {
            run_id: run_id.into(),
            config,
            episodes: BTreeMap::new(),
            dropped: DropCounts::default(),
        }
    }

    /// Records used so far, over all episodes.
    pub fn steps(&self) -> u64 {
        self.episodes.values().map(|e| e.applied.len() as u64).sum()
    }

    /// Counts a record whose bytes did not decode.
    pub fn count_undecodable(&mut self) {
        self.dropped.add(DropReason::Undecodable, 1);
    }

    /// Adds one step record; returns whether it was used (else it is counted as dropped).
    pub fn add(&mut self, record: &StepRecord) -> bool {
        match self.try_add(record) {
            Ok(()) => true,
            Err(reason) => {
                self.dropped.add(reason, 1);
                false
            }
        }
    }

    fn try_add(&mut self, record: &StepRecord) -> Result<(), DropReason> {
        let header = check_header(record.header.as_ref(), &self.run_id, None)?;
        let time = record.time.ok_or(DropReason::Invalid)?;
        let energies = [
            record.hvac_energy_j,
            record.heating_energy_j,
            record.cooling_energy_j,
            record.fan_energy_j,
        ];
        // NaN is "not known" (no meter); anything else must be a real, non-negative figure.
        let usable = time.step_hours.is_finite()
            && time.step_hours >= 0.0
            && energies
                .iter()
                .all(|e| e.is_nan() || (e.is_finite() && *e >= 0.0))
            && !record.zones.is_empty();
        if !usable {
            return Err(DropReason::Invalid);
        }
        let zone_count = record.zones.len();
        if !self.config.zone_names.is_empty() && zone_count != self.config.zone_names.len() {
            return Err(DropReason::Invalid);
        }
        let sums = self.episodes.entry(header.episode).or_default();
        if sums.zone_count == 0 {
            sums.zone_count = zone_count;
            sums.zones = vec![ZoneSums::default(); zone_count];
        } else if sums.zone_count != zone_count {
            return Err(DropReason::Invalid);
        }
        if sums.applied.contains_key(&header.step) {
            return Err(DropReason::Duplicate);
        }

        // Every step: energy, heat transfer, what was applied, missed and fallback.
        sums.hours += time.step_hours;
        sums.hvac_j += record.hvac_energy_j;
        sums.heating_j += record.heating_energy_j;
        sums.cooling_j += record.cooling_energy_j;
        sums.fan_j += record.fan_energy_j;
        let temperatures_c: Vec<f64> = record.zones.iter().map(|z| z.temperature_c).collect();
        sums.spread.add(&temperatures_c);
        let applied = record
            .zones
            .iter()
            .map(|z| Applied {
                policy: z.policy(),
                heating_c: z.heating_setpoint_c,
                cooling_c: z.cooling_setpoint_c,
            })
            .collect();
        sums.applied.insert(header.step, applied);
        for z in &record.zones {
            sums.missed += u64::from(z.missed);
            sums.fallback += u64::from(z.mode() == Mode::Fallback);
            let finite = z.temperature_c.is_finite() && z.rh_pct.is_finite();
            sums.invalid_pairs += u64::from(!finite);
        }
        if !record.working_hours {
            return Ok(());
        }

        // Working hours: comfort, humidity, discomfort.
        sums.working_steps += 1;
        let config = &self.config;
        for (zone, z) in sums.zones.iter_mut().zip(&record.zones) {
            if z.temperature_c.is_finite() {
                let t_f = c_to_f(z.temperature_c);
                let comfort_offset_f = offset_f(t_f, config.comfort_band_f);
                zone.temperature_pairs += 1;
                zone.comfort.add(comfort_offset_f);
                zone.relaxed.add(offset_f(t_f, config.relaxed_band_f));
                zone.discomfort_kh += comfort_offset_f * F_TO_K * time.step_hours;
            }
            if z.rh_pct.is_finite() {
                let (lo, hi) = config.humidity_band_pct;
                zone.humidity_pairs += 1;
                zone.humidity_violations += u64::from(z.rh_pct < lo || z.rh_pct > hi);
            }
        }
        Ok(())
    }

    /// The KPIs so far.
    pub fn summary(&self) -> KpiSummary {
        let zone_count = self
            .episodes
            .values()
            .map(|e| e.zone_count)
            .max()
            .unwrap_or(0);
        let zone_names = if self.config.zone_names.is_empty() {
            (0..zone_count).map(|i| format!("zone-{i}")).collect()
        } else {
            self.config.zone_names.clone()
        };
        KpiSummary {
            run_id: self.run_id.clone(),
            zone_names,
            dropped: self.dropped,
            episodes: self
                .episodes
                .iter()
                .map(|(&episode, sums)| self.episode_kpis(episode, sums))
                .collect(),
        }
    }

    fn episode_kpis(&self, episode: u32, sums: &EpisodeSums) -> EpisodeKpis {
        let zones = &sums.zones;
        let band = |band_f: (f64, f64), pick: fn(&ZoneSums) -> BandCount| {
            let violations: u64 = zones.iter().map(|z| pick(z).violations).sum();
            let offset_sum_f: f64 = zones.iter().map(|z| pick(z).offset_sum_f).sum();
            let pairs: u64 = zones.iter().map(|z| z.temperature_pairs).sum();
            BandKpis {
                band_f,
                violation_pct: pct(violations, pairs),
                zone_violation_pct: zones
                    .iter()
                    .map(|z| pct(pick(z).violations, z.temperature_pairs))
                    .collect(),
                mean_offset_f: if violations == 0 {
                    0.0
                } else {
                    offset_sum_f / violations as f64
                },
            }
        };
        let (zone_signal_changes, setpoint_changes) = changes(sums);
        let zone_discomfort_kh: Vec<f64> = zones.iter().map(|z| z.discomfort_kh).collect();
        let area_m2 = self.config.floor_area_m2;
        EpisodeKpis {
            episode,
            steps: sums.applied.len() as u64,
            working_steps: sums.working_steps,
            hours: sums.hours,
            energy: EnergyKpis {
                hvac_mj: known_mj(sums.hvac_j),
                heating_mj: known_mj(sums.heating_j),
                cooling_mj: known_mj(sums.cooling_j),
                fan_mj: known_mj(sums.fan_j),
                hvac_kwh_per_m2: (area_m2.is_finite() && area_m2 > 0.0 && sums.hvac_j.is_finite())
                    .then(|| sums.hvac_j / J_PER_KWH / area_m2),
            },
            comfort: band(self.config.comfort_band_f, |z| z.comfort),
            relaxed: band(self.config.relaxed_band_f, |z| z.relaxed),
            humidity_violation_pct: pct(
                zones.iter().map(|z| z.humidity_violations).sum(),
                zones.iter().map(|z| z.humidity_pairs).sum(),
            ),
            zone_humidity_violation_pct: zones
                .iter()
                .map(|z| pct(z.humidity_violations, z.humidity_pairs))
                .collect(),
            signal_changes: zone_signal_changes.iter().sum(),
            zone_signal_changes,
            setpoint_changes,
            discomfort_kh: if zones.is_empty() {
                0.0
            } else {
                zone_discomfort_kh.iter().sum::<f64>() / zones.len() as f64
            },
            zone_discomfort_kh,
            missed_zone_steps: sums.missed,
            fallback_zone_steps: sums.fallback,
            invalid_zone_steps: sums.invalid_pairs,
            heat_transfer: sums.spread.figures(),
        }
    }
}

/// Policy flips per zone and set point changes over all zones, between consecutive records
/// (by step; a missing record is skipped over, not counted as a change).
fn changes(sums: &EpisodeSums) -> (Vec<u64>, u64) {
    let mut flips = vec![0u64; sums.zone_count];
    let mut setpoint_changes = 0u64;
    let steps: Vec<&Vec<Applied>> = sums.applied.values().collect();
    for pair in steps.windows(2) {
        for (zone, (before, after)) in pair[0].iter().zip(pair[1].iter()).enumerate() {
            let both_policies = [before.policy, after.policy]
                .iter()
                .all(|p| matches!(p, ComfortPolicy::On | ComfortPolicy::Off));
            if both_policies
                && before.policy != after.policy
                && let Some(n) = flips.get_mut(zone)
            {
                *n += 1;
            }
            let moved = (after.heating_c - before.heating_c).abs() > SETPOINT_CHANGE_C
                || (after.cooling_c - before.cooling_c).abs() > SETPOINT_CHANGE_C;
            setpoint_changes += u64::from(moved);
        }
    }
    (flips, setpoint_changes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vavswarm_proto::paper::f_to_c;
    use vavswarm_proto::v1::{Header, SimTime, ZoneStep};

    const RUN: &str = "run-1";
    const STEP_HOURS: f64 = 0.5;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    /// A zone at `t_f` °F and `rh` %, under `policy` (or explicit 68/77 °F set points).
    fn zone(t_f: f64, rh: f64, policy: Option<ComfortPolicy>) -> ZoneStep {
        let (h_f, c_f) = match policy {
            Some(ComfortPolicy::On) => (71.0, 74.0),
            Some(_) => (60.0, 90.0),
            None => (68.0, 77.0),
        };
        ZoneStep {
            temperature_c: f_to_c(t_f),
            rh_pct: rh,
            heating_setpoint_c: f_to_c(h_f),
            cooling_setpoint_c: f_to_c(c_f),
            policy: policy.unwrap_or(ComfortPolicy::Unspecified).into(),
            mode: Mode::Commanded.into(),
            missed: false,
            dropped: 0,
            offline: false,
        }
    }

    fn record(episode: u32, step: u64, working: bool, zones: Vec<ZoneStep>) -> StepRecord {
        let hvac_j = (step + 1) as f64 * 1e6;
        StepRecord {
            header: Some(Header {
                run_id: RUN.into(),
                episode,
                step,
                sim_hours: step as f64 * STEP_HOURS,
            }),
            time: Some(SimTime {
                step_hours: STEP_HOURS,
                ..Default::default()
            }),
            working_hours: working,
            hvac_energy_j: hvac_j,
            heating_energy_j: 0.4 * hvac_j,
            cooling_energy_j: 0.4 * hvac_j,
            fan_energy_j: 0.2 * hvac_j,
            zones,
            ..Default::default()
        }
    }

    /// Four steps of two zones; steps 0–2 in working hours.
    ///
    /// | step | zone 0 °F, RH, policy | zone 1 °F, RH, policy |
    /// |---|---|---|
    /// | 0 | 72, 50, ON  | 73, 15, ON |
    /// | 1 | 75, 85, OFF | 73, 50, set points |
    /// | 2 | 70, 50, ON  | 78, 50, OFF (missed) |
    /// | 3 | 60, 10, ON (fallback) | 73, 50, OFF — not working hours |
    fn episode() -> Vec<StepRecord> {
        use ComfortPolicy::{Off, On};
        let mut missed = zone(78.0, 50.0, Some(Off));
        missed.missed = true;
        let mut fallback = zone(60.0, 10.0, Some(On));
        fallback.mode = Mode::Fallback.into();
        vec![
            record(
                0,
                0,
                true,
                vec![zone(72.0, 50.0, Some(On)), zone(73.0, 15.0, Some(On))],
            ),
            record(
                0,
                1,
                true,
                vec![zone(75.0, 85.0, Some(Off)), zone(73.0, 50.0, None)],
            ),
            record(0, 2, true, vec![zone(70.0, 50.0, Some(On)), missed]),
            record(0, 3, false, vec![fallback, zone(73.0, 50.0, Some(Off))]),
        ]
    }

    #[test]
    fn a_hand_made_episode_gives_the_known_kpis() {
        let names = vec!["west".to_string(), "south".to_string()];
        let mut kpis = Kpis::new(RUN, KpiConfig::new(100.0, names.clone()));
        let records = episode();
        // Out of order on purpose: the record of step 3 first.
        assert!(kpis.add(&records[3]));
        for r in &records[..3] {
            assert!(kpis.add(r));
        }
        assert_eq!(kpis.steps(), 4);
        let s = kpis.summary();
        assert_eq!(s.zone_names, names);
        assert_eq!(s.dropped.total(), 0);
        let e = &s.episodes[0];
        assert_eq!((e.episode, e.steps, e.working_steps), (0, 4, 3));
        assert!(close(e.hours, 2.0));

        // Energy: 1 + 2 + 3 + 4 MJ, split 40/40/20; 10 MJ = 2.778 kWh over 100 m².
        let mj = |v: Option<f64>| v.expect("energy known");
        assert!(close(mj(e.energy.hvac_mj), 10.0));
        assert!(close(mj(e.energy.heating_mj), 4.0) && close(mj(e.energy.fan_mj), 2.0));
        assert!(close(e.energy.hvac_kwh_per_m2.unwrap(), 10.0 / 3.6 / 100.0));

        // Comfort 71–74 °F: zone 0 out at steps 1 (+1) and 2 (−1), zone 1 at step 2 (+4).
        assert!(close(e.comfort.violation_pct, 50.0));
        assert!(close(e.comfort.zone_violation_pct[0], 200.0 / 3.0));
        assert!(close(e.comfort.zone_violation_pct[1], 100.0 / 3.0));
        assert!(close(e.comfort.mean_offset_f, 2.0));
        // Relaxed 68–77 °F: only zone 1 at step 2 (+1).
        assert!(close(e.relaxed.violation_pct, 100.0 / 6.0));
        assert_eq!(e.relaxed.zone_violation_pct[0], 0.0);
        assert!(close(e.relaxed.mean_offset_f, 1.0));

        // Humidity 20–80 %: zone 0 at step 1, zone 1 at step 0 (step 3 is after hours).
        assert!(close(e.humidity_violation_pct, 100.0 / 3.0));
        assert!(close(e.zone_humidity_violation_pct[1], 100.0 / 3.0));

        // Flips: zone 0 ON→OFF→ON→ON = 2; zone 1 ON→(set points)→OFF→OFF = 0.
        assert_eq!(e.zone_signal_changes, vec![2, 0]);
        assert_eq!(e.signal_changes, 2);
        assert_eq!(e.setpoint_changes, 4);

        // Discomfort: zone 0 (1 + 1) °F × 0.5 h = 1/1.8 K·h; zone 1 4 °F × 0.5 h = 2/1.8.
        assert!(close(e.zone_discomfort_kh[0], 1.0 / 1.8));
        assert!(close(e.zone_discomfort_kh[1], 2.0 / 1.8));
        assert!(close(e.discomfort_kh, 1.5 / 1.8));

        assert_eq!((e.missed_zone_steps, e.fallback_zone_steps), (1, 1));
        assert_eq!(e.invalid_zone_steps, 0);
        // ΔT over all four steps: spreads 1, 2, 8 and 13 °F.
        assert_eq!(e.heat_transfer.steps, 4);
        assert!((e.heat_transfer.delta_t_f - 6.0).abs() < 1e-9);
        assert!((e.heat_transfer.zone_mean_f[1] - 74.25).abs() < 1e-9);
    }

    #[test]
    fn foreign_duplicate_and_invalid_records_are_counted_not_used() {
        let mut kpis = Kpis::new(RUN, KpiConfig::default());
        let records = episode();
        for r in &records {
            assert!(kpis.add(r));
        }
        assert!(!kpis.add(&records[1]), "duplicate");
        let mut foreign = records[0].clone();
        foreign.header.as_mut().unwrap().run_id = "other".into();
        assert!(!kpis.add(&foreign));
        let no_time = StepRecord {
            time: None,
            ..record(0, 9, true, records[0].zones.clone())
        };
        assert!(!kpis.add(&no_time));
        let negative_energy = StepRecord {
            hvac_energy_j: -1.0,
            ..record(0, 10, true, records[0].zones.clone())
        };
        assert!(!kpis.add(&negative_energy));
        let three_zones = record(0, 11, true, vec![zone(72.0, 50.0, None); 3]);
        assert!(!kpis.add(&three_zones));
        assert!(!kpis.add(&StepRecord::default()), "no header");
        kpis.count_undecodable();

        let s = kpis.summary();
        let d = s.dropped;
        assert_eq!(
            (d.duplicate, d.foreign_run, d.invalid, d.undecodable),
            (1, 1, 4, 1)
        );
        assert_eq!(s.zone_names, vec!["zone-0", "zone-1"]);
        let e = &s.episodes[0];
        assert_eq!(e.steps, 4);
        assert!(
            close(e.energy.hvac_mj.unwrap(), 10.0),
            "nothing dropped was summed"
        );
        assert_eq!(e.energy.hvac_kwh_per_m2, None, "no floor area");
    }

    #[test]
    fn a_step_without_a_meter_makes_the_energy_unknown_not_zero() {
        let mut kpis = Kpis::new(RUN, KpiConfig::new(100.0, Vec::new()));
        let records = episode();
        for r in &records {
            let unmetered = StepRecord {
                hvac_energy_j: f64::NAN,
                heating_energy_j: f64::NAN,
                cooling_energy_j: f64::NAN,
                fan_energy_j: f64::NAN,
                ..r.clone()
            };
            assert!(
                kpis.add(&unmetered),
                "an unknown energy is no reason to drop"
            );
        }
        let s = kpis.summary();
        let e = &s.episodes[0];
        assert_eq!(e.steps, 4);
        assert_eq!(e.energy.hvac_mj, None);
        assert_eq!(e.energy.hvac_kwh_per_m2, None);
        let json = serde_json::to_value(&e.energy).unwrap();
        assert!(json["hvac_mj"].is_null(), "{json}");
        // The comfort figures do not need the meter.
        assert!(close(e.comfort.violation_pct, 50.0));
        let infinite = StepRecord {
            hvac_energy_j: f64::INFINITY,
            ..record(0, 12, true, records[0].zones.clone())
        };
        assert!(!kpis.add(&infinite));
    }

    #[test]
    fn episodes_are_kept_apart_and_nan_readings_left_out() {
        let mut kpis = Kpis::new(RUN, KpiConfig::default());
        for r in &episode() {
            kpis.add(r);
        }
        let nan = vec![zone(f64::NAN, 50.0, None), zone(80.0, f64::NAN, None)];
        assert!(kpis.add(&record(1, 0, true, nan)));
        let s = kpis.summary();
        assert_eq!(s.episodes.len(), 2);
        let e = &s.episodes[1];
        assert_eq!((e.episode, e.steps, e.invalid_zone_steps), (1, 1, 2));
        // Only zone 1's temperature counts: 80 °F is 6 °F above the band for 0.5 h.
        assert_eq!(e.comfort.zone_violation_pct, vec![0.0, 100.0]);
        assert!(close(e.zone_discomfort_kh[1], 3.0 / 1.8));
        assert_eq!(e.humidity_violation_pct, 0.0);
        assert_eq!(
            e.heat_transfer.steps, 0,
            "a step with a NaN zone has no spread"
        );
        assert!(serde_json::to_string(&s).is_ok());
    }

    #[test]
    fn savings_are_a_share_of_the_baseline() {
        assert!(close(saving_pct(63.0, 100.0), 37.0));
        assert!(close(saving_pct(110.0, 100.0), -10.0));
        assert!(saving_pct(1.0, 0.0).is_nan());
        assert!(saving_pct(f64::NAN, 100.0).is_nan());
    }
}
