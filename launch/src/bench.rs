//! `vavswarm bench`: speed measured as ratios against a baseline in the same run.

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use serde::Serialize;
use vavswarm_agents::schedule::BuildingSchedule;
use vavswarm_plant::energyplus::{self, Decision, Observation, Simulation};
use vavswarm_plant::scenario::{MonthDay, RunPeriod, Scenario};

use crate::baseline::schedule_actuation;
use crate::nodes::cpu::ProcessCpu;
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
    /// The baseline through the whole process swarm vs the same period through the plant alone,
    /// with the p50/p99 wait of one lock-step round.
    Swarm {
        /// Last simulated day (MM-DD); the default is the full year.
        #[arg(long, default_value = "12-31")]
        end: MonthDay,
        /// Where to write the runs and `bench-swarm.json`.
        #[arg(long, default_value = "runs/bench-swarm")]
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
        BenchWhat::Swarm { end, out, json } => swarm(end, &out, json),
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
        let controller = move |obs: &Observation| Decision::Act(schedule_actuation(&schedule, obs));
        Ok(energyplus::run(&engine, spec, controller)?.0.steps)
    })?;
    eprintln!("  plant, actuating      {actuating:.2} s");

    let (stepped, _) = fastest(repeat, || {
        let mut sim = Simulation::start(&engine, prepared.run_spec(out.join("stepped")))?;
        while let Some(obs) = sim.next_observation() {
            sim.actuate(schedule_actuation(&schedule, &obs))?;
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

#[derive(Debug, Serialize)]
struct SwarmBench {
    days: u32,
    steps: u64,
    plant_alone_s: f64,
    swarm_s: f64,
    ratio: f64,
    goal_ratio: f64,
    /// Time the plant waits for the six zones' actuations after publishing a step, µs: the
    /// lock-step round trip plant -> zone -> controller -> zone -> plant.
    round_trip_p50_us: f64,
    round_trip_p99_us: f64,
    goal_p50_us: f64,
    /// What each process cost per control step (the launcher hosts the router).
    cpu_per_step: Vec<NodeCost>,
}

/// One process's CPU time and context switches per control step.
#[derive(Debug, Serialize)]
struct NodeCost {
    node: String,
    cpu_us: f64,
    switches: f64,
}

/// Each process's cost per step, from the `cpu/*.json` files the nodes left in `run_dir`,
/// largest first; the total last.
fn cpu_per_step(run_dir: &std::path::Path, steps: u64) -> Vec<NodeCost> {
    let per_step = |x: f64| x / steps.max(1) as f64;
    let mut costs: Vec<NodeCost> = std::fs::read_dir(run_dir.join("cpu"))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|entry| {
            let path = entry.path();
            let text = std::fs::read_to_string(&path).ok()?;
            let cpu: ProcessCpu = serde_json::from_str(&text).ok()?;
            Some(NodeCost {
                node: path.file_stem()?.to_string_lossy().into_owned(),
                cpu_us: per_step((cpu.user_s + cpu.system_s) * 1e6),
                switches: per_step((cpu.voluntary_switches + cpu.involuntary_switches) as f64),
            })
        })
        .collect();
    costs.sort_by(|a, b| b.cpu_us.total_cmp(&a.cpu_us));
    let total = NodeCost {
        node: "all processes".into(),
        cpu_us: costs.iter().map(|c| c.cpu_us).sum(),
        switches: costs.iter().map(|c| c.switches).sum(),
    };
    costs.push(total);
    costs
}

fn swarm(end: MonthDay, out: &std::path::Path, json: bool) -> Result<()> {
    let engine = crate::engine()?;
    let scenario = Scenario {
        run_period: RunPeriod {
            end,
            ..RunPeriod::FULL_YEAR
        },
        ..Scenario::default()
    };
    let prepared = scenario.prepare(&engine)?;
    let _ = std::fs::remove_dir_all(out);
    std::fs::create_dir_all(out)?;
    eprintln!(
        "bench: {} days of the baseline, plant alone then the swarm",
        scenario.run_period.days()
    );

    let schedule = BuildingSchedule::default();
    let t = Instant::now();
    let controller = move |obs: &Observation| Decision::Act(schedule_actuation(&schedule, obs));
    let (alone, _) = energyplus::run(&engine, prepared.run_spec(out.join("alone")), controller)?;
    let plant_alone = t.elapsed().as_secs_f64();
    eprintln!("  plant alone   {plant_alone:.2} s");

    let swarm_file = out.join("swarm-in.toml");
    let file = crate::swarm::SwarmFile {
        name: "bench".into(),
        scenario: scenario.clone(),
        ..toml::from_str("")?
    };
    std::fs::write(&swarm_file, toml::to_string_pretty(&file)?)?;
    let run_dir = out.join("swarm");
    let t = Instant::now();
    let status = Command::new(std::env::current_exe()?)
        .args(["launch", "--quiet", "--json", "--out"])
        .arg(&run_dir)
        .arg(&swarm_file)
        .output()
        .context("cannot run vavswarm launch")?;
    let swarm_s = t.elapsed().as_secs_f64();
    if !status.status.success() {
        bail!(
            "the swarm failed: {}",
            String::from_utf8_lossy(&status.stderr)
        );
    }
    eprintln!("  swarm         {swarm_s:.2} s");
    let plant: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("plant.json"))?)?;
    let report = SwarmBench {
        days: scenario.run_period.days(),
        steps: alone.steps,
        plant_alone_s: plant_alone,
        swarm_s,
        ratio: swarm_s / plant_alone,
        goal_ratio: 1.5,
        round_trip_p50_us: plant["barrier_wait_p50_us"].as_f64().unwrap_or(f64::NAN),
        round_trip_p99_us: plant["barrier_wait_p99_us"].as_f64().unwrap_or(f64::NAN),
        goal_p50_us: 100.0,
        cpu_per_step: cpu_per_step(&run_dir, alone.steps),
    };
    write_json(&out.join("bench-swarm.json"), &report)?;
    if json {
        return print_json(&report);
    }
    println!("{:<34} {:>9} {:>8}", "run", "seconds", "ratio");
    println!(
        "{:<34} {:>9.2} {:>8}",
        "plant alone (schedule actuated)", plant_alone, "1.00"
    );
    println!(
        "{:<34} {:>9.2} {:>8.2}",
        "swarm (9 processes, lock-step)", swarm_s, report.ratio
    );
    println!(
        "lock-step round trip: p50 {:.0} us, p99 {:.0} us (goal p50 <= {:.0} us); swarm goal <= {:.1}x",
        report.round_trip_p50_us, report.round_trip_p99_us, report.goal_p50_us, report.goal_ratio
    );
    println!(
        "{:<34} {:>9} {:>8}",
        "per control step", "CPU us", "switches"
    );
    for cost in &report.cpu_per_step {
        println!(
            "{:<34} {:>9.0} {:>8.1}",
            cost.node, cost.cpu_us, cost.switches
        );
    }
    Ok(())
}
