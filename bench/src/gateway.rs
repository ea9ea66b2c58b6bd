//! `vavswarm bench gateway`: the gateway zones' own costs against the emulator, beside the
//! simulated swarm's round in the same run.
//!
//! - **poll**: one poll of a zone's device, request to decoded readings (every gateway zone,
//!   over the whole run; `zone-<i>/gateway.json`);
//! - **write**: one command to a device whose set points changed, the writes and their
//!   read-back;
//! - **round**: the stepper's wait from publishing a step's sensors to holding every zone's
//!   actuation (state, controller, command, actuation: `plant.json`), for the gateway swarm
//!   (the site node) and for the simulated swarm (the plant) over the same day.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use serde::Serialize;

use vavswarm_launcher::emulate::{Emulator, EmulatorOptions, loopback_swarm, write_point_maps};
use vavswarm_run::{print_json, write_json};
use vavswarm_swarm::controllers::ControllerSpec;
use vavswarm_swarm::{BusMode, SwarmFile};

/// p50 and p99, µs.
#[derive(Debug, Clone, Copy, Serialize)]
struct Quantiles {
    p50_us: f64,
    p99_us: f64,
}

#[derive(Debug, Serialize)]
struct GatewayBench {
    protocol: String,
    steps: u64,
    speed: f64,
    /// Pooled over the zones: the median of their p50s, the largest of their p99s.
    poll: Quantiles,
    write: Quantiles,
    gateway_round: Quantiles,
    simulated_round: Quantiles,
    /// `gateway_round.p50 / simulated_round.p50`.
    round_ratio: f64,
}

use vavswarm_run::read_json;

fn round_of(run: &Path) -> Result<Quantiles> {
    let plant = vavswarm_run::PlantReport::read(run)?;
    Ok(Quantiles {
        p50_us: plant.barrier_wait_p50_us,
        p99_us: plant.barrier_wait_p99_us,
    })
}

/// The zones' `what` quantiles pooled: median p50, largest p99.
fn pooled(run: &Path, zones: u32, what: &str) -> Result<Quantiles> {
    let (mut p50s, mut p99) = (Vec::new(), f64::NAN);
    for i in 0..zones {
        let gw = read_json(&run.join(format!("zone-{i}")).join("gateway.json"))?;
        if let Some(p50) = gw[what]["p50"].as_f64() {
            p50s.push(p50);
        }
        if let Some(q) = gw[what]["p99"].as_f64() {
            p99 = if p99.is_nan() { q } else { p99.max(q) };
        }
    }
    p50s.sort_by(f64::total_cmp);
    Ok(Quantiles {
        p50_us: vavswarm_run::percentile(&p50s, 0.5).unwrap_or(f64::NAN),
        p99_us: p99,
    })
}

fn launch(swarm: &Path, out: &Path) -> Result<()> {
    let output = Command::new(std::env::current_exe()?)
        .args(["launch", "--quiet", "--json", "--out"])
        .arg(out)
        .arg(swarm)
        .output()
        .context("cannot run vavswarm launch")?;
    if !output.status.success() {
        bail!(
            "the swarm in {} did not complete: {}",
            out.display(),
            String::from_utf8_lossy(&output.stderr)
        );
    }
    Ok(())
}

/// Runs the bench: `steps` steps through `protocol` gateways against the emulator at `speed`,
/// then the same day through the simulated swarm.
pub(crate) fn run(protocol: &str, steps: u64, speed: f64, out: &Path, json: bool) -> Result<()> {
    if !matches!(protocol, "bacnet" | "modbus") {
        bail!("--protocol {protocol:?}: use bacnet or modbus");
    }
    // The swarm file names its point maps by path: absolute, or `--out runs/x` would name
    // `runs/x/points` from inside `runs/x`.
    let out = &vavswarm_run::absolute(out)?;
    let _ = std::fs::remove_dir_all(out);
    std::fs::create_dir_all(out)?;
    let points = out.join("points");
    write_point_maps(&points)?;
    let text = loopback_swarm(
        "bench-gateway",
        protocol,
        &points,
        "kind = \"schedule\"",
        "",
    )?
    // The episode ends after `steps` steps of the emulator's day.
    .replacen(
        "clock = \"device\"\n",
        &format!("clock = \"device\"\nsteps = {steps}\n"),
        1,
    );
    let file = out.join("gateway.toml");
    std::fs::write(&file, &text)?;
    let swarm = SwarmFile::load(&file)?;
    eprintln!(
        "bench: {steps} steps through {protocol} gateways against the emulator at {speed}x, then the simulated swarm's day"
    );
    let emulator = Emulator::start(
        &swarm,
        EmulatorOptions {
            speed,
            wait_for_clients: Some(Duration::from_secs(120)),
            out_dir: out.join("emulator"),
        },
    )?;
    let gateway_run = out.join("gateway");
    launch(&file, &gateway_run)?;
    emulator.shutdown();

    let simulated = SwarmFile {
        name: "bench-simulated".into(),
        scenario: swarm.scenario.clone(),
        controller: vavswarm_swarm::ControllerSection::of(ControllerSpec::default()),
        bus: vavswarm_swarm::BusConfig {
            mode: Some(BusMode::Router),
            ..Default::default()
        },
        ..toml::from_str("")?
    };
    let simulated_file = out.join("simulated.toml");
    std::fs::write(&simulated_file, toml::to_string_pretty(&simulated)?)?;
    let simulated_run = out.join("simulated");
    launch(&simulated_file, &simulated_run)?;

    let gateway_round = round_of(&gateway_run)?;
    let simulated_round = round_of(&simulated_run)?;
    let report = GatewayBench {
        protocol: protocol.to_string(),
        steps,
        speed,
        poll: pooled(&gateway_run, swarm.zones.count, "poll_us")?,
        write: pooled(&gateway_run, swarm.zones.count, "write_us")?,
        gateway_round,
        simulated_round,
        round_ratio: gateway_round.p50_us / simulated_round.p50_us,
    };
    write_json(&out.join("bench-gateway.json"), &report)?;
    if json {
        return print_json(&report);
    }
    println!("{:<44} {:>10} {:>10}", "", "p50 (us)", "p99 (us)");
    let row = |name: &str, q: &Quantiles| {
        println!("{name:<44} {:>10.0} {:>10.0}", q.p50_us, q.p99_us);
    };
    row(&format!("poll of a {protocol} device"), &report.poll);
    row("write of changed set points + read-back", &report.write);
    row("round, gateway swarm (site node)", &report.gateway_round);
    row("round, simulated swarm (plant)", &report.simulated_round);
    println!(
        "gateway round / simulated round (p50): {:.2}",
        report.round_ratio
    );
    Ok(())
}
