//! `vavswarm launch`: starts a swarm from its swarm file — the zenoh router, then one OS
//! process per node — supervises it (restart policies, Ctrl-C), shows progress in simulated
//! days, and prints the KPIs the recorder computed from what crossed the bus.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use vavswarm_proto::Topic;
use vavswarm_proto::v1::{EpisodeControl, Header, episode_control};

use vavswarm_node::bus::{self, Bus, Incoming, MeshPeer};
use vavswarm_run::console::shows_on_console;
use vavswarm_run::{PlantReport, Summary};
use vavswarm_security::Role as SecurityRole;
use vavswarm_swarm::Role;
use vavswarm_swarm::{BusMode, Restart, SwarmFile};

#[derive(Args, Debug)]
pub struct LaunchArgs {
    /// The swarm file (docs/swarm.md).
    pub swarm: PathBuf,
    /// The run folder (default: runs/<run-id>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override the swarm file's run id.
    #[arg(long)]
    pub run_id: Option<String>,
    /// Show nothing of the nodes on the console, not even their warnings (everything they log
    /// still goes to their log files; `-v` shows all of it on the console too).
    #[arg(long)]
    pub quiet: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// The summary.json of a baseline run of the same scenario, to report the saving against.
    #[arg(long, value_name = "SUMMARY")]
    pub baseline: Option<PathBuf>,
    /// Run every node's logic in this process with no bus (no restarts, no gateways): the
    /// same run folder, at the speed of the plant.
    #[arg(long)]
    pub in_process: bool,
    /// With gateway zones and the wall clock: run the site's steps this many times faster
    /// than real time (against an emulator; overrides `site.speed`).
    #[arg(long)]
    pub speed: Option<f64>,
    /// The `-v` count of the command line (set by it, not a flag of its own).
    #[arg(skip)]
    pub verbose: u8,
    /// Set by `vavswarm join`: the host of the swarm file this launcher runs (not the first).
    #[arg(skip)]
    pub join_host: Option<String>,
    /// Stop as on Ctrl-C when the process that started this one ends (train, evaluate and
    /// compare set it for their runs, so a killed `vavswarm train` leaves no run going).
    #[arg(long, hide = true)]
    pub stop_with_parent: bool,
}

/// Sets `interrupted` once this process's parent has gone; returns the flag that says so.
fn stop_with_parent(interrupted: Arc<AtomicBool>) -> Arc<AtomicBool> {
    let orphaned = Arc::new(AtomicBool::new(false));
    let flag = orphaned.clone();
    vavswarm_node::when_parent_exits(Duration::from_millis(200), move || {
        flag.store(true, Ordering::SeqCst);
        interrupted.store(true, Ordering::SeqCst);
    });
    orphaned
}

/// One supervised node.
struct Node {
    name: String,
    role: Role,
    args: Vec<String>,
    restart: Restart,
    child: Option<Child>,
    restarts: u32,
    /// When a dead node is due to start again.
    restart_at: Option<Instant>,
    exit: Option<std::process::ExitStatus>,
    /// The launcher's `supervised/<node>` token: there while the node runs or is due to
    /// start again, so the others wait for it instead of taking it for gone.
    token: Option<zenoh::liveliness::LivelinessToken>,
    /// Its `ZENOH_RUNTIME` when not the nodes' default (a mesh node's, [`bus::mesh_runtime`]).
    runtime: Option<String>,
    /// Whether the launcher handed back this (gateway zone) node's device after its last end.
    handed_back: bool,
}

impl Node {
    fn new(role: Role, args: Vec<String>, restart: Restart) -> Node {
        Node {
            name: role.name(),
            role,
            args,
            restart,
            child: None,
            restarts: 0,
            restart_at: None,
            exit: None,
            token: None,
            runtime: None,
            handed_back: false,
        }
    }

    /// Whether an exit with `status` is one to start the node again after. The plant is
    /// started again only after a crash (killed, or a panic): an error it reports would only
    /// come again.
    fn restarts_after(&self, status: &std::process::ExitStatus) -> bool {
        if status.success() {
            return false;
        }
        if !matches!(self.role, Role::Plant | Role::Site) {
            return true;
        }
        #[cfg(unix)]
        if std::os::unix::process::ExitStatusExt::signal(status).is_some() {
            return true;
        }
        status.code() == Some(PANIC_EXIT_CODE)
    }
}

/// The exit code of a Rust process that panicked.
const PANIC_EXIT_CODE: i32 = 101;

/// Where the launcher writes.
struct Logs {
    dir: PathBuf,
    console: bool,
    /// `-v` count: which of the nodes' lines the console shows ([`shows_on_console`]).
    verbose: u8,
    console_lock: Arc<Mutex<()>>,
}

impl Logs {
    /// Copies a child's output into its log file and, prefixed, what the console shows of it
    /// to the console.
    fn attach(&self, name: &str, child: &mut Child) -> Result<()> {
        let path = self.dir.join(format!("{name}.log"));
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .with_context(|| format!("cannot write {}", path.display()))?;
        let file = Arc::new(Mutex::new(file));
        let streams: Vec<Box<dyn std::io::Read + Send>> = [
            child
                .stdout
                .take()
                .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
            child
                .stderr
                .take()
                .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
        ]
        .into_iter()
        .flatten()
        .collect();
        for stream in streams {
            let (file, console, verbose, lock, prefix) = (
                file.clone(),
                self.console,
                self.verbose,
                self.console_lock.clone(),
                name.to_string(),
            );
            std::thread::spawn(move || {
                for line in BufReader::new(stream).lines().map_while(Result::ok) {
                    if let Ok(mut f) = file.lock() {
                        let _ = writeln!(f, "{line}");
                    }
                    if console && shows_on_console(&line, verbose) {
                        let _guard = lock.lock();
                        eprintln!("[{prefix:>10}] {line}");
                    }
                }
            });
        }
        Ok(())
    }
}

fn spawn(node: &mut Node, logs: &Logs, bus: &Bus) -> Result<()> {
    node.handed_back = false;
    if node.token.is_none() {
        node.token = Some(bus.declare_token(&Topic::Supervised(node.name.clone()))?);
    }
    let mut command = node_command(&node.name, &node.args)?;
    if let Some(runtime) = &node.runtime
        && std::env::var_os("ZENOH_RUNTIME").is_none()
    {
        command.env("ZENOH_RUNTIME", runtime);
    }
    command.stdout(Stdio::piped()).stderr(Stdio::piped());
    let mut child = command
        .spawn()
        .with_context(|| format!("cannot start node {}", node.name))?;
    logs.attach(&node.name, &mut child)?;
    node.child = Some(child);
    node.exit = None;
    Ok(())
}

/// The command that starts node `name` of a swarm: this executable with `args`, in a process
/// group of its own, with the nodes' thread settings; stdin closed, stdout and stderr the
/// caller's to set.
pub(crate) fn node_command(name: &str, args: &[String]) -> Result<Command> {
    node_command_in(None, name, args)
}

/// The same, run inside network namespace `namespace` if given (`ip netns exec`: a host of
/// `vavswarm bench bus --hosts`).
pub fn node_command_in(namespace: Option<&str>, name: &str, args: &[String]) -> Result<Command> {
    let exe = std::env::current_exe().context("cannot find the vavswarm executable")?;
    let mut command = match namespace {
        None => Command::new(exe),
        Some(namespace) => {
            let mut command = Command::new("ip");
            command.args(["netns", "exec", namespace]).arg(exe);
            command
        }
    };
    command
        .args(args)
        .stdin(Stdio::null())
        .env("VAVSWARM_NODE", name);
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // candle's matrices here are small: one compute thread is faster than two
        // (docs/benchmarks.md), and the other cores are busy with the rest of the swarm.
        command.env("RAYON_NUM_THREADS", "1");
    }
    if std::env::var_os("ZENOH_RUNTIME").is_none() {
        // One receiving thread instead of zenoh's two: with two, the one a message woke
        // could wake the other to share the work, which lengthened the lock-step round
        // (docs/experiments/swarm-speed.md).
        command.env("ZENOH_RUNTIME", "(rx: (worker_threads: 1))");
    }
    // Its own process group: a Ctrl-C at the terminal reaches the launcher only, which then
    // stops the episode cleanly instead of every node dying mid-step.
    #[cfg(unix)]
    std::os::unix::process::CommandExt::process_group(&mut command, 0);
    Ok(command)
}

/// Waits until mesh node `node`, just started, has declared itself alive (its `alive/<node>`
/// token, seen through the launcher's own peer) for at most `within`; says why not: it
/// exited, it never came alive, or the launcher was interrupted.
fn wait_until_alive(
    node: &mut Node,
    events: &Receiver<Incoming>,
    interrupted: &AtomicBool,
    within: Duration,
    log_dir: &Path,
) -> std::result::Result<(), String> {
    let deadline = Instant::now() + within;
    let log = log_dir.join(format!("{}.log", node.name));
    loop {
        match events.recv_timeout(Duration::from_millis(20)) {
            Ok(Incoming::Alive { node: name, alive }) if alive && name == node.name => {
                return Ok(());
            }
            Ok(_) | Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => {
                return Err("the launcher's watch on the nodes' liveliness ended".into());
            }
        }
        if let Some(status) = node
            .child
            .as_mut()
            .and_then(|c| c.try_wait().ok().flatten())
        {
            node.exit = Some(status);
            node.child = None;
            return Err(format!(
                "{} exited ({status}) before it declared itself alive: see {}",
                node.name,
                log.display()
            ));
        }
        if interrupted.load(Ordering::SeqCst) {
            return Err(format!(
                "interrupted while the mesh was starting (waiting for {})",
                node.name
            ));
        }
        if Instant::now() >= deadline {
            return Err(format!(
                "{} did not come alive within {:.0} s of its start (timeouts.startup_s), so the nodes after it were not started: see {}",
                node.name,
                within.as_secs_f64(),
                log.display()
            ));
        }
    }
}

/// Ends every node still running: SIGTERM, then SIGKILL for any still there after `grace`
/// (a zone on a field device hands its device back on SIGTERM first).
fn kill_all(nodes: &mut [Node], grace: Duration) {
    for node in nodes.iter() {
        if let Some(child) = &node.child
            && let Ok(pid) = i32::try_from(child.id())
        {
            let _ = nix::sys::signal::kill(
                nix::unistd::Pid::from_raw(pid),
                nix::sys::signal::Signal::SIGTERM,
            );
        }
    }
    wait_for_exit(nodes, grace);
    for node in nodes.iter_mut() {
        if let Some(mut child) = node.child.take() {
            let _ = child.kill();
            node.exit = child.wait().ok();
        }
    }
}

/// The grace a node has to end on SIGTERM: a zone on a field device, to hand it back.
fn term_grace(swarm: &SwarmFile) -> Duration {
    if swarm.has_site() {
        vavswarm_node::HAND_BACK_GRACE + Duration::from_secs(1)
    } else {
        Duration::from_secs(2)
    }
}

/// Hands back the device of every gateway zone whose node ended badly (killed, or a crash)
/// and has not been handed back for that end yet; on threads of their own.
fn hand_back_ended(swarm: &SwarmFile, nodes: &mut [Node]) -> Vec<std::thread::JoinHandle<()>> {
    if !swarm.has_site() {
        return Vec::new();
    }
    let mut handles = Vec::new();
    for node in nodes.iter_mut() {
        if let Role::Zone(zone) = node.role
            && node.child.is_none()
            && !node.handed_back
            && node.exit.is_some_and(|s| !s.success())
        {
            node.handed_back = true;
            handles.push(crate::handback::zone_in_background(swarm, zone));
        }
    }
    handles
}

/// Runs the swarm; returns whether the episode completed.
pub fn run(args: LaunchArgs) -> Result<bool> {
    let mut swarm = SwarmFile::load(&args.swarm)?;
    if let Some(id) = &args.run_id {
        swarm.run_id = Some(id.clone());
    }
    if let Some(speed) = args.speed {
        swarm.site.speed = speed;
    }
    if args.run_id.is_some() || args.speed.is_some() {
        swarm.validate()?;
    }
    if args.in_process && swarm.has_site() {
        bail!(
            "--in-process runs EnergyPlus in this process: a swarm whose zones are field devices (zones.source = \"gateway\") runs as processes only"
        );
    }
    if args.in_process && !swarm.hosts.is_empty() {
        bail!(
            "--in-process runs every node in this process: a swarm across [[hosts]] runs as processes only"
        );
    }
    // Which host this is: the coordinator (the first) for `launch`, the one named for `join`.
    let here = match &args.join_host {
        Some(name) => {
            let Some(host) = swarm.hosts.iter().find(|h| &h.name == name) else {
                bail!(
                    "--host {name:?}: the swarm file's hosts are {}",
                    swarm
                        .hosts
                        .iter()
                        .map(|h| h.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            };
            if swarm.hosts.first() == Some(host) {
                bail!(
                    "--host {name:?} is the coordinator (the first of [[hosts]]): run `vavswarm launch` there"
                );
            }
            Some(host.clone())
        }
        None => swarm.hosts.first().cloned(),
    };
    let joining = args.join_host.is_some();
    let run_id = swarm.resolve_run_id();
    let run_dir = args.out.clone().unwrap_or_else(|| {
        let folder = match &args.join_host {
            Some(host) => format!("{run_id}-{host}"),
            None => run_id.clone(),
        };
        PathBuf::from("runs").join(folder)
    });
    if run_dir.join("swarm.toml").exists() {
        bail!(
            "{} already holds a run; choose another run_id or --out",
            run_dir.display()
        );
    }
    let log_dir = run_dir.join("logs");
    std::fs::create_dir_all(&log_dir)
        .with_context(|| format!("cannot create {}", log_dir.display()))?;
    let resolved = run_dir.join("swarm.toml");
    // The run folder records the bus the run had, default or not.
    swarm.bus.mode = Some(swarm.bus_mode());
    std::fs::write(&resolved, toml::to_string_pretty(&swarm)?)
        .with_context(|| format!("cannot write {}", resolved.display()))?;

    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
            .context("cannot handle Ctrl-C")?;
    }
    // With no parent there is no one to print to: the run folder is the record.
    let orphaned = if args.stop_with_parent {
        stop_with_parent(interrupted.clone())
    } else {
        Arc::new(AtomicBool::new(false))
    };
    if args.in_process {
        eprintln!(
            "vavswarm: run {run_id} in this process (no bus), run folder {}",
            run_dir.display()
        );
        let completed = vavswarm_node::direct::run(&swarm, &run_dir, !args.json, interrupted)?;
        if orphaned.load(Ordering::SeqCst) {
            return Ok(false);
        }
        return report(
            &run_dir,
            &[],
            completed
                .then_some(())
                .ok_or_else(|| "interrupted".to_string()),
            args.json,
            args.baseline.as_deref(),
        );
    }

    let endpoint = match &here {
        Some(host) => swarm.router_endpoint(host),
        None => {
            let port = if swarm.bus.port == 0 {
                bus::free_listen_ports(&swarm.bus.host, 1)?[0]
            } else {
                swarm.bus.port
            };
            format!("tcp/{}:{port}", swarm.bus.host)
        }
    };
    // The plant starts last: it waits for everyone else. Across hosts, only this host's.
    let roles: Vec<Role> = swarm
        .roles()
        .into_iter()
        .filter(|role| swarm.host_of(role).cloned() == here)
        .collect();

    let mesh = swarm.bus_mode() == BusMode::Mesh;
    // In a mesh the launcher is a peer too, and each node listens on a loopback port of its
    // own (the same one when it restarts) and links to the launcher and to every node started
    // before it.
    let mut ids = MeshPeer::ids(if mesh { 1 + roles.len() } else { 0 }).into_iter();
    let launcher_peer = MeshPeer {
        id: ids.next().unwrap_or_default(),
        endpoint: endpoint.clone(),
    };
    swarm.check_checkpoints(&roles)?;
    let guard = vavswarm_node::router::guard(&swarm, here.as_ref(), &roles, &run_id)?;
    let logs = Logs {
        dir: log_dir,
        console: !args.quiet,
        verbose: args.verbose,
        console_lock: Arc::new(Mutex::new(())),
    };
    // The launcher's own view of the run (progress from the site observations, the stop
    // request, the supervision tokens) goes through its router's or mesh peer's session. A
    // joining host's router is a process of its own, started again if it dies (the host's
    // nodes, its clients, dial it again): the launcher is one more of its clients.
    let mut router = None;
    let mut watcher = match (&here, mesh, joining) {
        (_, true, _) => Bus::attach(
            bus::start_mesh_peer(&launcher_peer, swarm.bus.low_latency)?,
            &run_id,
        )?,
        (Some(host), false, true) => {
            let mut process = RouterProcess::new(&resolved, &host.name);
            process.start(&logs)?;
            let tls = swarm.tls_files(host, SecurityRole::Router);
            let bus = connect_when_up(&endpoint, &run_id, &swarm, tls.as_ref())?;
            router = Some(process);
            bus
        }
        _ => Bus::attach(
            bus::start_linked_router(&endpoint, &[], swarm.bus.low_latency, guard.as_ref())?,
            &run_id,
        )?,
    };
    // Drawn once the launcher listens, so no node is handed the launcher's own port.
    let listens = bus::mesh_nodes(&swarm.bus.host, ids.collect())?;
    eprintln!(
        "vavswarm: run {run_id}, {} on {endpoint}, run folder {}",
        if mesh { "mesh" } else { "router" },
        run_dir.display()
    );

    let mut nodes = Vec::new();
    for (index, role) in roles.into_iter().enumerate() {
        let mut args = role.args(&resolved);
        if mesh {
            args.extend(bus::mesh_flags(&launcher_peer, &listens, index));
        } else {
            args.extend(["--endpoint".to_string(), endpoint.clone()]);
        }
        let restart = match role {
            Role::Recorder => swarm.recorder.restart,
            Role::Controller => swarm.controller.restart,
            Role::Shadows => Restart::default(),
            Role::Zone(_) => swarm.zones.restart,
            Role::Plant => swarm.plant.restart,
            // Its steps are wall-clock time, which a restarted site cannot re-run: it is not
            // restarted (docs/known-issues.md).
            Role::Site => Restart::Never,
        };
        let mut node = Node::new(role, args, restart);
        if mesh {
            node.runtime = Some(bus::mesh_runtime(1 + listens.len()));
        }
        nodes.push(node);
    }

    let (tx, events) = channel();
    if mesh {
        // What the launcher's peer declares, it declares before the first node starts (see
        // the start below): the watch on the nodes' alive tokens, the stop request's publisher.
        watcher.watch_alive(tx.clone())?;
        watcher.declare_publishers([Topic::Episode])?;
    }
    watcher.subscribe(&watcher.keys.key(&Topic::Site), tx)?;
    let days = swarm.scenario.run_period.days();
    let progress = vavswarm_run::console::day_progress(days, &run_id, !args.json);
    let first_day = swarm.scenario.run_period.begin.day_of_year();

    // In a mesh each node starts only once the one before it is alive: in zenoh a peer
    // declaring (a subscriber, a token) while a later node links to it can deadlock
    // (docs/experiments/mesh.md), and a node declares nothing once it is alive; the other half
    // of the way round it is each node's receiving threads (`bus::mesh_runtime`). The last
    // node is waited for too: a node stuck in that deadlock never ends on its own.
    let mut unstarted = None;
    for node in nodes.iter_mut() {
        spawn(node, &logs, &watcher)?;
        if mesh {
            let startup = swarm.timeouts.startup();
            if let Err(why) = wait_until_alive(node, &events, &interrupted, startup, &logs.dir) {
                unstarted = Some((why, node.name.clone()));
                break;
            }
        }
    }
    if let Some((why, name)) = unstarted {
        kill_all(&mut nodes, term_grace(&swarm));
        for handle in hand_back_ended(&swarm, &mut nodes) {
            let _ = handle.join();
        }
        progress.finish_and_clear();
        if orphaned.load(Ordering::SeqCst) {
            return Ok(false);
        }
        // The node's own last words, as for a plant that did not complete.
        let log = std::fs::read_to_string(logs.dir.join(format!("{name}.log"))).unwrap_or_default();
        let tail: Vec<&str> = log.lines().rev().take(3).collect();
        for line in tail.into_iter().rev() {
            eprintln!("[{name:>10}] {line}");
        }
        eprintln!("vavswarm: {why}");
        return report(
            &run_dir,
            &nodes,
            Err(why),
            args.json,
            args.baseline.as_deref(),
        );
    }
    // The node whose end is the run's (none on a host that only joins).
    let plant = nodes.iter().position(|n| n.role == swarm.stepper());
    let mut stop_sent_at: Option<Instant> = None;
    // Why the launcher ended the run, when it did (a node out of restarts).
    let mut gave_up: Option<String> = None;
    let stop_request = |reason: &str| EpisodeControl {
        header: Some(Header {
            run_id: run_id.clone(),
            episode: vavswarm_node::step::EPISODE,
            step: 0,
            sim_hours: 0.0,
        }),
        // A request: the plant ends the simulation and announces STOP itself.
        kind: episode_control::Kind::Reset as i32,
        reason: reason.into(),
        total_steps: 0,
    };
    let mut hand_backs = Vec::new();
    let completed = loop {
        while let Ok(event) = events.try_recv() {
            if let Incoming::Site(site) = event
                && let Some(t) = site.time
            {
                progress.set_position(u64::from(t.day_of_year.saturating_sub(first_day)));
            }
        }
        if interrupted.load(Ordering::SeqCst) && stop_sent_at.is_none() {
            progress.suspend(|| {
                eprintln!("vavswarm: interrupted; stopping the episode (again to force)")
            });
            watcher.put(&Topic::Episode, &stop_request("interrupted"))?;
            stop_sent_at = Some(Instant::now());
            interrupted.store(false, Ordering::SeqCst);
        } else if interrupted.load(Ordering::SeqCst)
            || stop_sent_at.is_some_and(|t| t.elapsed() > Duration::from_secs(20))
        {
            // Asked twice: at once (the supervisor hands the devices back after).
            kill_all(&mut nodes, Duration::ZERO);
            break false;
        }
        if let Some(router) = router.as_mut() {
            router.keep_up(&logs, &progress)?;
        }
        // Restarting a node only makes sense while the plant still runs (or will again).
        let plant_running =
            plant.is_none_or(|p| nodes[p].exit.is_none() || nodes[p].restart_at.is_some());
        for node in nodes.iter_mut() {
            if let Some(child) = node.child.as_mut()
                && let Ok(Some(status)) = child.try_wait()
            {
                node.child = None;
                node.exit = Some(status);
                let again =
                    node.restarts_after(&status) && (plant_running || node.role == swarm.stepper());
                match node.restart {
                    Restart::OnFailure {
                        max_restarts,
                        backoff_ms,
                    } if again && node.restarts < max_restarts => {
                        let backoff = Duration::from_millis(backoff_ms << node.restarts.min(10));
                        progress.suspend(|| {
                            eprintln!(
                                "vavswarm: {} exited ({status}); restarting in {} ms",
                                node.name,
                                backoff.as_millis()
                            )
                        });
                        node.restart_at = Some(Instant::now() + backoff);
                    }
                    Restart::OnFailure { max_restarts, .. } if again => {
                        // Gone for good: the others stop waiting for it, and the run ends
                        // rather than go on without it unnoticed.
                        node.token = None;
                        let why = format!(
                            "{} exited ({status}) after its {max_restarts} restart(s): the run was stopped",
                            node.name
                        );
                        progress.suspend(|| eprintln!("vavswarm: {why}"));
                        if gave_up.is_none() && stop_sent_at.is_none() {
                            watcher.put(&Topic::Episode, &stop_request(&why))?;
                            stop_sent_at = Some(Instant::now());
                        }
                        gave_up.get_or_insert(why);
                    }
                    _ => {
                        node.token = None;
                        if !status.success() {
                            progress
                                .suspend(|| eprintln!("vavswarm: {} exited ({status})", node.name))
                        }
                    }
                }
            }
            if node.child.is_none() && node.restart_at.is_some_and(|t| Instant::now() >= t) {
                node.restart_at = None;
                node.restarts += 1;
                spawn(node, &logs, &watcher)?;
            }
        }
        if plant.is_none()
            && nodes
                .iter()
                .all(|n| n.child.is_none() && n.restart_at.is_none())
        {
            // A joining host: its nodes have all ended (they stop at the episode's STOP).
            break nodes.iter().all(|n| n.exit.is_some_and(|s| s.success()));
        }
        if let Some(status) = plant.and_then(|p| nodes[p].exit)
            && plant.is_some_and(|p| nodes[p].restart_at.is_none())
        {
            // The plant is done: the recorder writes the summary, the others stop on their own.
            wait_for_exit(&mut nodes, Duration::from_secs(10));
            kill_all(&mut nodes, term_grace(&swarm));
            break status.success() && stop_sent_at.is_none();
        }
        // A gateway zone killed outright (or crashed) holds its device's slots: give them
        // back now, whether it is started again or not.
        hand_backs.extend(hand_back_ended(&swarm, &mut nodes));
        std::thread::sleep(Duration::from_millis(20));
    };
    hand_backs.extend(hand_back_ended(&swarm, &mut nodes));
    for handle in hand_backs {
        let _ = handle.join();
    }
    progress.finish_and_clear();
    if let Some(router) = router.as_mut() {
        router.stop();
    }
    // The launcher hosts the router: its cost is the bus's.
    vavswarm_node::cpu::record(&run_dir, "launcher");
    if !completed {
        // The reason is in the plant's own words, at the end of its log.
        let log =
            std::fs::read_to_string(run_dir.join("logs").join("plant.log")).unwrap_or_default();
        let tail: Vec<&str> = log.lines().rev().take(3).collect();
        for line in tail.into_iter().rev() {
            eprintln!("[     plant] {line}");
        }
    }
    if orphaned.load(Ordering::SeqCst) {
        return Ok(false);
    }
    if joining {
        eprintln!(
            "vavswarm join: host {}: {} node(s) {}; the verdict is the coordinator's",
            here.as_ref().map_or("", |h| h.name.as_str()),
            nodes.len(),
            if completed {
                "ended cleanly"
            } else {
                "did not end cleanly (see the logs)"
            }
        );
        return Ok(completed && gave_up.is_none());
    }
    let ended = match (gave_up, completed) {
        (Some(why), _) => Err(why),
        (None, true) => Ok(()),
        (None, false) => Err("the plant did not complete the episode (see logs/plant.log)".into()),
    };
    report(&run_dir, &nodes, ended, args.json, args.baseline.as_deref())
}

/// What a finished run lacks, in words: a run is complete only when the recorder holds a
/// record of every step the plant simulated and its energy is the plant's, to the bit.
fn holes(plant: Option<&PlantReport>, summary: Option<&Summary>) -> Vec<String> {
    let (Some(plant), Some(summary)) = (plant, summary) else {
        return vec![
            "the plant's report (plant.json) or the recorder's summary (summary.json) is missing: see logs/plant.log and logs/recorder.log".into(),
        ];
    };
    let mut holes = Vec::new();
    // A run stopped early is never complete, whoever stopped it.
    if plant.stopped_early {
        let of = match plant.planned_steps {
            0 => String::new(),
            planned => format!(
                " of {planned} ({} not simulated)",
                planned.saturating_sub(plant.records)
            ),
        };
        holes.push(format!(
            "the episode was stopped early, after {} steps{of}, by a stop request: {}",
            plant.records,
            plant.stop_request.as_deref().unwrap_or("no reason given")
        ));
    }
    let held = summary.records.steps;
    if held != plant.records {
        holes.push(format!(
            "the records hold {held} of the {} steps the plant simulated; missing steps (first-last): {}",
            plant.records,
            serde_json::to_string(&summary.records.missing).unwrap_or_default()
        ));
    }
    if !plant.lost_records.is_empty() {
        holes.push(format!(
            "the plant dropped the records of steps {:?} before the recorder acknowledged them: the recorder was away longer than recorder.backlog_steps allows",
            plant.lost_records
        ));
    }
    let recorded_mj = summary.hvac_mj().unwrap_or(f64::NAN);
    let simulated_mj = plant.records_energy_j / 1e6;
    // Unknown (NaN) on both sides is the same answer: a site without an energy meter.
    let both_unknown = recorded_mj.is_nan() && simulated_mj.is_nan();
    if recorded_mj.to_bits() != simulated_mj.to_bits() && !both_unknown {
        holes.push(format!(
            "the summary's HVAC electricity ({recorded_mj} MJ) is not the plant's ({simulated_mj} MJ)"
        ));
    }
    holes
}

/// A joining host's router process (`vavswarm node router`), started again whenever it exits.
struct RouterProcess {
    args: Vec<String>,
    child: Option<Child>,
    restart_at: Option<Instant>,
}

impl RouterProcess {
    fn new(swarm_file: &Path, host: &str) -> RouterProcess {
        let args = ["node", "router", "--swarm"]
            .into_iter()
            .map(String::from)
            .chain([
                swarm_file.display().to_string(),
                "--host".into(),
                host.to_string(),
            ])
            .collect();
        RouterProcess {
            args,
            child: None,
            restart_at: None,
        }
    }

    fn start(&mut self, logs: &Logs) -> Result<()> {
        let mut command = node_command("router", &self.args)?;
        command.stdout(Stdio::piped()).stderr(Stdio::piped());
        let mut child = command.spawn().context("cannot start this host's router")?;
        logs.attach("router", &mut child)?;
        self.child = Some(child);
        Ok(())
    }

    /// Starts the router again, shortly after it exited.
    fn keep_up(&mut self, logs: &Logs, progress: &indicatif::ProgressBar) -> Result<()> {
        if let Some(child) = self.child.as_mut()
            && let Ok(Some(status)) = child.try_wait()
        {
            self.child = None;
            self.restart_at = Some(Instant::now() + Duration::from_millis(200));
            progress.suspend(|| {
                eprintln!("vavswarm join: this host's router exited ({status}); starting it again")
            });
        }
        if self.child.is_none() && self.restart_at.is_some_and(|t| Instant::now() >= t) {
            self.restart_at = None;
            self.start(logs)?;
        }
        Ok(())
    }

    fn stop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// The launcher's session with its own host's router process, once that listens (within the
/// swarm's start-up wait).
fn connect_when_up(
    endpoint: &str,
    run_id: &str,
    swarm: &SwarmFile,
    tls: Option<&vavswarm_security::zenoh_tls::TlsFiles>,
) -> Result<Bus> {
    Bus::connect_within(
        endpoint,
        run_id,
        swarm.bus.low_latency,
        tls,
        swarm.timeouts.startup(),
    )
    .with_context(|| {
        format!(
            "this host's router did not answer on {endpoint} within {:.0} s: see logs/router.log in the run folder",
            swarm.timeouts.startup_s
        )
    })
}

fn wait_for_exit(nodes: &mut [Node], timeout: Duration) {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        let mut running = false;
        for node in nodes.iter_mut() {
            if let Some(child) = node.child.as_mut() {
                match child.try_wait() {
                    Ok(Some(status)) => {
                        node.exit = Some(status);
                        node.child = None;
                    }
                    _ => running = true,
                }
            }
        }
        if !running {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Prints the run's KPIs and its verdict; returns whether it completed: the episode ran to its
/// end (`ended`, or why not) and the records have no hole.
fn report(
    run_dir: &Path,
    nodes: &[Node],
    ended: std::result::Result<(), String>,
    json: bool,
    baseline: Option<&Path>,
) -> Result<bool> {
    let summary = Summary::read(&run_dir.join("summary.json")).ok();
    let plant = PlantReport::read(run_dir).ok();
    let mut problems: Vec<String> = ended.err().into_iter().collect();
    problems.extend(holes(plant.as_ref(), summary.as_ref()));
    let completed = problems.is_empty();
    let baseline_mj = match baseline {
        Some(path) => Some(
            Summary::read(path)
                .ok()
                .and_then(|s| s.hvac_mj())
                .with_context(|| {
                    format!(
                        "{} is not a recorder summary.json with an energy figure",
                        path.display()
                    )
                })?,
        ),
        None => None,
    };
    let energy_mj = summary.as_ref().and_then(Summary::hvac_mj);
    let saving_pct = match (energy_mj, baseline_mj) {
        (Some(run), Some(base)) => Some(vavswarm_agents::saving_pct(run, base)),
        _ => None,
    };
    let restarts: serde_json::Map<String, serde_json::Value> = nodes
        .iter()
        .filter(|n| n.restarts > 0)
        .map(|n| (n.name.clone(), n.restarts.into()))
        .collect();
    let out = serde_json::json!({
        "completed": completed,
        "run_folder": run_dir,
        "saving_pct": saving_pct,
        "summary": summary,
        "plant": plant,
        "restarts": restarts,
        "problems": problems,
    });
    if json {
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(completed);
    }
    println!("run folder {}", run_dir.display());
    let Some(summary) = &summary else {
        println!("no summary.json: the recorder did not finish (see logs/recorder.log)");
        for problem in &problems {
            println!("  {problem}");
        }
        return Ok(false);
    };
    match summary.episode() {
        Some(e) => print_episode(e, saving_pct),
        None => println!("no episode in summary.json: the recorder had no records"),
    }
    println!(
        "dropped messages                    {}",
        serde_json::to_string(&summary.dropped_messages)?
    );
    if !restarts.is_empty() {
        println!(
            "restarts                            {}",
            serde_json::Value::Object(restarts)
        );
    }
    if let Some(plant) = &plant {
        if plant.refused_actuations > 0 {
            println!(
                "actuations refused by the plant     {} (not finite, crossed or outside the safe band: those zone-steps held their set points)",
                plant.refused_actuations
            );
        }
        if plant.foreign_stops > 0 {
            println!(
                "STOPs from elsewhere, ignored       {}",
                plant.foreign_stops
            );
        }
    }
    if completed {
        println!("episode completed: every step recorded");
    } else {
        println!("episode did NOT complete:");
        for problem in &problems {
            println!("  {problem}");
        }
    }
    Ok(completed)
}

/// The console lines of an episode's KPIs.
fn print_episode(e: &vavswarm_agents::EpisodeKpis, saving_pct: Option<f64>) {
    println!("steps recorded                      {}", e.steps);
    // A figure the run could not know (no meter, no split) is `null`: said so, not a number.
    let mj = |v: Option<f64>| v.map_or("unknown".to_string(), |x| format!("{x:.0}"));
    match e.energy.hvac_mj {
        Some(hvac) => println!(
            "HVAC electricity                    {} MJ ({:.2} kWh/m2; heating {}, cooling {}, fans {} MJ)",
            vavswarm_run::thousands(hvac),
            e.energy.hvac_kwh_per_m2.unwrap_or(f64::NAN),
            mj(e.energy.heating_mj),
            mj(e.energy.cooling_mj),
            mj(e.energy.fan_mj)
        ),
        None => println!("HVAC electricity                    unknown (no energy meter)"),
    }
    if let Some(saving) = saving_pct {
        println!("saving vs the baseline              {saving:.2} %");
    }
    println!(
        "temperature violation, 71-74 F      {:.2} % (mean offset {:.2} F)",
        e.comfort.violation_pct, e.comfort.mean_offset_f
    );
    println!(
        "temperature violation, 68-77 F      {:.2} %",
        e.relaxed.violation_pct
    );
    println!(
        "humidity violation, 20-80 %         {:.2} %",
        e.humidity_violation_pct
    );
    println!(
        "thermal discomfort                  {:.2} K.h per zone",
        e.discomfort_kh
    );
    println!("comfort-policy flips                {}", e.signal_changes);
    println!(
        "missed / fallback zone-steps        {} / {}",
        e.missed_zone_steps, e.fallback_zone_steps
    );
}
