//! `vavswarm bench hosts`: the same swarm on one host's loopback and across two hosts that
//! are network namespaces on a bridge (veth pairs), over plain TCP and over TLS with the
//! access control, in one run: wall time and the lock-step round's p50/p99 as the plant
//! waits for it. Needs root and iproute2's `ip` (the namespaces are made and deleted here).

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::Serialize;
use vavswarm_plant::scenario::MonthDay;

use vavswarm_run::{print_json, write_json};
use vavswarm_swarm::{Host, SwarmFile};

/// Every router's port (each host is a namespace of its own).
const PORT: u16 = 7447;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Setup {
    Loopback,
    Plain,
    Tls,
}

impl Setup {
    fn label(self) -> &'static str {
        match self {
            Setup::Loopback => "one host, loopback",
            Setup::Plain => "two hosts (veth), plain TCP",
            Setup::Tls => "two hosts (veth), TLS + access control",
        }
    }

    fn folder(self) -> &'static str {
        match self {
            Setup::Loopback => "loopback",
            Setup::Plain => "hosts-tcp",
            Setup::Tls => "hosts-tls",
        }
    }
}

#[derive(Debug, Serialize)]
struct HostsRun {
    setup: &'static str,
    /// The coordinator's `vavswarm launch`, start to verdict.
    seconds: f64,
    ratio_to_loopback: f64,
    round_p50_us: f64,
    round_p99_us: f64,
}

#[derive(Debug, Serialize)]
struct HostsBench {
    days: u32,
    steps: u64,
    /// Host a: the plant, the recorder, zones 0-2; host b: the controller, zones 3-5.
    placement: &'static str,
    runs: Vec<HostsRun>,
}

pub(crate) fn run(end: MonthDay, out: &Path, json: bool) -> Result<()> {
    let scenario = super::until(end);
    let _ = std::fs::remove_dir_all(out);
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let out = std::path::absolute(out)?;
    let (net, layout) = super::two_hosts(&out)?;
    let (a, b) = (net.host(0), net.host(1));
    eprintln!(
        "bench: {} days of the baseline on one host, then across two network namespaces",
        scenario.run_period.days()
    );

    let mut runs: Vec<HostsRun> = Vec::new();
    let mut steps = 0;
    for setup in [Setup::Loopback, Setup::Plain, Setup::Tls] {
        let mut file = SwarmFile {
            name: "bench-hosts".into(),
            run_id: Some(format!("bench-hosts-{}", setup.folder())),
            scenario: scenario.clone(),
            ..toml::from_str("")?
        };
        if setup != Setup::Loopback {
            file.hosts = vec![
                Host {
                    name: "a".into(),
                    address: a.address().into(),
                    port: PORT,
                },
                Host {
                    name: "b".into(),
                    address: b.address().into(),
                    port: PORT,
                },
            ];
            file.placement.controller = Some("b".into());
            file.placement.zones.insert("3-5".into(), "b".into());
        }
        match setup {
            Setup::Loopback => {}
            Setup::Plain => file.bus.insecure = true,
            Setup::Tls => file.security.certs = Some(layout.root().to_path_buf()),
        }
        file.validate()?;
        let input = out.join(format!("{}.toml", setup.folder()));
        std::fs::write(&input, toml::to_string_pretty(&file)?)?;
        let run_dir = out.join(setup.folder());
        let exe = std::env::current_exe()?;
        let joined = match setup {
            Setup::Loopback => None,
            _ => Some(
                b.command(&exe)
                    .args(["join", "--quiet", "--host", "b", "--out"])
                    .arg(run_dir.with_extension("b"))
                    .arg(&input)
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped())
                    .spawn()
                    .context("cannot start vavswarm join in host b's namespace")?,
            ),
        };
        let mut launch = match setup {
            Setup::Loopback => Command::new(&exe),
            _ => a.command(&exe),
        };
        let t = Instant::now();
        let output = launch
            .args(["launch", "--quiet", "--json", "--out"])
            .arg(&run_dir)
            .arg(&input)
            .output()
            .context("cannot run vavswarm launch")?;
        let seconds = t.elapsed().as_secs_f64();
        if let Some(joined) = joined {
            let joined = joined.wait_with_output()?;
            if !joined.status.success() {
                bail!(
                    "host b's join failed ({}): {}",
                    setup.label(),
                    String::from_utf8_lossy(&joined.stderr)
                );
            }
        }
        if !output.status.success() {
            bail!(
                "the swarm failed ({}): {}",
                setup.label(),
                String::from_utf8_lossy(&output.stderr)
            );
        }
        let plant = vavswarm_run::PlantReport::read(&run_dir)?;
        steps = plant.steps;
        let loopback = runs.first().map_or(seconds, |r| r.seconds);
        let run = HostsRun {
            setup: setup.label(),
            seconds,
            ratio_to_loopback: seconds / loopback,
            round_p50_us: plant.barrier_wait_p50_us,
            round_p99_us: plant.barrier_wait_p99_us,
        };
        eprintln!("  {:<40} {:.2} s", run.setup, run.seconds);
        runs.push(run);
    }
    let report = HostsBench {
        days: scenario.run_period.days(),
        steps,
        placement: "a: plant, recorder, zones 0-2; b: controller, zones 3-5",
        runs,
    };
    write_json(&out.join("bench-hosts.json"), &report)?;
    if json {
        return print_json(&report);
    }
    println!(
        "{:<40} {:>9} {:>8} {:>10} {:>9}",
        "run", "seconds", "ratio", "round p50", "p99 (us)"
    );
    for run in &report.runs {
        println!(
            "{:<40} {:>9.2} {:>8.2} {:>10.0} {:>9.0}",
            run.setup, run.seconds, run.ratio_to_loopback, run.round_p50_us, run.round_p99_us
        );
    }
    println!("({})", report.placement);
    Ok(())
}
