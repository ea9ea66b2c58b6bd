//! `vavswarm bench`: speed measured as ratios against a baseline in the same run.

#![warn(unreachable_pub)]

mod bus;
mod gateway;
mod hosts;
mod starts;
mod study;

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use serde::Serialize;
use vavswarm_agents::BuildingSchedule;
use vavswarm_plant::energyplus::{self, Decision, Observation, Simulation};
use vavswarm_plant::scenario::{MonthDay, RunPeriod, Scenario};

use vavswarm_lab::simulate::schedule_actuation;
use vavswarm_node::cpu::ProcessCpu;
use vavswarm_run::{print_json, write_json};
use vavswarm_swarm::controllers::ControllerSpec;
use vavswarm_swarm::{BusMode, ControllerSection};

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
    /// The DQN: one gradient step (vs the same step in plain candle-nn), one action, and a
    /// training epoch through the whole swarm (vs the schedule's swarm and the plant alone
    /// over the same period).
    Dqn {
        /// Last simulated day of the epoch part (MM-DD); the year's time is extrapolated.
        #[arg(long, default_value = "01-14")]
        end: MonthDay,
        /// Gradient steps timed.
        #[arg(long, default_value_t = 2000)]
        steps: u32,
        #[arg(long, default_value = "runs/bench-dqn")]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// MADDPG's gradient step (hand-written gradients vs candle's autograd, in one run) and
    /// one exploring action.
    Maddpg {
        /// Gradient steps timed of each kind.
        #[arg(long, default_value_t = 500)]
        steps: u32,
        #[arg(long, default_value = "runs/bench-maddpg")]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Each controller's decision (and learning) time per step, each driving the plant
    /// in-process through the zone agents' logic (no bus).
    Controllers {
        /// Last simulated day (MM-DD); the MPC identifies over its first 14 days.
        #[arg(long, default_value = "01-31")]
        end: MonthDay,
        #[arg(long, default_value = "runs/bench-controllers")]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// The swarm's messages alone (no EnergyPlus, no logic): one hop there and back, and the
    /// lock-step round, on each bus. The floor under `bench swarm`'s round.
    Bus {
        /// Zone processes (the swarm has six).
        #[arg(long, default_value_t = 6)]
        zones: u32,
        /// Single hops timed on each bus.
        #[arg(long, default_value_t = 5000)]
        hops: u64,
        /// Lock-step rounds timed on each bus.
        #[arg(long, default_value_t = 20000)]
        rounds: u64,
        /// Also through routers on two hosts that are network namespaces (veth pairs on a
        /// bridge), over plain TCP and over TLS with the access control. Needs root.
        #[arg(long)]
        hosts: bool,
        #[command(flatten)]
        across: bus::AcrossArgs,
        #[arg(long, default_value = "runs/bench-bus")]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Gateway zones against the emulator: a device poll, a set-point write with its
    /// read-back, and the lock-step round, p50/p99, beside the simulated swarm's round.
    Gateway {
        /// bacnet or modbus.
        #[arg(long, default_value = "bacnet")]
        protocol: String,
        /// Steps of the emulated day run through the gateways.
        #[arg(long, default_value_t = 144)]
        steps: u64,
        /// The emulator's pace, times real time.
        #[arg(long, default_value_t = 1200.0)]
        speed: f64,
        #[arg(long, default_value = "runs/bench-gateway")]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// The same swarm on one host's loopback and across two hosts that are network
    /// namespaces (veth pairs on a bridge), over plain TCP and over TLS with the access
    /// control: wall time and the lock-step round's p50/p99. Needs root.
    Hosts {
        /// Last simulated day (MM-DD).
        #[arg(long, default_value = "01-07")]
        end: MonthDay,
        #[arg(long, default_value = "runs/bench-hosts")]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Whether the swarm starts every time: many short launches, a few at a time, each bounded
    /// at start-up; how many completed, how many never started (their run folders kept), and
    /// the start-up time's p50/p99.
    Starts {
        /// The bus the launches run on.
        #[arg(long, value_enum, default_value_t = BusMode::Mesh)]
        bus: BusMode,
        /// Launches in all.
        #[arg(long, default_value_t = 1000)]
        launches: u64,
        /// Launches run at once.
        #[arg(long, default_value_t = 3)]
        at_once: u32,
        /// Each launch's start-up bound (`timeouts.startup_s`): a node not alive by then
        /// makes the launch one that never started.
        #[arg(long, default_value_t = 30.0)]
        startup_s: f64,
        /// Last simulated day (MM-DD) of each launch, from 1 January.
        #[arg(long, default_value = "01-01")]
        end: MonthDay,
        /// Where to write the kept runs and `bench-starts.json`.
        #[arg(long, default_value = "runs/bench-starts")]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// The study's local backend: tasks an hour with --jobs 1 and with --jobs 2 on the same
    /// short study (one point, a seed per task, one epoch each, in process).
    /// One answering process of `bench bus` (started by it).
    #[command(hide = true)]
    Echo(bus::EchoArgs),
    /// One zenoh session with the security settings its flags name: `bench bus --hosts`'s
    /// second router, and the namespace tests' sessions.
    #[command(hide = true)]
    ZenohProbe(Box<vavswarm_testkit::probe::ProbeArgs>),
    Study {
        /// Tasks of the study.
        #[arg(long, default_value_t = 4)]
        tasks: u32,
        /// Last simulated day (MM-DD) of each task's epoch, from 4 January.
        #[arg(long, default_value = "01-10")]
        end: MonthDay,
        #[arg(long, default_value = "runs/bench-study")]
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
        BenchWhat::Hosts { end, out, json } => hosts::run(end, &out, json),
        BenchWhat::Starts {
            bus,
            launches,
            at_once,
            startup_s,
            end,
            out,
            json,
        } => starts::run(bus, launches, at_once, startup_s, end, &out, json),
        BenchWhat::Gateway {
            protocol,
            steps,
            speed,
            out,
            json,
        } => gateway::run(&protocol, steps, speed, &out, json),
        BenchWhat::Bus {
            zones,
            hops,
            rounds,
            hosts,
            across,
            out,
            json,
        } => match across.host_a() {
            Some(host_a) => bus::run_host_a(&host_a, zones, hops, rounds, &out),
            None => bus::run(zones, hops, rounds, hosts, &out, json),
        },
        BenchWhat::Controllers { end, out, json } => controllers(end, &out, json),
        BenchWhat::Dqn {
            end,
            steps,
            out,
            json,
        } => dqn(end, steps, &out, json),
        BenchWhat::Maddpg { steps, out, json } => maddpg(steps, &out, json),
        BenchWhat::Study {
            tasks,
            end,
            out,
            json,
        } => study::run(tasks, end, &out, json),
        BenchWhat::Echo(args) => bus::echo(args),
        BenchWhat::ZenohProbe(args) => vavswarm_testkit::probe::run(*args),
    }
}

/// Two hosts, `a` and `b`, that are network namespaces on a bridge, and every role's
/// certificates for them in `out/certs` (`bench hosts`, `bench bus --hosts`). Needs root.
fn two_hosts(
    out: &std::path::Path,
) -> Result<(
    vavswarm_testkit::netns::Network,
    vavswarm_security::certs::Layout,
)> {
    use vavswarm_security::certs::{self, Address, HostSpec, Layout};
    let net = vavswarm_testkit::netns::Network::new(2)?;
    let layout = Layout::new(std::path::absolute(out)?.join("certs"));
    let spec = |name: &str, i: usize| HostSpec {
        name: name.into(),
        addresses: vec![Address::Ip(net.host(i).address().into())],
    };
    certs::make(
        &layout,
        &[spec("a", 0), spec("b", 1)],
        &vavswarm_security::Role::ALL,
        1,
    )?;
    Ok((net, layout))
}

/// The swarm issue's goal for the lock-step round's p50, µs.
pub const ROUND_P50_GOAL_US: f64 = 100.0;

/// Control steps in a 365-day year at 5-minute steps, for extrapolating to an epoch.
const YEAR_STEPS: f64 = 365.0 * 24.0 * 12.0;

/// The default scenario from 1 January to `end`.
fn until(end: MonthDay) -> Scenario {
    Scenario {
        run_period: RunPeriod {
            end,
            ..RunPeriod::FULL_YEAR
        },
        ..Scenario::default()
    }
}

/// The plant alone with the schedule actuated every step, into `dir`: (steps, seconds).
fn plant_alone(
    engine: &vavswarm_plant::energyplus::Engine,
    prepared: &vavswarm_plant::scenario::Prepared,
    dir: std::path::PathBuf,
) -> Result<(u64, f64)> {
    let schedule = BuildingSchedule::default();
    let t = Instant::now();
    let controller = move |obs: &Observation| Decision::Act(schedule_actuation(&schedule, obs));
    let (summary, _) = energyplus::run(engine, prepared.run_spec(dir), controller)?;
    Ok((summary.steps, t.elapsed().as_secs_f64()))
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
    let engine = vavswarm_node::engine()?;
    let scenario = until(end);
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
    goal_ratio: f64,
    goal_p50_us: f64,
    /// The swarm on each bus: the mesh (the default), then through the router, then the
    /// router without journals or the record backlog.
    swarms: Vec<SwarmRun>,
}

/// The same days through the swarm on one kind of bus.
#[derive(Debug, Serialize)]
struct SwarmRun {
    bus: BusMode,
    /// Journals and the record backlog on (the default).
    durable: bool,
    swarm_s: f64,
    ratio: f64,
    /// Time the plant waits for the six zones' actuations after publishing a step, µs: the
    /// lock-step round trip plant -> zone -> controller -> zone -> plant.
    round_trip_p50_us: f64,
    round_trip_p99_us: f64,
    /// What each process cost per control step (the launcher hosts the router or its peer).
    cpu_per_step: Vec<NodeCost>,
}

impl SwarmRun {
    fn label(&self) -> String {
        let bus = format!("{:?}", self.bus).to_lowercase();
        if self.durable {
            format!("swarm, {bus} bus (lock-step)")
        } else {
            format!("swarm, {bus} bus, not durable")
        }
    }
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
    let engine = vavswarm_node::engine()?;
    let scenario = until(end);
    let prepared = scenario.prepare(&engine)?;
    let _ = std::fs::remove_dir_all(out);
    std::fs::create_dir_all(out)?;
    eprintln!(
        "bench: {} days of the baseline, plant alone then the swarm",
        scenario.run_period.days()
    );

    let (steps, alone_s) = plant_alone(&engine, &prepared, out.join("alone"))?;
    eprintln!("  plant alone   {alone_s:.2} s");
    let mut swarms = Vec::new();
    // The mesh (the default), the router, and the router without journals or the record
    // backlog: what durability costs the round.
    let runs = [
        (BusMode::Mesh, true),
        (BusMode::Router, true),
        (BusMode::Router, false),
    ];
    for (bus, durable) in runs {
        let mut name = format!("{bus:?}").to_lowercase();
        if !durable {
            name.push_str("-not-durable");
        }
        let run_dir = out.join(format!("swarm-{name}"));
        let swarm_s = timed_launch(
            &scenario,
            ControllerSpec::default(),
            &run_dir,
            Harness::Swarm { bus, durable },
        )?;
        eprintln!("  swarm, {name:<18} {swarm_s:.2} s");
        let plant = vavswarm_run::PlantReport::read(&run_dir)?;
        swarms.push(SwarmRun {
            bus,
            durable,
            swarm_s,
            ratio: swarm_s / alone_s,
            round_trip_p50_us: plant.barrier_wait_p50_us,
            round_trip_p99_us: plant.barrier_wait_p99_us,
            cpu_per_step: cpu_per_step(&run_dir, steps),
        });
    }
    let report = SwarmBench {
        days: scenario.run_period.days(),
        steps,
        plant_alone_s: alone_s,
        goal_ratio: 1.5,
        goal_p50_us: ROUND_P50_GOAL_US,
        swarms,
    };
    write_json(&out.join("bench-swarm.json"), &report)?;
    if json {
        return print_json(&report);
    }
    println!(
        "{:<34} {:>9} {:>8} {:>9} {:>9}",
        "run", "seconds", "ratio", "round p50", "p99 (us)"
    );
    println!(
        "{:<34} {:>9.2} {:>8}",
        "plant alone (schedule actuated)", alone_s, "1.00"
    );
    for run in &report.swarms {
        println!(
            "{:<34} {:>9.2} {:>8.2} {:>9.0} {:>9.0}",
            run.label(),
            run.swarm_s,
            run.ratio,
            run.round_trip_p50_us,
            run.round_trip_p99_us
        );
    }
    println!(
        "goals: swarm <= {:.1}x the plant alone, round p50 <= {:.0} us",
        report.goal_ratio, report.goal_p50_us
    );
    for run in &report.swarms {
        print_costs(
            &format!("{}, per control step", run.label()),
            &run.cpu_per_step,
        );
    }
    Ok(())
}

/// Each process's CPU time and context switches per control step, as a table.
fn print_costs(title: &str, costs: &[NodeCost]) {
    println!("{:<34} {:>9} {:>8}", title, "CPU us", "switches");
    for cost in costs {
        println!(
            "{:<34} {:>9.0} {:>8.1}",
            cost.node, cost.cpu_us, cost.switches
        );
    }
}

#[derive(Debug, Serialize)]
struct DqnBench {
    learner: vavswarm_agents::bench::DqnTimings,
    gradient_step_goal_ms: f64,
    /// Ours over plain candle-nn's step.
    gradient_step_ratio_to_plain: f64,
    days: u32,
    steps: u64,
    plant_alone_s: f64,
    schedule_swarm_s: f64,
    dqn_swarm_s: f64,
    /// The DQN's training epoch over the schedule's swarm, same period.
    ratio_to_schedule_swarm: f64,
    ratio_to_plant_alone: f64,
    /// `dqn_swarm_s` scaled to a 365-day year of 5-minute steps.
    year_epoch_s_extrapolated: f64,
    /// The same days in process (no bus).
    in_process: InProcessEpoch,
    /// The in-process training run scaled to a year.
    year_epoch_in_process_s_extrapolated: f64,
    year_epoch_goal_s: f64,
    /// The controller's own account: decide and learning time per step, µs.
    controller: serde_json::Value,
}

/// A timed run and how often its comfort policies flipped: EnergyPlus sub-steps its HVAC
/// after a flip, so the flips set much of a run's time.
#[derive(Debug, Serialize)]
struct TimedRun {
    seconds: f64,
    policy_flips: u64,
}

/// The epoch's days in process: the schedule, the DQN acting with no learning, the DQN
/// training.
#[derive(Debug, Serialize)]
struct InProcessEpoch {
    schedule: TimedRun,
    dqn_acting: TimedRun,
    dqn_training: TimedRun,
}

/// `seconds` with the policy flips of the run in `out/name`.
fn timed_run(out: &std::path::Path, name: &str, seconds: f64) -> Result<TimedRun> {
    let summary = vavswarm_run::Summary::read(&out.join(name).join("summary.json"))?;
    let policy_flips = summary
        .episode()
        .with_context(|| format!("{name}/summary.json holds no episode"))?
        .signal_changes;
    Ok(TimedRun {
        seconds,
        policy_flips,
    })
}

/// How a timed launch runs: through the process swarm, or in one process with no bus.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Harness {
    /// `durable`: the swarm file's `durable` (journals, the record backlog).
    Swarm {
        bus: BusMode,
        durable: bool,
    },
    InProcess,
}

impl Harness {
    /// The process swarm as a swarm file has it by default, on `bus`.
    fn swarm(bus: BusMode) -> Harness {
        Harness::Swarm { bus, durable: true }
    }
}

/// A swarm of `scenario` with `controller` run by `vavswarm launch` into `dir`: wall seconds.
fn timed_launch(
    scenario: &Scenario,
    controller: ControllerSpec,
    dir: &std::path::Path,
    harness: Harness,
) -> Result<f64> {
    let file = bench_swarm(scenario, controller, harness)?;
    timed_launch_of(&file, dir, harness)
}

/// The swarm file of a bench's launch: `scenario` with `controller`, on the harness's bus.
fn bench_swarm(
    scenario: &Scenario,
    controller: ControllerSpec,
    harness: Harness,
) -> Result<vavswarm_swarm::SwarmFile> {
    Ok(vavswarm_swarm::SwarmFile {
        name: format!("bench-{}", controller.kind()),
        scenario: scenario.clone(),
        controller: ControllerSection::of(controller),
        bus: vavswarm_swarm::BusConfig {
            mode: match harness {
                Harness::Swarm { bus, .. } => Some(bus),
                Harness::InProcess => None,
            },
            ..Default::default()
        },
        durable: !matches!(harness, Harness::Swarm { durable: false, .. }),
        ..toml::from_str("")?
    })
}

/// `file` run by `vavswarm launch` into `dir` (in this process with `Harness::InProcess`):
/// wall seconds.
fn timed_launch_of(
    file: &vavswarm_swarm::SwarmFile,
    dir: &std::path::Path,
    harness: Harness,
) -> Result<f64> {
    let input = dir.with_extension("toml");
    std::fs::write(&input, toml::to_string_pretty(file)?)?;
    let t = Instant::now();
    let mut launch = Command::new(std::env::current_exe()?);
    launch
        .args(["launch", "--quiet", "--json", "--out"])
        .arg(dir);
    if harness == Harness::InProcess {
        launch.arg("--in-process");
    }
    let status = launch
        .arg(&input)
        .output()
        .context("cannot run vavswarm launch")?;
    let seconds = t.elapsed().as_secs_f64();
    if !status.status.success() {
        bail!(
            "the swarm failed: {}",
            String::from_utf8_lossy(&status.stderr)
        );
    }
    Ok(seconds)
}

fn maddpg(steps: u32, out: &std::path::Path, json: bool) -> Result<()> {
    std::fs::create_dir_all(out)?;
    eprintln!("bench: {steps} MADDPG gradient steps, hand-written and through autograd");
    let t = vavswarm_agents::bench::maddpg(steps)?;
    let report = serde_json::json!({
        "timings": t,
        "ratio_to_autograd": t.gradient_step_ms / t.autograd_step_ms,
        "year_of_updates_s": t.gradient_step_ms * YEAR_STEPS / 1e3,
    });
    write_json(&out.join("bench-maddpg.json"), &report)?;
    if json {
        return print_json(&report);
    }
    println!(
        "MADDPG ({} thread(s), {} parameters)          ms   ratio",
        t.threads, t.parameters
    );
    println!(
        "  autograd gradient step          {:>8.3}    1.00",
        t.autograd_step_ms
    );
    println!(
        "  hand-written gradient step      {:>8.3}  {:>6.2}",
        t.gradient_step_ms,
        t.gradient_step_ms / t.autograd_step_ms
    );
    println!("  one exploring action            {:>8.4}", t.action_ms);
    println!(
        "  a year of updates (105,120)     {:>8.0} s",
        t.gradient_step_ms * YEAR_STEPS / 1e3
    );
    Ok(())
}

fn dqn(end: MonthDay, steps: u32, out: &std::path::Path, json: bool) -> Result<()> {
    let _ = std::fs::remove_dir_all(out);
    std::fs::create_dir_all(out)?;
    eprintln!("bench: {steps} gradient steps, ours and plain candle-nn");
    let learner = vavswarm_agents::bench::dqn(steps.max(10))?;
    let engine = vavswarm_node::engine()?;
    let scenario = until(end);
    let prepared = scenario.prepare(&engine)?;
    let days = scenario.run_period.days();
    eprintln!(
        "bench: {days} days: the plant alone, the schedule's and the DQN's swarms, then the \
         same in process and the DQN acting with no learning"
    );
    let (steps, plant_alone_s) = plant_alone(&engine, &prepared, out.join("alone"))?;
    let schedule = ControllerSpec::default();
    let dqn_controller = ControllerSpec::Dqn(Default::default());
    // What EnergyPlus costs under the DQN's own actions: the same network and exploration,
    // no gradient step. An epoch cannot be faster than this.
    let acting_only = ControllerSpec::Dqn(vavswarm_agents::DqnConfig {
        gradient_steps_per_step: 0,
        ..Default::default()
    });
    let time = |controller: &ControllerSpec, name: &str, harness| {
        timed_launch(&scenario, controller.clone(), &out.join(name), harness)
    };
    let schedule_swarm_s = time(&schedule, "schedule", Harness::swarm(BusMode::default()))?;
    let dqn_swarm_s = time(&dqn_controller, "dqn", Harness::swarm(BusMode::default()))?;
    let in_process = |controller: &ControllerSpec, name: &str| {
        timed_run(out, name, time(controller, name, Harness::InProcess)?)
    };
    let in_process = InProcessEpoch {
        schedule: in_process(&schedule, "schedule-in-process")?,
        dqn_acting: in_process(&acting_only, "dqn-acting-in-process")?,
        dqn_training: in_process(&dqn_controller, "dqn-in-process")?,
    };
    let controller = vavswarm_run::ControllerReport::read(&out.join("dqn"))?;
    let report = DqnBench {
        gradient_step_goal_ms: 0.5,
        gradient_step_ratio_to_plain: learner.gradient_step_ms / learner.plain_candle_step_ms,
        learner,
        days,
        steps,
        plant_alone_s,
        schedule_swarm_s,
        dqn_swarm_s,
        ratio_to_schedule_swarm: dqn_swarm_s / schedule_swarm_s,
        ratio_to_plant_alone: dqn_swarm_s / plant_alone_s,
        year_epoch_s_extrapolated: dqn_swarm_s * YEAR_STEPS / steps.max(1) as f64,
        year_epoch_in_process_s_extrapolated: in_process.dqn_training.seconds * YEAR_STEPS
            / steps.max(1) as f64,
        in_process,
        year_epoch_goal_s: 45.0,
        controller: serde_json::json!({
            "decide_us": controller.decide_us,
            "learning_us": controller.after_decision_us,
        }),
    };
    write_json(&out.join("bench-dqn.json"), &report)?;
    if json {
        return print_json(&report);
    }
    let l = &report.learner;
    println!(
        "learner ({} thread(s), {} parameters)      ms   ratio",
        l.threads, l.parameters
    );
    println!(
        "  plain candle-nn gradient step   {:>8.3}    1.00",
        l.plain_candle_step_ms
    );
    println!(
        "  ours, fresh target pass         {:>8.3}  {:>6.2}",
        l.gradient_step_fresh_target_ms,
        l.gradient_step_fresh_target_ms / l.plain_candle_step_ms
    );
    println!(
        "  our gradient step               {:>8.3}  {:>6.2}   (goal <= {} ms)",
        l.gradient_step_ms, report.gradient_step_ratio_to_plain, report.gradient_step_goal_ms
    );
    println!("  one action                      {:>8.4}", l.action_ms);
    if l.threads > 1 {
        println!(
            "  (candle used {} threads; RAYON_NUM_THREADS=1 was faster here)",
            l.threads
        );
    }
    println!(
        "  one replay sample of 128        {:>8.4}",
        l.replay_sample_ms
    );
    println!(
        "epoch, {days} days ({} steps)          seconds   ratio",
        report.steps
    );
    println!("  plant alone                     {plant_alone_s:>8.2}    1.00");
    println!(
        "  schedule through the swarm      {schedule_swarm_s:>8.2}  {:>6.2}",
        schedule_swarm_s / plant_alone_s
    );
    println!(
        "  DQN training through the swarm  {dqn_swarm_s:>8.2}  {:>6.2}",
        report.ratio_to_plant_alone
    );
    println!(
        "  a year's epoch, extrapolated    {:>8.0}           (goal <= {} s)",
        report.year_epoch_s_extrapolated, report.year_epoch_goal_s
    );
    let p = &report.in_process;
    println!("in process, same days             seconds   ratio   policy flips");
    for (name, run) in [
        ("schedule", &p.schedule),
        ("DQN acting, no learning", &p.dqn_acting),
        ("DQN training", &p.dqn_training),
    ] {
        println!(
            "  {name:<31} {:>8.2}  {:>6.2}   {:>12}",
            run.seconds,
            run.seconds / p.schedule.seconds,
            run.policy_flips
        );
    }
    println!(
        "  a year's epoch, extrapolated    {:>8.0}           (goal <= {} s)",
        report.year_epoch_in_process_s_extrapolated, report.year_epoch_goal_s
    );
    Ok(())
}

#[derive(Debug, Serialize)]
struct ControllerCost {
    controller: String,
    decide_p50_us: f64,
    decide_p99_us: f64,
    learn_p50_us: f64,
    /// decide + learn over a 105,120-step year, s.
    year_s: f64,
}

fn controllers(end: MonthDay, out: &std::path::Path, json: bool) -> Result<()> {
    let scenario = until(end);
    let _ = std::fs::remove_dir_all(out);
    let mut made = Vec::new();
    for kind in ["schedule", "pid", "mpc", "maddpg", "dqn"] {
        made.extend(ControllerSpec::of_kind(kind)?.build(None)?);
    }
    eprintln!(
        "bench: {} days of plan A, each controller driving the plant in-process (no bus)",
        scenario.run_period.days()
    );
    let mut runs = Vec::new();
    for controller in made {
        let name = controller.name().to_string();
        let swarm = vavswarm_swarm::SwarmFile {
            name: format!("bench-{name}"),
            scenario: scenario.clone(),
            ..toml::from_str("")?
        };
        let dir = out.join(&name);
        std::fs::create_dir_all(&dir)?;
        let t = Instant::now();
        let outcome = vavswarm_node::direct::run_controller(
            &swarm,
            &dir,
            Some(controller),
            false,
            Default::default(),
        )?;
        eprintln!("  {name:<10} {:.1} s", t.elapsed().as_secs_f64());
        runs.extend(outcome.controller);
    }
    let quantile = |v: &mut Vec<f64>, q: f64| {
        v.sort_by(f64::total_cmp);
        vavswarm_run::percentile(v, q).unwrap_or(f64::NAN)
    };
    let costs: Vec<ControllerCost> = runs
        .into_iter()
        .map(|(controller, mut decide_us, mut learn_us)| {
            let n = decide_us.len().max(1) as f64;
            let mean = (decide_us.iter().sum::<f64>() + learn_us.iter().sum::<f64>()) / n;
            ControllerCost {
                controller: controller.name().to_string(),
                decide_p50_us: quantile(&mut decide_us, 0.5),
                decide_p99_us: quantile(&mut decide_us, 0.99),
                learn_p50_us: quantile(&mut learn_us, 0.5),
                year_s: mean * YEAR_STEPS / 1e6,
            }
        })
        .collect();
    write_json(&out.join("bench-controllers.json"), &costs)?;
    if json {
        return print_json(&costs);
    }
    println!(
        "{:<10} {:>12} {:>12} {:>12} {:>10}",
        "controller", "decide p50", "decide p99", "learn p50", "year (s)"
    );
    for c in &costs {
        println!(
            "{:<10} {:>10.1}us {:>10.1}us {:>10.1}us {:>10.1}",
            c.controller, c.decide_p50_us, c.decide_p99_us, c.learn_p50_us, c.year_s
        );
    }
    println!("a 5-minute step is 300,000,000 us of real time; the paper's MPC took 66 min a year");
    Ok(())
}
