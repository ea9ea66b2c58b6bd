//! `vavswarm bench bus`: the lock-step round's messages alone, on the swarm's own bus code
//! and node loop, with no EnergyPlus, no zone logic, no controller logic and no recorder.
//! The benchmark process plays the plant; one process per zone (six, as in the swarm, unless
//! `--zones` says otherwise) and one controller process only answer. What it measures is the floor under the swarm's round on this machine: no
//! node can make its round shorter than the messages it must wait for.
//!
//! Two patterns, on each bus:
//! - one hop there and back: a command to zone 0, its actuation back (two processes);
//! - the round: the site and each zone's sensors out, the zones' states to the controller,
//!   its commands to the zones, their actuations back, as in every step of the swarm.

use std::net::Ipv4Addr;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use serde::{Deserialize, Serialize};
use vavswarm_proto::Topic;
use vavswarm_proto::v1::{
    ComfortPolicy, EpisodeControl, Header, SiteObservation, ZoneActuation, ZoneCommand,
    ZoneSensors, ZoneState, episode_control, zone_command,
};

use vavswarm_node::bus::{self, Bus, Incoming, MeshPeer};
use vavswarm_node::{Link, next_event, wait_for_nodes};
use vavswarm_run::console::count_progress;
use vavswarm_run::{percentile, print_json, write_json};
use vavswarm_security::Role as SecurityRole;
use vavswarm_security::acl::Identity;
use vavswarm_security::certs::Layout;
use vavswarm_security::zenoh_tls::TlsFiles;
use vavswarm_swarm::{BusConfig, BusMode};

/// How long the bench waits for its answering processes to come alive, and they for their
/// link (host b's router may still be starting): the swarm's `timeouts.startup_s` doubled,
/// as a margin for a machine whose cores are busy with other work.
const STARTUP: Duration = Duration::from_secs(60);

/// How long one answer may take before the benchmark gives up on a node.
const ANSWER_WITHIN: Duration = Duration::from_secs(5);
/// How long a warm-up exchange waits before it sends its step again.
const RESEND: Duration = Duration::from_millis(200);
/// Rounds run before any is timed, while zenoh settles its routes.
const WARM_UP: u64 = 500;

/// The swarm's default transport (loopback host, low-latency setting), which every session of
/// the bench uses.
fn transport() -> BusConfig {
    BusConfig::default()
}

/// An endpoint on the bench's host.
fn endpoint(port: u16) -> String {
    format!("tcp/{}:{port}", transport().host)
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum EchoRole {
    Zone,
    Controller,
}

/// `vavswarm bench echo`: one answering process of `vavswarm bench bus`.
#[derive(Args, Debug)]
pub(crate) struct EchoArgs {
    #[arg(value_enum)]
    role: EchoRole,
    #[arg(long)]
    run_id: String,
    /// The zone index (zones only).
    #[arg(long, default_value_t = 0)]
    zone: u32,
    /// How many zones there are (the controller waits for all their states).
    #[arg(long, default_value_t = 6)]
    zones: u32,
    #[arg(long)]
    endpoint: Option<String>,
    #[arg(long)]
    listen: Option<MeshPeer>,
    #[arg(long)]
    peer: Vec<MeshPeer>,
    /// TLS with host `--host`'s certificate of this role, from this folder (`--hosts`).
    #[arg(long)]
    certs: Option<PathBuf>,
    #[arg(long)]
    host: Option<String>,
}

/// The router port of each host of `--hosts` (each host a namespace of its own).
const PORT: u16 = 7447;

/// `--hosts`: how one measurement across two hosts is run. The bench starts itself inside
/// host a's namespace with these (hidden) flags; there it plays the plant beside host a's
/// router, and starts host b's router, zones and controller in host b's namespace.
#[derive(Args, Debug, Default)]
pub(crate) struct AcrossArgs {
    #[arg(long, hide = true)]
    across_b_namespace: Option<String>,
    #[arg(long, hide = true)]
    across_a: Option<Ipv4Addr>,
    #[arg(long, hide = true)]
    across_b: Option<Ipv4Addr>,
    /// The certificates of hosts a and b: TLS and the access control; none: plain TCP.
    #[arg(long, hide = true)]
    across_certs: Option<PathBuf>,
}

impl AcrossArgs {
    /// Host a's part, when the flags say this process is it.
    pub(crate) fn host_a(&self) -> Option<HostA> {
        Some(HostA {
            b_namespace: self.across_b_namespace.clone()?,
            a: self.across_a?,
            b: self.across_b?,
            certs: self.across_certs.clone(),
        })
    }
}

/// One measurement across hosts a (the plant and its router, this process) and b (a router
/// of its own, the zones and the controller), in their namespaces.
#[derive(Debug, Clone)]
pub(crate) struct HostA {
    b_namespace: String,
    a: Ipv4Addr,
    b: Ipv4Addr,
    certs: Option<PathBuf>,
}

impl HostA {
    fn endpoint(&self, address: Ipv4Addr) -> String {
        let protocol = if self.certs.is_some() { "tls" } else { "tcp" };
        format!("{protocol}/{address}:{PORT}")
    }

    fn tls(&self, host: &str, role: SecurityRole) -> Option<TlsFiles> {
        let certs = self.certs.as_ref()?;
        Some(TlsFiles::in_layout(&Layout::new(certs), host, role))
    }

    fn label(&self) -> &'static str {
        match self.certs {
            Some(_) => "two hosts (veth), TLS + access control",
            None => "two hosts (veth), plain TCP",
        }
    }

    /// Who is who for the access control: the bench's plant session is host a's router's
    /// (it also commands zone 0 for the hop, which only a router may besides the controller).
    fn identities() -> Vec<(SecurityRole, &'static str)> {
        vec![
            (SecurityRole::Router, "a"),
            (SecurityRole::Router, "b"),
            (SecurityRole::Zone, "b"),
            (SecurityRole::Controller, "b"),
        ]
    }
}

/// Host b's router: a `vavswarm bench zenoh-probe` in host b's namespace, linked to host a's; it
/// ends when dropped.
struct RouterB {
    child: Child,
}

impl RouterB {
    fn start(across: &HostA, run_id: &str, logs: &Path) -> Result<RouterB> {
        let mut args: Vec<String> = [
            "bench",
            "zenoh-probe",
            "--mode",
            "router",
            "--listen",
            &across.endpoint(across.b),
            "--connect",
            &across.endpoint(across.a),
        ]
        .map(String::from)
        .to_vec();
        if transport().low_latency {
            args.push("--low-latency".into());
        }
        match &across.certs {
            Some(certs) => {
                args.extend(["--certs".into(), certs.display().to_string()]);
                args.extend(
                    ["--host", "b", "--role", "router", "--acl-run", run_id].map(String::from),
                );
                for (role, host) in HostA::identities() {
                    args.extend([
                        "--allow-cn".to_string(),
                        format!(
                            "{}={}",
                            role.name(),
                            vavswarm_security::common_name(role, host)
                        ),
                    ]);
                }
            }
            None => args.push("--insecure".into()),
        }
        let log = std::fs::File::create(logs.join("router-b.log"))?;
        let child =
            vavswarm_launcher::node_command_in(Some(&across.b_namespace), "router-b", &args)?
                .stdin(Stdio::piped())
                .stdout(Stdio::from(log.try_clone()?))
                .stderr(Stdio::from(log))
                .spawn()
                .context("cannot start host b's router")?;
        Ok(RouterB { child })
    }
}

impl Drop for RouterB {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One answering process: a zone turns sensors into a state and a command into an
/// actuation; the controller answers the site and every zone's state of a step with one
/// command per zone. Each waits with the swarm nodes' own `next_event`.
pub(crate) fn echo(args: EchoArgs) -> Result<()> {
    vavswarm_node::exit_with_parent();
    let role = match args.role {
        EchoRole::Zone => SecurityRole::Zone,
        EchoRole::Controller => SecurityRole::Controller,
    };
    let tls = match (&args.certs, &args.host) {
        (Some(certs), Some(host)) => Some(TlsFiles::in_layout(&Layout::new(certs), host, role)),
        _ => None,
    };
    let link = Link::from_flags(
        args.endpoint.as_ref(),
        args.listen.as_ref(),
        &args.peer,
        tls,
    )?;
    let mut bus = link.connect(&args.run_id, transport().low_latency, STARTUP)?;
    let (tx, events) = std::sync::mpsc::channel();
    let name = match args.role {
        EchoRole::Zone => {
            let zone = args.zone;
            bus.subscribe(&bus.keys.key(&Topic::ZoneSensors(zone)), tx.clone())?;
            bus.subscribe(&bus.keys.key(&Topic::ZoneCommand(zone)), tx.clone())?;
            format!("zone-{zone}")
        }
        EchoRole::Controller => {
            bus.subscribe(&bus.keys.key(&Topic::Site), tx.clone())?;
            bus.subscribe(&bus.keys.all_zones("state"), tx.clone())?;
            "controller".to_string()
        }
    };
    bus.subscribe(&bus.keys.key(&Topic::Episode), tx)?;
    bus.declare_alive(&name)?;
    let mut gathering = Gathering::new(0, args.zones);
    loop {
        let event = match next_event(&events, Duration::from_secs(600)) {
            Ok(event) => event,
            Err(_) => bail!("{name}: nothing heard for 10 minutes"),
        };
        match event {
            Incoming::Sensors(zone, sensors) => {
                let state = ZoneState {
                    header: sensors.header,
                    zone,
                    temperature_c: sensors.temperature_c,
                    rh_pct: sensors.rh_pct,
                    ..Default::default()
                };
                bus.put(&Topic::ZoneState(zone), &state)?;
            }
            Incoming::Command(zone, command) => {
                let actuation = ZoneActuation {
                    header: command.header,
                    zone,
                    heating_setpoint_c: 21.7,
                    cooling_setpoint_c: 23.3,
                    ..Default::default()
                };
                bus.put(&Topic::ZoneActuation(zone), &actuation)?;
            }
            Incoming::Site(site) => {
                gathering.of_step(step_of(&site.header)).site = true;
                gathering.answer_if_complete(&bus)?;
            }
            Incoming::State(zone, state) if zone < args.zones => {
                gathering.of_step(step_of(&state.header)).states[zone as usize] = true;
                gathering.answer_if_complete(&bus)?;
            }
            Incoming::Episode(e) if e.kind() == episode_control::Kind::Stop => return Ok(()),
            _ => {}
        }
    }
}

/// `--hosts`: the router bus between two hosts that are network namespaces, over plain TCP,
/// then over TLS with the access control; each measured by this executable started inside
/// host a's namespace.
fn across_hosts(zones: u32, hops: u64, rounds: u64, out: &Path) -> Result<Vec<BusRun>> {
    let (net, layout) = super::two_hosts(out)?;
    let (a, b) = (net.host(0), net.host(1));
    let mut runs = Vec::new();
    for tls in [false, true] {
        let name = if tls { "hosts-tls" } else { "hosts-tcp" };
        let logs = out.join(name);
        std::fs::create_dir_all(&logs)?;
        let mut command = a.command(std::env::current_exe()?);
        command
            .args(["bench", "bus", "--zones", &zones.to_string()])
            .args(["--hops", &hops.to_string(), "--rounds", &rounds.to_string()])
            .arg("--out")
            .arg(&logs)
            .args(["--across-b-namespace", b.namespace()])
            .args(["--across-a", &a.address().to_string()])
            .args(["--across-b", &b.address().to_string()]);
        if tls {
            command.arg("--across-certs").arg(layout.root());
        }
        let output = command
            .stderr(Stdio::inherit())
            .output()
            .context("cannot start the bench inside host a's namespace")?;
        if !output.status.success() {
            bail!(
                "the bench across hosts ({name}) failed: node logs in {}",
                logs.display()
            );
        }
        let run: BusRun = serde_json::from_slice(&output.stdout)
            .with_context(|| format!("the bench across hosts ({name}) printed no report"))?;
        eprintln!(
            "  {:<6} hop p50 {:.0} us, round p50 {:.0} us ({})",
            "router", run.hop_there_and_back.p50_us, run.round.p50_us, run.link
        );
        runs.push(run);
    }
    Ok(runs)
}

/// Host a's part of `--hosts`, inside its namespace: one measurement, its report on stdout.
pub(crate) fn run_host_a(
    across: &HostA,
    zones: u32,
    hops: u64,
    rounds: u64,
    out: &Path,
) -> Result<()> {
    std::fs::create_dir_all(out)?;
    let run = measure(BusMode::Router, zones, hops, rounds, out, Some(across))?;
    print_json(&run)
}

fn step_of(header: &Option<Header>) -> u64 {
    header.as_ref().map_or(u64::MAX, |h| h.step)
}

/// The controller's step being gathered, and what of it has come: the site, and the states
/// by zone.
struct Gathering {
    step: u64,
    site: bool,
    states: Vec<bool>,
}

impl Gathering {
    fn new(step: u64, zones: u32) -> Gathering {
        Gathering {
            step,
            site: false,
            states: vec![false; zones as usize],
        }
    }

    /// Itself, started afresh if `step` is another step.
    fn of_step(&mut self, step: u64) -> &mut Gathering {
        if step != self.step {
            *self = Gathering::new(step, self.states.len() as u32);
        }
        self
    }

    /// The controller's commands, one per zone, once the site and every state have come.
    fn answer_if_complete(&mut self, bus: &Bus) -> Result<()> {
        if !self.site || !self.states.iter().all(|&s| s) {
            return Ok(());
        }
        for zone in 0..self.states.len() as u32 {
            let command = ZoneCommand {
                header: Some(header(bus, self.step)),
                zone,
                command: Some(zone_command::Command::Policy(ComfortPolicy::On as i32)),
                controller: "bench".into(),
            };
            bus.put(&Topic::ZoneCommand(zone), &command)?;
        }
        // Answered once: nothing that comes late for this step asks for more.
        self.site = false;
        Ok(())
    }
}

fn header(bus: &Bus, step: u64) -> Header {
    Header {
        run_id: bus.keys.run_id().to_string(),
        episode: 1,
        step,
        sim_hours: step as f64 / 12.0,
    }
}

/// The answering processes of one bench, stopped (and reaped) when dropped.
struct Echoes {
    children: Vec<(String, Child)>,
}

impl Drop for Echoes {
    fn drop(&mut self) {
        for (_, child) in &mut self.children {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

impl Echoes {
    /// Starts the controller, then the zones, as the launcher orders them: each links to
    /// `first` (the benchmark's own peer, or the router) and, in a mesh, to every one before
    /// it.
    fn start(
        bus: BusMode,
        zones: u32,
        run_id: &str,
        first: &MeshPeer,
        logs: &Path,
        across: Option<&HostA>,
    ) -> Result<Echoes> {
        let mut roles = vec![("controller".to_string(), "controller", 0)];
        roles.extend((0..zones).map(|i| (format!("zone-{i}"), "zone", i)));
        let listens: Vec<MeshPeer> = match bus {
            BusMode::Mesh => bus::mesh_nodes(&transport().host, MeshPeer::ids(roles.len()))?,
            BusMode::Router => Vec::new(),
        };
        let mut echoes = Echoes {
            children: Vec::new(),
        };
        for (index, (name, role, zone)) in roles.into_iter().enumerate() {
            let mut args = vec![
                "bench".to_string(),
                "echo".to_string(),
                role.to_string(),
                "--run-id".into(),
                run_id.to_string(),
                "--zone".into(),
                zone.to_string(),
                "--zones".into(),
                zones.to_string(),
            ];
            match (bus, across) {
                (BusMode::Mesh, _) => args.extend(bus::mesh_flags(first, &listens, index)),
                (BusMode::Router, None) => {
                    args.extend(["--endpoint".to_string(), first.endpoint.clone()])
                }
                (BusMode::Router, Some(across)) => {
                    args.extend(["--endpoint".to_string(), across.endpoint(across.b)]);
                    if let Some(certs) = &across.certs {
                        args.extend(["--certs".into(), certs.display().to_string()]);
                        args.extend(["--host".to_string(), "b".into()]);
                    }
                }
            }
            let log = std::fs::File::create(logs.join(format!("{name}.log")))?;
            let namespace = across.map(|a| a.b_namespace.as_str());
            let child = vavswarm_launcher::node_command_in(namespace, &name, &args)?
                .stdout(Stdio::from(log.try_clone()?))
                .stderr(Stdio::from(log))
                .spawn()
                .with_context(|| format!("cannot start the bench's {name}"))?;
            echoes.children.push((name, child));
        }
        Ok(echoes)
    }

    fn names(&self) -> Vec<String> {
        self.children.iter().map(|(name, _)| name.clone()).collect()
    }
}

/// The benchmark's side: the plant's publishing and waiting, timed as the plant times its
/// barrier wait (from its last put to the last actuation).
struct Plant {
    bus: Bus,
    events: Receiver<Incoming>,
    zones: u32,
    step: u64,
}

/// What the plant sends out and waits to hear back.
#[derive(Clone, Copy)]
enum Exchange {
    /// A command to zone 0, its actuation back.
    Hop,
    /// The site and every zone's sensors out, every zone's actuation back.
    Round,
}

impl Plant {
    /// One exchange of the next step. Seconds from the plant's last put to the last
    /// actuation. While warming up, a step that gets no full answer within `RESEND` is sent
    /// again (zenoh may still be settling its routes); a timed one must be answered.
    fn exchange(&mut self, what: Exchange, warming_up: bool) -> Result<f64> {
        self.step += 1;
        let zones: Vec<u32> = match what {
            Exchange::Hop => vec![0],
            Exchange::Round => (0..self.zones).collect(),
        };
        let mut missing = zones.clone();
        let started = Instant::now();
        let mut sent = self.send(what)?;
        while !missing.is_empty() {
            let wait = if warming_up { RESEND } else { ANSWER_WITHIN };
            match next_event(&self.events, wait.saturating_sub(sent.elapsed())) {
                Ok(Incoming::Actuation(zone, a)) if step_of(&a.header) == self.step => {
                    missing.retain(|&z| z != zone);
                }
                Ok(_) => {}
                Err(RecvTimeoutError::Timeout)
                    if warming_up && started.elapsed() < ANSWER_WITHIN =>
                {
                    sent = self.send(what)?;
                }
                Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => bail!(
                    "no actuation of step {} from zones {missing:?} within {} s (see the logs of the bench's nodes)",
                    self.step,
                    ANSWER_WITHIN.as_secs()
                ),
            }
        }
        Ok(sent.elapsed().as_secs_f64())
    }

    /// Puts the current step's messages of `what`; returns when the last was put.
    fn send(&self, what: Exchange) -> Result<Instant> {
        let header = Some(header(&self.bus, self.step));
        match what {
            Exchange::Hop => {
                let command = ZoneCommand {
                    header,
                    zone: 0,
                    command: Some(zone_command::Command::Policy(ComfortPolicy::On as i32)),
                    controller: "bench".into(),
                };
                self.bus.put(&Topic::ZoneCommand(0), &command)?;
            }
            Exchange::Round => {
                let site = SiteObservation {
                    header: header.clone(),
                    outdoor_drybulb_c: 5.0,
                    outdoor_rh_pct: 60.0,
                    working_hours: true,
                    zone_count: self.zones,
                    ..Default::default()
                };
                self.bus.put(&Topic::Site, &site)?;
                for zone in 0..self.zones {
                    let sensors = ZoneSensors {
                        header: header.clone(),
                        zone,
                        temperature_c: 22.0,
                        rh_pct: 40.0,
                        heating_setpoint_c: 21.7,
                        cooling_setpoint_c: 23.3,
                        ..Default::default()
                    };
                    self.bus.put(&Topic::ZoneSensors(zone), &sensors)?;
                }
            }
        }
        Ok(Instant::now())
    }

    fn stop(&self) -> Result<()> {
        let stop = EpisodeControl {
            header: Some(header(&self.bus, self.step)),
            kind: episode_control::Kind::Stop as i32,
            reason: "bench over".into(),
            total_steps: self.step,
        };
        self.bus.put(&Topic::Episode, &stop)
    }
}

/// p50 and p99 of waits in seconds, in µs.
#[derive(Debug, Serialize, Deserialize)]
pub(crate) struct Waits {
    pub count: usize,
    pub p50_us: f64,
    pub p99_us: f64,
}

impl Waits {
    fn of(mut seconds: Vec<f64>) -> Waits {
        seconds.sort_by(f64::total_cmp);
        let us = |q| percentile(&seconds, q).unwrap_or(f64::NAN) * 1e6;
        Waits {
            count: seconds.len(),
            p50_us: us(0.5),
            p99_us: us(0.99),
        }
    }
}

#[derive(Debug, Serialize, Deserialize)]
struct BusRun {
    bus: BusMode,
    /// Where the messages go: loopback on one host, or between two hosts.
    link: String,
    zones: u32,
    /// A command to one zone and its actuation back.
    hop_there_and_back: Waits,
    /// The swarm's round: site and sensors out, states, commands, actuations back.
    round: Waits,
}

#[derive(Debug, Serialize)]
struct BusBench {
    goal_round_p50_us: f64,
    runs: Vec<BusRun>,
}

/// The two patterns on one bus: `hops` pings, then `rounds` rounds, after a warm-up.
fn measure(
    bus_mode: BusMode,
    zones: u32,
    hops: u64,
    rounds: u64,
    logs: &Path,
    across: Option<&HostA>,
) -> Result<BusRun> {
    let run_id = format!("bench-bus-{:x}", bus::launch_seed() & 0xffff_ffff);
    let low_latency = transport().low_latency;
    let ports = bus::free_listen_ports(&transport().host, 1)?;
    let mut ids = MeshPeer::ids(1);
    let first = MeshPeer {
        id: ids.remove(0),
        endpoint: endpoint(ports[0]),
    };
    // The router, or the plant's own peer: in the swarm the plant is a peer of its own and
    // the launcher another, here they are one (a floor may leave out a process).
    let mut router_b = None;
    let (_router, mut plant_bus) = match (bus_mode, across) {
        (BusMode::Mesh, _) => (
            None,
            Bus::attach(bus::start_mesh_peer(&first, low_latency)?, &run_id)?,
        ),
        (BusMode::Router, None) => {
            let router = bus::start_router(&first.endpoint, low_latency)?;
            let plant = Bus::connect(&first.endpoint, &run_id, low_latency, None)?;
            (Some(router), plant)
        }
        (BusMode::Router, Some(across)) => {
            let endpoint = across.endpoint(across.a);
            let tls = across.tls("a", SecurityRole::Router);
            let guard = tls.clone().map(|tls| bus::RouterGuard {
                tls,
                access: Some((
                    run_id.clone(),
                    HostA::identities()
                        .into_iter()
                        .map(|(role, host)| Identity::certificate(role, host))
                        .collect(),
                )),
            });
            let router = bus::start_linked_router(&endpoint, &[], low_latency, guard.as_ref())?;
            router_b = Some(RouterB::start(across, &run_id, logs)?);
            let plant = Bus::connect(&endpoint, &run_id, low_latency, tls.as_ref())?;
            (Some(router), plant)
        }
    };
    let (tx, events) = std::sync::mpsc::channel();
    plant_bus.subscribe(&plant_bus.keys.all_zones("actuation"), tx.clone())?;
    plant_bus.watch_alive(tx)?;
    let mut echoes = Echoes::start(bus_mode, zones, &run_id, &first, logs, across)?;
    wait_for_nodes(
        &events,
        &echoes.names(),
        STARTUP,
        &mut vavswarm_node::Presence::default(),
        &|n| n.to_string(),
    )?;
    let mut plant = Plant {
        bus: plant_bus,
        events,
        zones,
        step: 0,
    };
    let label = format!("{bus_mode:?} bus").to_lowercase();
    let progress = count_progress(WARM_UP * 2 + hops + rounds, "exchange", &label, true);
    for _ in 0..WARM_UP {
        plant.exchange(Exchange::Hop, true)?;
        plant.exchange(Exchange::Round, true)?;
        progress.inc(2);
    }
    let mut waits = Vec::new();
    for _ in 0..hops {
        waits.push(plant.exchange(Exchange::Hop, false)?);
        progress.inc(1);
    }
    let hop = Waits::of(std::mem::take(&mut waits));
    for _ in 0..rounds {
        waits.push(plant.exchange(Exchange::Round, false)?);
        progress.inc(1);
    }
    progress.finish_and_clear();
    plant.stop()?;
    let ended = Instant::now() + Duration::from_secs(5);
    for (_, child) in &mut echoes.children {
        while child.try_wait()?.is_none() && Instant::now() < ended {
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    drop(router_b);
    Ok(BusRun {
        bus: bus_mode,
        link: across.map_or("loopback", HostA::label).to_string(),
        zones,
        hop_there_and_back: hop,
        round: Waits::of(waits),
    })
}

pub(crate) fn run(
    zones: u32,
    hops: u64,
    rounds: u64,
    hosts: bool,
    out: &Path,
    json: bool,
) -> Result<()> {
    if zones == 0 {
        bail!("--zones must be at least 1");
    }
    std::fs::create_dir_all(out)
        .with_context(|| format!("cannot create the bench folder {}", out.display()))?;
    eprintln!(
        "bench: the swarm's messages alone, {zones} zones, {hops} hops and {rounds} rounds on each bus, no EnergyPlus"
    );
    let mut runs = Vec::new();
    for bus_mode in [BusMode::Mesh, BusMode::Router] {
        let name = format!("{bus_mode:?}").to_lowercase();
        let logs: PathBuf = out.join(&name);
        std::fs::create_dir_all(&logs)?;
        let run = measure(bus_mode, zones, hops, rounds, &logs, None).with_context(|| {
            format!(
                "the {name} bus's bench failed (node logs in {})",
                logs.display()
            )
        })?;
        eprintln!(
            "  {name:<6} hop p50 {:.0} us, round p50 {:.0} us",
            run.hop_there_and_back.p50_us, run.round.p50_us
        );
        runs.push(run);
    }
    if hosts {
        runs.extend(across_hosts(zones, hops, rounds, out)?);
    }
    let report = BusBench {
        goal_round_p50_us: crate::ROUND_P50_GOAL_US,
        runs,
    };
    write_json(&out.join("bench-bus.json"), &report)?;
    if json {
        return print_json(&report);
    }
    let mut lines = Vec::new();
    for run in &report.runs {
        let bus = match run.link.as_str() {
            "loopback" => format!("{:?}", run.bus).to_lowercase(),
            link => format!("router, {link}"),
        };
        for (what, waits) in [
            ("one hop there and back", &run.hop_there_and_back),
            ("lock-step round", &run.round),
        ] {
            lines.push((format!("{bus}, {} zones: {what}", run.zones), waits));
        }
    }
    let title = "messages only (no engine, no logic)";
    let width = lines
        .iter()
        .map(|(name, _)| name.chars().count())
        .chain([title.len()])
        .max()
        .unwrap_or_default();
    println!("{title:<width$} {:>9} {:>9}", "p50 (us)", "p99 (us)");
    for (name, waits) in lines {
        println!("{name:<width$} {:>9.0} {:>9.0}", waits.p50_us, waits.p99_us);
    }
    println!(
        "goal for the swarm's round: p50 <= {:.0} us",
        report.goal_round_p50_us
    );
    Ok(())
}
