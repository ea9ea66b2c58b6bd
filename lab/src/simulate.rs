//! A scenario simulated under the building's own schedule, with the figures a building
//! engineer reads first: HVAC electricity and its split, zone temperatures and their spread.

use std::path::Path;

use anyhow::{Context, Result};
use indicatif::ProgressBar;
use vavswarm_agents::{BuildingSchedule, RecordReward, RewardConfig, SpreadFigures, ZoneSpread};
use vavswarm_plant::energyplus::{
    self, Actuation, Decision, Engine, Observation, RunSummary, StepHandler, ZoneInfo,
    ZoneSetpoints,
};
use vavswarm_plant::scenario::Scenario;
use vavswarm_proto::v1::{StepRecord, ZoneActuation};

use vavswarm_node::step::{PlantLedger, site_message};
use vavswarm_run::steps::StepsCsv;

/// The run id in the records of a simulation (they go to no bus).
const RUN_ID: &str = "simulate";

pub use vavswarm_run::Control;
use vavswarm_run::{EnergyMj, SimulateSummary, ZoneFigure};

const J_PER_MJ: f64 = 1e6;

/// The run's controller: the model's schedule or ours, plus the records (the swarm's
/// `StepRecord`s, so `steps.csv` has the swarm's columns).
struct Recorder {
    control: Control,
    schedule: BuildingSchedule,
    spread: ZoneSpread,
    ledger: PlantLedger,
    /// Created once the zones are known.
    steps_csv: Option<StepsCsv>,
    csv_path: std::path::PathBuf,
    reward: RecordReward,
    write_error: Option<anyhow::Error>,
    progress: ProgressBar,
    first_day: u32,
    temperatures: Vec<f64>,
}

impl Recorder {
    fn write(&mut self, record: Option<StepRecord>) {
        if let Some(record) = record
            && let Some(csv) = self.steps_csv.as_mut()
            && self.write_error.is_none()
        {
            let reward = self.reward.of(&record);
            if let Err(e) = csv.write(&record, reward) {
                self.write_error = Some(e);
            }
        }
    }
}

impl StepHandler for Recorder {
    fn start(&mut self, zones: &[ZoneInfo]) {
        self.ledger = PlantLedger::new(zones.len());
        match StepsCsv::create(&self.csv_path, zones.len() as u32) {
            Ok(csv) => self.steps_csv = Some(csv),
            Err(e) => self.write_error = Some(e),
        }
    }

    fn decide(&mut self, obs: &Observation) -> Decision {
        let record = self.ledger.close(&obs.last_step_energy);
        self.write(record);
        self.temperatures.clear();
        self.temperatures
            .extend(obs.zones.iter().map(|z| z.temperature_c));
        self.spread.add(&self.temperatures);
        self.progress.set_position(u64::from(
            u32::from(obs.time.day_of_year).saturating_sub(self.first_day),
        ));
        // On record as actuations in no mode, of no policy: the schedule's set points, or
        // those the model's own schedule has in force.
        let setpoints = match self.control {
            Control::Model => obs
                .zones
                .iter()
                .map(|z| {
                    Some(ZoneSetpoints {
                        heating_c: z.heating_setpoint_c,
                        cooling_c: z.cooling_setpoint_c,
                    })
                })
                .collect(),
            Control::Schedule => schedule_actuation(&self.schedule, obs),
        };
        let actuations: Vec<Option<ZoneActuation>> = setpoints
            .iter()
            .map(|sp| {
                sp.map(|sp| ZoneActuation {
                    heating_setpoint_c: sp.heating_c,
                    cooling_setpoint_c: sp.cooling_c,
                    ..Default::default()
                })
            })
            .collect();
        let site = site_message(RUN_ID, obs);
        self.ledger.apply(&site, obs, &actuations);
        match self.control {
            Control::Model => Decision::Hold,
            Control::Schedule => Decision::Act(setpoints),
        }
    }
}

/// The building schedule for every zone of a step, as set points for the actuators.
pub fn schedule_actuation(schedule: &BuildingSchedule, obs: &Observation) -> Actuation {
    let band = schedule.band(obs.time.is_workday(), obs.time.hour_of_day);
    vec![
        Some(ZoneSetpoints::from_fahrenheit(
            band.heating_f,
            band.cooling_f
        ));
        obs.zones.len()
    ]
}

/// Simulates `scenario` and computes its figures, writing EnergyPlus's files and `steps.csv`
/// into `out`.
pub fn simulate(
    engine: &Engine,
    scenario: &Scenario,
    control: Control,
    out: &Path,
    progress: bool,
) -> Result<SimulateSummary> {
    let label = scenario
        .variant
        .map(|v| v.to_string())
        .unwrap_or_else(|| "simulate".into());
    simulate_with(
        engine,
        scenario,
        control,
        out,
        vavswarm_run::console::day_progress(scenario.run_period.days(), &label, progress),
    )
}

/// [`simulate`] with a progress bar of the caller's.
pub(crate) fn simulate_with(
    engine: &Engine,
    scenario: &Scenario,
    control: Control,
    out: &Path,
    progress: ProgressBar,
) -> Result<SimulateSummary> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let prepared = scenario.prepare(engine)?;
    let recorder = Recorder {
        control,
        schedule: BuildingSchedule::default(),
        spread: ZoneSpread::default(),
        ledger: PlantLedger::new(0),
        steps_csv: None,
        csv_path: out.join("steps.csv"),
        reward: RecordReward::new(RewardConfig::default()),
        write_error: None,
        progress: progress.clone(),
        first_day: scenario.run_period.begin.day_of_year(),
        temperatures: Vec::new(),
    };
    let spec = prepared.run_spec(out.join("energyplus"));
    let (summary, mut recorder) = energyplus::run(engine, spec, recorder)?;
    progress.finish_and_clear();
    let last = recorder.ledger.close_last(&summary);
    recorder.write(last);
    if let Some(e) = recorder.write_error {
        return Err(e);
    }
    if let Some(csv) = recorder.steps_csv.as_mut() {
        csv.flush()?;
    }
    Ok(report(
        engine,
        scenario,
        &prepared.location,
        control,
        &summary,
        &recorder.spread.figures(),
    ))
}

fn report(
    engine: &Engine,
    scenario: &Scenario,
    location: &str,
    control: Control,
    summary: &RunSummary,
    spread: &SpreadFigures,
) -> SimulateSummary {
    let e = summary.energy;
    let energy_mj = EnergyMj {
        hvac: e.hvac_j / J_PER_MJ,
        heating: e.heating_j / J_PER_MJ,
        cooling: e.cooling_j / J_PER_MJ,
        fans: e.fans_j / J_PER_MJ,
        other: (e.hvac_j - e.heating_j - e.cooling_j - e.fans_j) / J_PER_MJ,
    };
    let area: f64 = summary.zones.iter().map(|z| z.floor_area_m2).sum();
    let steps_per_day = u64::from(summary.steps_per_hour.max(1)) * 24;
    SimulateSummary {
        scenario: scenario.clone(),
        location: location.to_string(),
        control,
        energyplus_version: engine.version(),
        days: summary.steps.div_ceil(steps_per_day) as u32,
        steps: summary.steps,
        steps_per_hour: summary.steps_per_hour,
        energy_kwh_per_m2: e.hvac_j / 3.6e6 / area,
        energy_mj,
        zones: summary
            .zones
            .iter()
            .zip(&spread.zone_mean_f)
            .map(|(z, &mean)| ZoneFigure {
                name: z.name.clone(),
                floor_area_m2: z.floor_area_m2,
                mean_temperature_f: mean,
            })
            .collect(),
        mean_temperature_f: spread.mean_f,
        delta_t_f: spread.delta_t_f,
        variance_f2: spread.variance_f2,
        seconds: summary.seconds,
    }
}

/// A simulation's `summary.json`, and its tables that each load with one `read_csv`:
/// `zones.csv` (one row per zone) and `figures.csv` (the whole office's figures, with units).
pub fn write_baseline(out: &Path, report: &SimulateSummary) -> Result<()> {
    report.write(&out.join("summary.json"))?;
    let mut zones = csv::Writer::from_writer(Vec::new());
    zones.write_record(["zone", "floor_area_m2", "mean_temperature_f"])?;
    for z in &report.zones {
        zones.write_record([
            z.name.clone(),
            format!("{:.2}", z.floor_area_m2),
            format!("{:.3}", z.mean_temperature_f),
        ])?;
    }
    vavswarm_run::write_whole(&out.join("zones.csv"), &zones.into_inner()?)?;
    let mut figures = csv::Writer::from_writer(Vec::new());
    figures.write_record(["figure", "value", "unit"])?;
    for (name, value, unit) in baseline_figures(report) {
        figures.write_record([name, &format!("{value:.4}"), unit])?;
    }
    vavswarm_run::write_whole(&out.join("figures.csv"), &figures.into_inner()?)
}

/// The headline figures of a baseline as (name, value, unit).
pub(crate) fn baseline_figures(r: &SimulateSummary) -> Vec<(&'static str, f64, &'static str)> {
    vec![
        ("hvac_electricity", r.energy_mj.hvac, "MJ"),
        ("heating_electricity", r.energy_mj.heating, "MJ"),
        ("cooling_electricity", r.energy_mj.cooling, "MJ"),
        ("fan_electricity", r.energy_mj.fans, "MJ"),
        ("other_hvac_electricity", r.energy_mj.other, "MJ"),
        ("hvac_electricity_per_area", r.energy_kwh_per_m2, "kWh/m2"),
        ("mean_zone_temperature", r.mean_temperature_f, "F"),
        ("mean_zone_spread_delta_t", r.delta_t_f, "F"),
        ("mean_zone_variance", r.variance_f2, "F2"),
    ]
}

/// The human-readable report of `vavswarm simulate`.
pub fn print_baseline(r: &SimulateSummary, out: &Path) {
    let e = &r.energy_mj;
    let share = |part: f64| {
        if e.hvac > 0.0 {
            100.0 * part / e.hvac
        } else {
            0.0
        }
    };
    println!(
        "{} {} in {}, {} days at {} steps/h ({} steps), control: {:?}, EnergyPlus {} ({:.1} s)",
        r.scenario
            .model
            .as_ref()
            .map(|m| m.display().to_string())
            .unwrap_or_else(|| r.scenario.plan.clone()),
        r.scenario
            .variant
            .map(|v| v.to_string())
            .unwrap_or_default(),
        r.location,
        r.days,
        r.steps_per_hour,
        r.steps,
        r.control,
        r.energyplus_version,
        r.seconds
    );
    println!();
    println!(
        "HVAC electricity   {:>12} MJ   ({:.1} kWh/m2)",
        vavswarm_run::thousands(e.hvac),
        r.energy_kwh_per_m2
    );
    println!(
        "  heating          {:>12} MJ   {:5.1} %",
        vavswarm_run::thousands(e.heating),
        share(e.heating)
    );
    println!(
        "  cooling          {:>12} MJ   {:5.1} %",
        vavswarm_run::thousands(e.cooling),
        share(e.cooling)
    );
    println!(
        "  fans             {:>12} MJ   {:5.1} %",
        vavswarm_run::thousands(e.fans),
        share(e.fans)
    );
    if e.other.abs() > 0.5 {
        println!(
            "  other            {:>12} MJ   {:5.1} %",
            vavswarm_run::thousands(e.other),
            share(e.other)
        );
    }
    println!();
    println!("{:<16} {:>10} {:>12}", "zone", "area m2", "mean T (F)");
    for z in &r.zones {
        println!(
            "{:<16} {:>10.2} {:>12.2}",
            z.name, z.floor_area_m2, z.mean_temperature_f
        );
    }
    println!();
    println!(
        "mean zone temperature                   {:>7.2} F",
        r.mean_temperature_f
    );
    println!(
        "mean spread warmest - coldest zone (dT) {:>7.3} F",
        r.delta_t_f
    );
    println!(
        "mean variance across zones (s2T)        {:>7.3} F2",
        r.variance_f2
    );
    println!();
    println!("written to {}", out.display());
}
