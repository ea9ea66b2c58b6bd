//! `vavswarm bench`: speed measured as ratios against a baseline in the same run.

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use serde::Serialize;
use vavswarm_agents::schedule::BuildingSchedule;
use vavswarm_plant::energyplus::{self, Decision, Observation, Setpoints, Simulation};
use vavswarm_plant::scenario::{MonthDay, RunPeriod, Scenario};

use crate::output::{print_json, write_json};

#[derive(Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    what: BenchWhat,
}

#[derive(Subcommand)]
enum BenchWhat {
    /// The Rust plant vs the plain `energyplus` command on the same model and weather.
    Plant {
        /// Last simulated day (MM-DD); the default is the full year.
        #[arg(long, default_value = "12-31")]
        end: MonthDay,
        /// Repetitions; the fastest of each is kept.
        #[arg(long, default_value_t = 1)]
        repeat: u32,
        /// Where to write the runs and `bench-plant.json`.
        #[arg(long, default_value = "runs/bench-plant")]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
}

#[derive(Debug, Serialize)]
struct PlantBench {
    days: u32,
    steps: u64,
    plain_energyplus_s: f64,
    plant_hold_s: f64,
    plant_actuating_s: f64,
    plant_stepped_s: f64,
    ratio_hold: f64,
    ratio_actuating: f64,
    ratio_stepped: f64,
    goal_ratio: f64,
}

pub fn run(args: BenchArgs) -> Result<()> {
    match args.what {
        BenchWhat::Plant {
            end,
            repeat,
            out,
            json,
        } => plant(end, repeat.max(1), &out, json),
    }
}

fn fastest(repeat: u32, mut f: impl FnMut() -> Result<u64>) -> Result<(f64, u64)> {
    let mut best = f64::INFINITY;
    let mut steps = 0;
    for _ in 0..repeat {
        let t = Instant::now();
        steps = f()?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok((best, steps))
}

fn plant(end: MonthDay, repeat: u32, out: &std::path::Path, json: bool) -> Result<()> {
    let engine = crate::engine()?;
    let scenario = Scenario {
        run_period: RunPeriod {
            end,
            ..RunPeriod::FULL_YEAR
        },
        ..Scenario::default()
    };
    let prepared = scenario.prepare(&engine)?;
    eprintln!(
        "bench: {} days of plan A open office in Greenville, best of {repeat}",
        scenario.run_period.days()
    );

    let plain_dir = out.join("plain");
    let (plain, _) = fastest(repeat, || {
        let status = Command::new(engine.cli())
            .arg("--output-directory")
            .arg(&plain_dir)
            .arg("--weather")
            .arg(&prepared.weather)
            .arg(&prepared.model)
            .output()
            .context("cannot run the energyplus command")?;
        if !status.status.success() {
            bail!(
                "energyplus failed: {}",
                String::from_utf8_lossy(&status.stdout)
            );
        }
        Ok(0)
    })?;
    eprintln!("  plain energyplus      {plain:.2} s");

    let (hold, steps) = fastest(repeat, || {
        let spec = prepared.run_spec(out.join("hold"));
        Ok(
            energyplus::run(&engine, spec, |_: &Observation| Decision::Hold)?
                .0
                .steps,
        )
    })?;
    eprintln!("  plant, observing      {hold:.2} s");

    let schedule = BuildingSchedule::default();
    let (actuating, _) = fastest(repeat, || {
        let spec = prepared.run_spec(out.join("actuating"));
        let controller = move |obs: &Observation| {
            let band = schedule.band(obs.time.is_workday(), obs.time.hour_of_day);
            Decision::Act(vec![
                Some(Setpoints::from_fahrenheit(
                    band.heating_f,
                    band.cooling_f
                ));
                obs.zones.len()
            ])
        };
        Ok(energyplus::run(&engine, spec, controller)?.0.steps)
    })?;
    eprintln!("  plant, actuating      {actuating:.2} s");

    let (stepped, _) = fastest(repeat, || {
        let mut sim = Simulation::start(&engine, prepared.run_spec(out.join("stepped")))?;
        while let Some(obs) = sim.next_observation() {
            let band = schedule.band(obs.time.is_workday(), obs.time.hour_of_day);
            sim.actuate(vec![
                Some(Setpoints::from_fahrenheit(
                    band.heating_f,
                    band.cooling_f
                ));
                obs.zones.len()
            ])?;
        }
        Ok(sim.finish()?.steps)
    })?;
    eprintln!("  plant, stepped API    {stepped:.2} s");

    let report = PlantBench {
        days: scenario.run_period.days(),
        steps,
        plain_energyplus_s: plain,
        plant_hold_s: hold,
        plant_actuating_s: actuating,
        plant_stepped_s: stepped,
        ratio_hold: hold / plain,
        ratio_actuating: actuating / plain,
        ratio_stepped: stepped / plain,
        goal_ratio: 1.1,
    };
    write_json(&out.join("bench-plant.json"), &report)?;
    if json {
        return print_json(&report);
    }
    println!("{:<28} {:>9} {:>8}", "run", "seconds", "ratio");
    println!(
        "{:<28} {:>9.2} {:>8}",
        "plain energyplus command", plain, "1.00"
    );
    println!(
        "{:<28} {:>9.2} {:>8.3}",
        "plant, observing only", hold, report.ratio_hold
    );
    println!(
        "{:<28} {:>9.2} {:>8.3}",
        "plant, schedule actuated", actuating, report.ratio_actuating
    );
    println!(
        "{:<28} {:>9.2} {:>8.3}",
        "plant, stepped from a thread", stepped, report.ratio_stepped
    );
    println!(
        "goal: at most {:.1}x the plain run ({} steps)",
        report.goal_ratio, steps
    );
    Ok(())
}
