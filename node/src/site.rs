//! The site node: the plant's stand-in when the zones are field devices
//! (`zones.source = "gateway"`). It paces the steps by a clock — local wall-clock time, or the
//! site device's clock point (an emulator's, or a building's) —, publishes each step's site
//! observation (the calendar, the outdoor conditions from the site device or else the weather
//! file's current hour, the energy meter's last step), makes each zone's sensors from what its
//! gateway last read, and gathers the zones' actuations into the step's record, exactly as the
//! plant does: it is the plant node's own logic ([`PlantNode`]) driven by a clock instead of
//! EnergyPlus. The gateways themselves write the set points to the devices.
//!
//! A zone whose device is offline sits the step out: no sensors, so no state for the
//! controller and no actuation; the record marks it offline with its set points held.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::mpsc::{Receiver, TryRecvError};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use jiff::civil::DateTime;
use jiff::tz::TimeZone;
use vavswarm_gateway::device::AnyDevice;
use vavswarm_gateway::gateway::{Gateway, GatewayConfig};
use vavswarm_gateway::points::{DeviceKind, Role as PointRole};
use vavswarm_plant::energyplus::{
    Decision, Observation, SimTime, Site, StepEnergy, StepHandler, ZoneInfo, ZoneReading,
};
use vavswarm_plant::model::{RUN_YEAR, Weather};
use vavswarm_proto::Topic;
use vavswarm_proto::v1::{OutdoorSource, ZoneReading as WireReading};

use crate::bus::Incoming;
use crate::plant::PlantNode;
use vavswarm_swarm::Role;
use vavswarm_swarm::{ClockSource, SiteNodeConfig, SiteSection, Weekday};

/// How often the site device is polled while a step waits to begin.
const SITE_POLL: Duration = Duration::from_millis(20);

/// The calendar the controllers see: the building's work days and holidays.
#[derive(Debug, Clone)]
pub(crate) struct Calendar {
    work_days: Vec<u32>,
    holidays: Vec<(i16, i8, i8)>,
    step_hours: f64,
}

impl Calendar {
    /// The site's calendar, at `steps_per_hour`.
    pub(crate) fn of(site: &SiteSection, steps_per_hour: u32) -> Result<Calendar> {
        Ok(Calendar {
            work_days: site.work_days.iter().map(|d| d.wire()).collect(),
            holidays: site.holiday_dates()?,
            step_hours: 1.0 / f64::from(steps_per_hour),
        })
    }

    /// The step calendar of a local date and time. A day that is not a work day (nor a
    /// weekend, which the controllers know as such) is marked a holiday.
    pub(crate) fn at(&self, t: DateTime) -> SimTime {
        let weekday = match t.weekday() {
            jiff::civil::Weekday::Monday => Weekday::Mon,
            jiff::civil::Weekday::Tuesday => Weekday::Tue,
            jiff::civil::Weekday::Wednesday => Weekday::Wed,
            jiff::civil::Weekday::Thursday => Weekday::Thu,
            jiff::civil::Weekday::Friday => Weekday::Fri,
            jiff::civil::Weekday::Saturday => Weekday::Sat,
            jiff::civil::Weekday::Sunday => Weekday::Sun,
        }
        .wire();
        let weekend = weekday == 1 || weekday == 7;
        let holiday = self.holidays.contains(&(t.year(), t.month(), t.day()))
            || (!weekend && !self.work_days.contains(&weekday));
        let hour = f64::from(t.hour())
            + f64::from(t.minute()) / 60.0
            + f64::from(t.second()) / 3600.0
            + f64::from(t.subsec_nanosecond()) / 3.6e12;
        SimTime {
            month: t.month() as u8,
            day: t.day() as u8,
            day_of_week: weekday as u8,
            holiday,
            day_of_year: t.day_of_year() as u16,
            hour_of_day: hour,
            step_hours: self.step_hours,
        }
    }

    /// The date and time `hours` after 1 January 00:00 of the simulation's year (a device
    /// clock's reading).
    pub(crate) fn sim_datetime(hours: f64) -> Result<DateTime> {
        let start = DateTime::new(RUN_YEAR as i16, 1, 1, 0, 0, 0, 0)?;
        let seconds = (hours * 3600.0).round() as i64;
        Ok(start.checked_add(jiff::SignedDuration::from_secs(seconds))?)
    }
}

/// The weather file's hours: outdoor conditions where the site device has none.
#[derive(Debug, Default)]
pub(crate) struct WeatherHours {
    /// (month, day, hour 0-23) -> (dry-bulb °C, RH %).
    hours: BTreeMap<(u8, u8, u8), (f64, f64)>,
}

/// One data row of an EPW file (the columns the site needs; the rest are ignored).
#[derive(Debug, serde::Deserialize)]
struct EpwRow(
    serde::de::IgnoredAny,
    u8,
    u8,
    u8,
    serde::de::IgnoredAny,
    serde::de::IgnoredAny,
    f64,
    serde::de::IgnoredAny,
    f64,
);

impl WeatherHours {
    /// Reads the EPW of `location` (decompressed into `dir` if it is a shipped one).
    pub(crate) fn load(location: &str, dir: &Path) -> Result<WeatherHours> {
        let weather = Weather::resolve(location)?;
        let path = weather.write_epw(dir)?;
        let file = std::fs::File::open(&path)
            .with_context(|| format!("cannot read the weather file {}", path.display()))?;
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .from_reader(file);
        let mut hours = BTreeMap::new();
        for (line, record) in reader.records().enumerate() {
            // Eight header lines (LOCATION ... DATA PERIODS), then one row per hour.
            if line < 8 {
                continue;
            }
            let record =
                record.with_context(|| format!("{}: line {}", path.display(), line + 1))?;
            let row: EpwRow = record
                .deserialize(None)
                .with_context(|| format!("{}: line {}", path.display(), line + 1))?;
            let EpwRow(_, month, day, hour, _, _, drybulb, _, rh) = row;
            // EPW hour 1 is 00:00-01:00.
            hours.insert((month, day, hour.saturating_sub(1)), (drybulb, rh));
        }
        if hours.is_empty() {
            bail!("{} holds no hourly weather", path.display());
        }
        Ok(WeatherHours { hours })
    }

    /// The conditions of the hour `t` falls in (29 February: the 28th's).
    pub(crate) fn at(&self, t: &SimTime) -> Option<(f64, f64)> {
        let hour = t.hour_of_day.floor().clamp(0.0, 23.0) as u8;
        let day = if t.month == 2 && t.day == 29 {
            28
        } else {
            t.day
        };
        self.hours.get(&(t.month, day, hour)).copied()
    }
}

/// Where the steps' times come from.
enum Clock {
    /// Step k begins `k × period` after `started`, at local time `origin + k × step`.
    Wall {
        started: Instant,
        origin: jiff::Zoned,
        period: Duration,
        step: jiff::SignedDuration,
    },
    /// Step k begins when the device's clock reads `begin_h + k × step_h`; the episode ends
    /// at `end_h`.
    Device {
        begin_h: f64,
        end_h: f64,
        step_h: f64,
    },
}

/// The latest reading of each zone's gateway, and when it arrived.
struct Readings {
    latest: Vec<Option<(WireReading, Instant)>>,
    rx: Receiver<Incoming>,
}

impl Readings {
    fn drain(&mut self) {
        loop {
            match self.rx.try_recv() {
                Ok(Incoming::Reading(zone, r)) if r.zone == zone => {
                    if let Some(slot) = self.latest.get_mut(zone as usize) {
                        *slot = Some((r, Instant::now()));
                    }
                }
                Ok(_) => {}
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => return,
            }
        }
    }

    /// Waits (up to `settle`) until every zone whose gateway is online has sent a reading
    /// taken after `since`; then the zones' readings, NaN for a zone that is offline or whose
    /// last reading is older than `stale`.
    fn for_step(&mut self, since: Instant, settle: Duration, stale: Duration) -> Vec<ZoneReading> {
        let deadline = since + settle;
        loop {
            self.drain();
            let waiting = self.latest.iter().any(|r| match r {
                Some((r, at)) => r.online && *at < since,
                None => false,
            });
            if !waiting || Instant::now() >= deadline {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        let unknown = ZoneReading {
            temperature_c: f64::NAN,
            rh_pct: f64::NAN,
            heating_setpoint_c: f64::NAN,
            cooling_setpoint_c: f64::NAN,
        };
        self.latest
            .iter()
            .map(|r| match r {
                Some((r, at)) if r.online && at.elapsed() <= stale => ZoneReading {
                    temperature_c: r.temperature_c,
                    rh_pct: r.rh_pct,
                    heating_setpoint_c: r.heating_setpoint_c,
                    cooling_setpoint_c: r.cooling_setpoint_c,
                },
                _ => unknown,
            })
            .collect()
    }
}

/// What the site node reports at the end (`site.json`, beside `plant.json`).
#[derive(Debug, Default, serde::Serialize)]
struct SiteReport {
    clock: String,
    steps: u64,
    /// Steps whose clock reading skipped one or more steps (their time is in the next record).
    skipped_steps: u64,
    /// Zone-steps a zone sat out because its device was offline (or its readings stale).
    offline_zone_steps: u64,
    /// Steps whose outdoor conditions came from the site device, and from the weather file.
    outdoor_from_device: u64,
    outdoor_from_weather_file: u64,
    /// Steps whose energy was unknown (no meter, or it did not answer).
    energy_unknown_steps: u64,
    /// The site device's gateway counters, if there is one.
    device: Option<vavswarm_gateway::gateway::GatewayCounters>,
    /// Device clock readings refused (a jump back or forward), and jumps taken because they
    /// lasted.
    clock_readings_refused: u64,
    clock_jumps_taken: u64,
}

/// The site node's own state beside the plant logic.
struct SiteDriver {
    gateway: Option<Gateway<AnyDevice>>,
    rt: tokio::runtime::Runtime,
    clock: Clock,
    calendar: Calendar,
    weather: WeatherHours,
    report: SiteReport,
    /// The meter's reading at the start of the current step, J.
    meter_at_step: Option<f64>,
    /// The meter's first reading, J.
    meter_first: Option<f64>,
    /// The device clock's readings as the episode takes them.
    clock_guard: ClockGuard,
}

/// How far ahead of the last reading a device clock may be read, hours: a step's worth
/// of polls missed, or a daylight-saving change, but not a clock reset.
const MAX_CLOCK_JUMP_H: f64 = 1.5;
/// Readings in a row that a jump must last for the clock to be taken at its new time.
const CLOCK_CONFIRMATIONS: u32 = 3;

/// The site device's clock readings as the episode takes them. A reading behind the last one
/// taken by more than a step, or ahead of it by more than [`MAX_CLOCK_JUMP_H`], is refused
/// and counted, and the step waits: one bad reading neither ends the episode (a jump past the
/// day's end did) nor holds it back. A jump that lasts [`CLOCK_CONFIRMATIONS`] readings in a
/// row is the device's time now: taken, and counted apart.
#[derive(Debug, Clone, Default)]
struct ClockGuard {
    step_h: f64,
    last_h: Option<f64>,
    /// A jump being confirmed: its latest reading and how many in a row.
    jump: Option<(f64, u32)>,
    refused: u64,
    jumps_taken: u64,
}

impl ClockGuard {
    fn new(step_h: f64) -> ClockGuard {
        ClockGuard {
            step_h,
            ..ClockGuard::default()
        }
    }

    fn follows(&self, from: f64, hours: f64) -> bool {
        hours >= from - self.step_h && hours <= from + MAX_CLOCK_JUMP_H
    }

    /// The reading `hours` if the episode takes it.
    fn take(&mut self, hours: f64) -> Option<f64> {
        if !hours.is_finite() {
            self.refused += 1;
            return None;
        }
        let Some(last) = self.last_h else {
            self.last_h = Some(hours);
            return Some(hours);
        };
        if self.follows(last, hours) {
            self.last_h = Some(hours);
            self.jump = None;
            return Some(hours);
        }
        self.refused += 1;
        let count = match self.jump {
            Some((at, n)) if self.follows(at, hours) => n + 1,
            _ => 1,
        };
        if count == 1 {
            tracing::warn!(
                last_h = last,
                read_h = hours,
                "the site device's clock jumped: reading refused, the step waits"
            );
        }
        if count >= CLOCK_CONFIRMATIONS {
            tracing::warn!(
                last_h = last,
                read_h = hours,
                "the site device's clock stays at its new time: taken"
            );
            self.jumps_taken += 1;
            self.last_h = Some(hours);
            self.jump = None;
            return Some(hours);
        }
        self.jump = Some((hours, count));
        None
    }
}

/// What the site device read, as far as it is fresh.
#[derive(Debug, Clone, Copy, Default)]
struct DeviceNow {
    clock_h: Option<f64>,
    meter_j: Option<f64>,
    outdoor_c: Option<f64>,
    outdoor_rh: Option<f64>,
}

impl SiteDriver {
    /// Polls the site device, if there is one.
    fn poll(&mut self) -> DeviceNow {
        let Some(gw) = self.gateway.as_mut() else {
            return DeviceNow::default();
        };
        self.rt.block_on(gw.poll());
        let max_age = gw.config().poll_interval().max(SITE_POLL) * 3;
        DeviceNow {
            clock_h: gw.fresh(PointRole::Clock, max_age),
            meter_j: gw.fresh(PointRole::EnergyMeter, max_age),
            outdoor_c: gw.fresh(PointRole::OutdoorTemperature, max_age),
            outdoor_rh: gw.fresh(PointRole::OutdoorHumidity, max_age),
        }
    }

    /// Waits for step `k` to begin. Returns its calendar, the device's readings at its start
    /// and the steps the device's clock skipped; or, when the episode is over (the device's
    /// clock reached its end, or `stop` says so), `Err` of the device's last readings.
    fn begin(
        &mut self,
        k: u64,
        stop: &mut dyn FnMut() -> bool,
    ) -> Result<std::result::Result<(SimTime, DeviceNow, u64), DeviceNow>> {
        match &self.clock {
            Clock::Wall {
                started,
                origin,
                period,
                step,
            } => {
                let at = *started + period.mul_f64(k as f64);
                let t = origin.checked_add(*step * i32::try_from(k)?)?;
                while Instant::now() < at {
                    if stop() {
                        return Ok(Err(self.poll()));
                    }
                    std::thread::sleep((at - Instant::now()).min(Duration::from_millis(50)));
                }
                let time = self.calendar.at(t.datetime());
                Ok(Ok((time, self.poll(), 0)))
            }
            &Clock::Device {
                begin_h,
                end_h,
                step_h,
            } => loop {
                let now = self.poll();
                if stop() {
                    return Ok(Err(now));
                }
                if let Some(hours) = now.clock_h.and_then(|h| self.clock_guard.take(h)) {
                    if hours >= end_h - 1e-6 {
                        return Ok(Err(now));
                    }
                    let at = ((hours - begin_h) / step_h + 1e-6).floor();
                    if at >= k as f64 {
                        let time = self
                            .calendar
                            .at(Calendar::sim_datetime(begin_h + at * step_h)?);
                        return Ok(Ok((time, now, at as u64 - k)));
                    }
                }
                std::thread::sleep(SITE_POLL);
            },
        }
    }

    /// The energy of the step that just ended, from the meter (NaN when unknown), and the
    /// meter's reading kept for the next.
    fn step_energy(&mut self, meter: Option<f64>) -> StepEnergy {
        let hvac_j = match (self.meter_at_step, meter) {
            (Some(before), Some(now)) if now >= before => now - before,
            _ => f64::NAN,
        };
        self.meter_at_step = meter;
        if hvac_j.is_nan() {
            self.report.energy_unknown_steps += 1;
        }
        StepEnergy {
            hvac_j,
            heating_j: f64::NAN,
            cooling_j: f64::NAN,
            fans_j: f64::NAN,
        }
    }

    /// The step's outdoor conditions: the device's, else the weather file's current hour.
    fn outdoor(&mut self, time: &SimTime, now: &DeviceNow) -> (Site, OutdoorSource) {
        if let (Some(t), Some(rh)) = (now.outdoor_c, now.outdoor_rh) {
            self.report.outdoor_from_device += 1;
            let site = Site {
                outdoor_drybulb_c: t,
                outdoor_rh_pct: rh,
            };
            return (site, OutdoorSource::Device);
        }
        self.report.outdoor_from_weather_file += 1;
        let (t, rh) = self.weather.at(time).unwrap_or((f64::NAN, f64::NAN));
        let site = Site {
            outdoor_drybulb_c: t,
            outdoor_rh_pct: rh,
        };
        (site, OutdoorSource::WeatherFile)
    }
}

/// The clock the swarm file asks for; with the wall clock, the episode starts now.
fn clock_of(config: &SiteNodeConfig) -> Result<Clock> {
    let step_h = 1.0 / f64::from(config.plant.scenario.steps_per_hour);
    Ok(match config.site.clock {
        ClockSource::Wall => {
            let tz = match &config.site.time_zone {
                Some(name) => {
                    TimeZone::get(name).with_context(|| format!("site.time_zone: {name:?}"))?
                }
                None => TimeZone::system(),
            };
            Clock::Wall {
                started: Instant::now(),
                origin: jiff::Timestamp::now().to_zoned(tz),
                period: Duration::from_secs_f64(step_h * 3600.0 / config.site.speed),
                step: jiff::SignedDuration::from_secs_f64(step_h * 3600.0),
            }
        }
        ClockSource::Device => {
            let period = config.plant.scenario.run_period;
            Clock::Device {
                begin_h: f64::from(period.begin.day_of_year() - 1) * 24.0,
                end_h: f64::from(period.end.day_of_year()) * 24.0,
                step_h,
            }
        }
    })
}

/// Runs the site node until the episode ends; writes `plant.json` and `site.json`.
pub(crate) fn run(config: &SiteNodeConfig, run_dir: &Path, link: &super::Link) -> Result<()> {
    let plant = &config.plant;
    let (run_id, mut bus, tx, events) = super::join(&plant.bus, link)?;
    bus.subscribe(&bus.keys.all_zones("actuation"), tx.clone())?;
    bus.subscribe(&bus.keys.key(&Topic::Episode), tx.clone())?;
    bus.subscribe(&bus.keys.key(&Topic::RecordAck), tx.clone())?;
    bus.watch_alive(tx)?;
    let (readings_tx, readings_rx) = std::sync::mpsc::channel();
    bus.subscribe(&bus.keys.all_zones("reading"), readings_tx)?;
    bus.declare_publishers(super::plant::publishes(plant.bus.zones))?;
    bus.declare_alive(&Role::Site.name())?;

    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the site's I/O runtime")?;
    let gateway = match &config.site.device {
        Some(device) => Some(Gateway::new(
            device.config().device(),
            device.point_map(DeviceKind::Site).context("site.device")?,
            GatewayConfig {
                poll_interval_ms: SITE_POLL.as_millis() as u64,
                ..config.gateway
            },
        )),
        None => None,
    };
    let weather = WeatherHours::load(&plant.scenario.location, &run_dir.join("weather"))?;
    let zones = plant.bus.zones as usize;
    let presence = super::wait_for_swarm(&events, plant)?;
    let mut driver = SiteDriver {
        gateway,
        rt,
        clock: clock_of(config)?,
        calendar: Calendar::of(&config.site, plant.scenario.steps_per_hour)?,
        weather,
        report: SiteReport {
            clock: format!("{:?}", config.site.clock).to_lowercase(),
            ..SiteReport::default()
        },
        meter_at_step: None,
        meter_first: None,
        clock_guard: ClockGuard::new(1.0 / f64::from(plant.scenario.steps_per_hour)),
    };
    let planned = plant.planned_steps;
    let start = super::plant::episode_message(
        &run_id,
        vavswarm_proto::v1::episode_control::Kind::Start,
        "started",
        0,
        planned,
    );
    bus.put(&Topic::Episode, &start)?;
    tracing::info!(planned, clock = driver.report.clock, "episode started");

    let (journal, _) = crate::journal::Journal::open_if(false, &run_dir.join("site"))?;
    let mut node = PlantNode::new(
        plant,
        (bus, events, run_id.clone()),
        presence,
        journal,
        Vec::new(),
    );
    let infos: Vec<ZoneInfo> = (0..zones)
        .map(|i| ZoneInfo {
            name: Role::Zone(i as u32).name(),
            floor_area_m2: f64::NAN,
            volume_m3: f64::NAN,
        })
        .collect();
    node.start(&infos);
    let mut readings = Readings {
        latest: vec![None; zones],
        rx: readings_rx,
    };
    let poll = config.gateway.poll_interval();
    let started = Instant::now();
    let mut k = 0u64;
    let mut first = true;
    let mut stopped_early = false;
    let last = loop {
        // Step k's start is the end of step k-1, whose meter reading closes its record.
        let begun = driver.begin(k, &mut || node.stop_requested())?;
        let (time, now, skipped) = match begun {
            Ok((_, now, _)) if planned > 0 && k >= planned => break now,
            Ok(step) => step,
            Err(now) => {
                stopped_early = node.stop_requested();
                break now;
            }
        };
        let began = Instant::now();
        if skipped > 0 {
            tracing::warn!(
                step = k,
                skipped,
                "the site clock skipped steps: their time is in the record before"
            );
            driver.report.skipped_steps += skipped;
            k += skipped;
        }
        // At the first step there is no step before (the wire's "zero at step 0").
        let energy = if std::mem::take(&mut first) {
            driver.meter_first = now.meter_j;
            driver.meter_at_step = now.meter_j;
            StepEnergy::default()
        } else {
            driver.step_energy(now.meter_j)
        };
        let (site, source) = driver.outdoor(&time, &now);
        let zone_readings = readings.for_step(began, poll * 2, poll * 3);
        let offline: Vec<bool> = zone_readings
            .iter()
            .map(|z| z.temperature_c.is_nan())
            .collect();
        driver.report.offline_zone_steps += offline.iter().filter(|o| **o).count() as u64;
        node.sitting_out = offline;
        node.outdoor_source = source;
        let obs = Observation {
            step: k,
            time,
            site,
            zones: zone_readings,
            last_step_energy: energy,
        };
        if let Decision::Stop = node.decide(&obs) {
            stopped_early = true;
            break driver.poll();
        }
        k += 1;
    };
    // The last step's record, with the meter's last reading.
    let energy = driver.step_energy(last.meter_j);
    let record = node.ledger_close(&energy);
    node.record(record, true);
    node.take_error()?;
    driver.report.steps = k;
    driver.report.device = driver.gateway.as_ref().map(|g| *g.counters());
    driver.report.clock_readings_refused = driver.clock_guard.refused;
    driver.report.clock_jumps_taken = driver.clock_guard.jumps_taken;
    let reason = if stopped_early {
        "stopped"
    } else {
        "completed"
    };
    let stop = super::plant::episode_message(
        &run_id,
        vavswarm_proto::v1::episode_control::Kind::Stop,
        reason,
        k,
        node.records(),
    );
    let total_j = match (driver.meter_first, last.meter_j) {
        (Some(first), Some(end)) => end - first,
        _ => f64::NAN,
    };
    vavswarm_run::write_json(&run_dir.join("site.json"), &driver.report)?;
    let ended = super::plant::Ended {
        steps: k,
        zones: infos,
        hvac_energy_j: total_j,
        stopped_early,
        resumed_at_step: None,
        seconds: started.elapsed().as_secs_f64(),
        planned_steps: planned,
    };
    super::plant::conclude(&mut node, plant, run_dir, &stop, ended)
}

#[cfg(test)]
mod tests {
    use super::*;

    const STEP_H: f64 = 1.0 / 12.0;

    #[test]
    fn a_clock_that_jumps_once_is_refused_and_the_steps_go_on() {
        let mut clock = ClockGuard::new(STEP_H);
        assert_eq!(clock.take(10.0), Some(10.0));
        assert_eq!(clock.take(10.05), Some(10.05));
        // A glitch past the end of the day, and one back to midnight: refused, one each.
        assert_eq!(clock.take(23.9), None);
        assert_eq!(clock.take(0.0), None);
        assert_eq!(clock.take(f64::NAN), None);
        assert_eq!(clock.take(10.1), Some(10.1), "the real time again");
        assert_eq!((clock.refused, clock.jumps_taken), (3, 0));
        // A reading a little behind (polls crossing) and a step's worth of polls missed.
        assert_eq!(clock.take(10.1 - STEP_H / 2.0), Some(10.1 - STEP_H / 2.0));
        assert_eq!(clock.take(11.0), Some(11.0));
    }

    #[test]
    fn a_clock_that_stays_at_its_new_time_is_taken_after_confirming_readings() {
        let mut clock = ClockGuard::new(STEP_H);
        clock.take(8.0);
        // Set back an hour and a half for good (a clock reset).
        assert_eq!(clock.take(6.5), None);
        assert_eq!(clock.take(6.51), None);
        assert_eq!(clock.take(6.52), Some(6.52));
        assert_eq!((clock.refused, clock.jumps_taken), (3, 1));
        assert_eq!(clock.take(6.6), Some(6.6));
        // Forward for good.
        assert_eq!(clock.take(12.0), None);
        assert_eq!(clock.take(12.0), None);
        assert_eq!(clock.take(12.01), Some(12.01));
        assert_eq!(clock.jumps_taken, 2);
        // Jumps that do not agree with each other never confirm.
        assert_eq!(clock.take(20.0), None);
        assert_eq!(clock.take(2.0), None);
        assert_eq!(clock.take(20.0), None);
        assert_eq!(clock.take(12.02), Some(12.02));
    }
}
