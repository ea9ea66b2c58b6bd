//! The swarm's node processes. Each reads the resolved swarm file, takes its own settings
//! from it (`vavswarm_swarm::ZoneNodeConfig`, `PlantNodeConfig`, ...: the loops never see the
//! whole file), joins the bus, and loops over typed events handing each to the plain-Rust
//! logic of `vavswarm-agents` and this crate's transport-free step core.

#![warn(unreachable_pub)]
// The doc comments of clap arguments are the command's help text, where `<name>` is a placeholder.
#![allow(rustdoc::invalid_html_tags)]

pub mod bus;
mod controller;
mod core;
pub mod cpu;
pub mod direct;
mod field;
mod journal;
mod plant;
mod recorder;
pub mod router;
mod shadows;
mod site;
pub mod step {
    //! The plant's side of a step, as other crates use it.
    pub use crate::core::plant::{EPISODE, PlantLedger, site_message};
}
mod zone;

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, TryRecvError};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use vavswarm_plant::energyplus::handoff::{SPIN, spin_turn};
pub use vavswarm_swarm::{NodeKind, Role};

use crate::bus::{Bus, Incoming, MeshPeer};
use vavswarm_security::zenoh_tls::TlsFiles;
use vavswarm_swarm::{NodeBus, PlantNodeConfig, SwarmFile};

/// `vavswarm node <kind>`: one node of a swarm (the launcher starts these).
#[derive(Args, Debug)]
pub struct NodeArgs {
    #[arg(value_enum)]
    pub kind: NodeKind,
    /// The resolved swarm file of the run (in its run folder).
    #[arg(long)]
    pub swarm: PathBuf,
    /// The zenoh router to join, e.g. tcp/127.0.0.1:7447.
    #[arg(long, conflicts_with = "listen")]
    pub endpoint: Option<String>,
    /// In a mesh: this node's zenoh id and where it listens for the nodes started after it,
    /// as <id>@<endpoint>.
    #[arg(long)]
    pub listen: Option<MeshPeer>,
    /// In a mesh: a node started before this one, to link to, as <id>@<endpoint> (once per
    /// node).
    #[arg(long)]
    pub peer: Vec<MeshPeer>,
    /// The zone index (zone nodes only).
    #[arg(long)]
    pub zone: Option<u32>,
    /// The host whose router this is (router nodes only).
    #[arg(long)]
    pub host: Option<String>,
}

/// Runs `then` on a thread of its own once the process that started this one has gone
/// (looked at every `every`); never, where there is no parent id to watch.
pub fn when_parent_exits(every: Duration, then: impl FnOnce() + Send + 'static) {
    #[cfg(unix)]
    {
        let parent = std::os::unix::process::parent_id();
        std::thread::spawn(move || {
            while std::os::unix::process::parent_id() == parent {
                std::thread::sleep(every);
            }
            then();
        });
    }
    #[cfg(not(unix))]
    let _ = (every, then);
}

/// Ends this process if the one that started it goes away (a launcher killed with SIGKILL
/// cannot stop its nodes itself, and a plant left alone would step on for a year). A node
/// that holds something to hand back (a zone on a field device) is first asked to end and
/// given [`HAND_BACK_GRACE`] to do it.
pub fn exit_with_parent() {
    // No logging: the output went to the launcher, and that pipe is broken now.
    when_parent_exits(Duration::from_millis(500), || {
        if HANDS_BACK.load(Ordering::SeqCst) {
            TERMINATE.store(true, Ordering::SeqCst);
            std::thread::sleep(HAND_BACK_GRACE);
        }
        std::process::exit(3)
    });
}

/// How long a node that holds a field device's command slots has to give them back when it
/// is told to end (SIGTERM, SIGINT, SIGHUP, or its launcher gone).
pub const HAND_BACK_GRACE: Duration = Duration::from_secs(5);

static TERMINATE: AtomicBool = AtomicBool::new(false);
static HANDS_BACK: AtomicBool = AtomicBool::new(false);

/// For a node that writes to a field device: SIGTERM, SIGINT and SIGHUP, and its launcher's
/// end, ask it to end ([`terminating`]) so that it hands the device back first, instead of
/// ending the process where it stands.
pub(crate) fn hand_back_on_termination() -> Result<()> {
    HANDS_BACK.store(true, Ordering::SeqCst);
    ctrlc::set_handler(|| TERMINATE.store(true, Ordering::SeqCst))
        .context("cannot take SIGTERM to hand the device back before ending")
}

/// Whether this node was asked to end (see [`hand_back_on_termination`]).
pub(crate) fn terminating() -> bool {
    TERMINATE.load(Ordering::SeqCst)
}

/// How a node joins its swarm's bus.
#[derive(Debug, Clone)]
pub enum Link {
    /// As a client of the router at this endpoint, over TLS with these files if given.
    Router {
        endpoint: String,
        tls: Option<TlsFiles>,
    },
    /// As mesh peer `me`, linked to each of `peers`.
    Mesh { me: MeshPeer, peers: Vec<MeshPeer> },
}

impl Link {
    /// The link a node's `--endpoint`, or `--listen` and `--peer`, flags name; to a router
    /// over TLS with `tls`, the node's files, when the swarm has certificates.
    pub fn from_flags(
        endpoint: Option<&String>,
        listen: Option<&MeshPeer>,
        peers: &[MeshPeer],
        tls: Option<TlsFiles>,
    ) -> Result<Link> {
        Ok(match (endpoint, listen) {
            (Some(endpoint), None) => Link::Router {
                endpoint: endpoint.clone(),
                tls,
            },
            (None, Some(me)) => Link::Mesh {
                me: me.clone(),
                peers: peers.to_vec(),
            },
            _ => {
                bail!("a node needs either --endpoint <router> or --listen <endpoint> with --peer")
            }
        })
    }

    /// Joins the bus of run `run_id` this way; a mesh peer waits up to `startup` for its links.
    pub fn connect(&self, run_id: &str, low_latency: bool, startup: Duration) -> Result<Bus> {
        match self {
            Link::Router { endpoint, tls } => {
                Bus::connect_within(endpoint, run_id, low_latency, tls.as_ref(), startup)
            }
            Link::Mesh { me, peers } => Bus::join_mesh(me, peers, run_id, low_latency, startup),
        }
    }
}

/// Runs one node until its episode ends.
pub fn run(args: NodeArgs) -> Result<()> {
    exit_with_parent();
    let swarm = SwarmFile::load(&args.swarm)?;
    let role = match args.kind {
        NodeKind::Router => {
            let Some(host) = &args.host else {
                bail!("a router node needs --host <name>")
            };
            return router::run(&swarm, host);
        }
        NodeKind::Plant => Role::Plant,
        NodeKind::Zone => match args.zone {
            Some(zone) => Role::Zone(zone),
            None => bail!("a zone node needs --zone <index>"),
        },
        NodeKind::Controller => Role::Controller,
        NodeKind::Recorder => Role::Recorder,
        NodeKind::Site => Role::Site,
        NodeKind::Shadows => Role::Shadows,
    };
    // Across hosts with certificates: this node's own, on the host it is placed on.
    let tls = swarm
        .host_of(&role)
        .and_then(|host| swarm.tls_files(host, role.security_role()));
    let link = Link::from_flags(
        args.endpoint.as_ref(),
        args.listen.as_ref(),
        &args.peer,
        tls,
    )?;
    let run_dir = args.swarm.parent().map(PathBuf::from).unwrap_or_default();
    // Each node gets its own settings, not the whole file.
    let outcome = match role {
        Role::Plant => plant::run(&swarm.plant_node()?, &run_dir, &link),
        Role::Zone(zone) => zone::run(&swarm.zone_node(zone)?, &run_dir, &link),
        Role::Controller => controller::run(&swarm.controller_node()?, &run_dir, &link),
        Role::Recorder => recorder::run(&swarm.recorder_node()?, &run_dir, &link),
        Role::Site => site::run(&swarm.site_node()?, &run_dir, &link),
        Role::Shadows => shadows::run(&swarm.shadows_node()?, &run_dir, &link),
    };
    let name = role.name();
    cpu::record(&run_dir, &name);
    outcome
}

/// Joins the run's bus: the run id, the connection, and the channel its subscriptions
/// deliver to (sender and the node's receiving end).
pub(crate) fn join(
    node: &NodeBus,
    link: &Link,
) -> Result<(String, Bus, Sender<Incoming>, Receiver<Incoming>)> {
    let (tx, events) = std::sync::mpsc::channel();
    let bus = link.connect(&node.run_id, node.low_latency, node.startup)?;
    Ok((node.run_id.clone(), bus, tx, events))
}

/// The next event within `wait`, as `recv_timeout` gives it, but spinning (yielding the core
/// to whatever else is runnable) for up to the plant hand-off's [`SPIN`] first, for the
/// reason given there: waking a sleeping thread costs more here than the message.
pub fn next_event(
    events: &Receiver<Incoming>,
    wait: Duration,
) -> Result<Incoming, RecvTimeoutError> {
    let started = Instant::now();
    let spin = wait.min(SPIN);
    loop {
        match events.try_recv() {
            Ok(event) => return Ok(event),
            Err(TryRecvError::Disconnected) => return Err(RecvTimeoutError::Disconnected),
            Err(TryRecvError::Empty) if started.elapsed() < spin => spin_turn(),
            Err(TryRecvError::Empty) => break,
        }
    }
    events.recv_timeout(wait.saturating_sub(started.elapsed()))
}

/// Which nodes are there, from the liveliness events: alive (their own token), and supervised
/// (their supervisor's token: it runs them, or will start them again after a crash). In a
/// lock-step run a node is waited for while it is present — alive or supervised —, so a slow
/// or restarting node is not taken for a dead one.
#[derive(Debug, Clone, Default)]
pub struct Presence {
    alive: BTreeSet<String>,
    supervised: BTreeSet<String>,
    /// Nodes seen leave for good, and not back since.
    left: BTreeSet<String>,
}

/// What a liveliness event changed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PresenceChange {
    /// The node declared itself alive (it started, or started again).
    Arrived(String),
    /// The node is neither alive nor supervised any more: gone for good.
    Gone(String),
    /// Something else changed (a node died but will be restarted, a supervisor took a node on).
    Other,
}

impl Presence {
    /// Takes `event` if it is a liveliness event.
    pub fn update(&mut self, event: &Incoming) -> Option<PresenceChange> {
        let (node, was) = match event {
            Incoming::Alive { node, alive } => {
                let was = self.present(node);
                if *alive {
                    self.alive.insert(node.clone());
                    self.left.remove(node);
                    return Some(PresenceChange::Arrived(node.clone()));
                }
                self.alive.remove(node);
                (node, was)
            }
            Incoming::Supervised { node, present } => {
                let was = self.present(node);
                if *present {
                    self.supervised.insert(node.clone());
                } else {
                    self.supervised.remove(node);
                }
                (node, was)
            }
            _ => return None,
        };
        Some(if was && !self.present(node) {
            self.left.insert(node.clone());
            PresenceChange::Gone(node.clone())
        } else {
            if self.present(node) {
                self.left.remove(node);
            }
            PresenceChange::Other
        })
    }

    /// Whether `node` has declared itself alive and is still.
    pub fn alive(&self, node: &str) -> bool {
        self.alive.contains(node)
    }

    /// Whether `node` is worth waiting for: alive, or supervised (running or restarting).
    pub fn present(&self, node: &str) -> bool {
        self.alive.contains(node) || self.supervised.contains(node)
    }

    /// Whether `node` is to be waited for by a node that may have just started: unless it was
    /// seen leave for good. A node learns who is there a moment after it subscribes, and the
    /// first messages of a step can come before that; one not heard of yet is not gone.
    pub fn awaited(&self, node: &str) -> bool {
        !self.left.contains(node)
    }
}

/// The stepper's start-up wait: every other node of the swarm alive within
/// `timeouts.startup_s`, a missing one named with its host; returns who is there.
pub(crate) fn wait_for_swarm(
    events: &Receiver<Incoming>,
    plant: &PlantNodeConfig,
) -> Result<Presence> {
    let mut presence = Presence::default();
    let expected: Vec<String> = plant.expected.iter().map(|(n, _)| n.clone()).collect();
    wait_for_nodes(
        events,
        &expected,
        plant.bus.startup,
        &mut presence,
        &|node| {
            plant
                .expected
                .iter()
                .find(|(n, _)| n == node)
                .map_or_else(|| node.to_string(), |(_, label)| label.clone())
        },
    )?;
    Ok(presence)
}

/// Waits until every node in `expected` has declared itself alive, keeping track of who is
/// there in `presence`; names the missing ones when `timeout` passes, as `label` puts them
/// (with their host, in a swarm across hosts).
pub fn wait_for_nodes(
    events: &Receiver<Incoming>,
    expected: &[String],
    timeout: Duration,
    presence: &mut Presence,
    label: &dyn Fn(&str) -> String,
) -> Result<()> {
    let deadline = Instant::now() + timeout;
    loop {
        let missing: Vec<&str> = expected
            .iter()
            .map(String::as_str)
            .filter(|n| !presence.alive(n))
            .collect();
        if missing.is_empty() {
            return Ok(());
        }
        match events.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
            Ok(event) => {
                presence.update(&event);
            }
            Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => {
                let mut missing: Vec<String> = missing.into_iter().map(label).collect();
                missing.sort_unstable();
                bail!(
                    "these nodes did not come alive within {:.0} s: {} (see their logs in the run folder)",
                    timeout.as_secs_f64(),
                    missing.join(", ")
                );
            }
        }
    }
}

/// The loaded engine, found or provisioned.
pub fn engine() -> anyhow::Result<vavswarm_plant::energyplus::Engine> {
    vavswarm_plant::energyplus::Engine::find_or_provision().context("EnergyPlus 25.2 is needed")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_supervised_node_stays_present_while_it_restarts() {
        let mut p = Presence::default();
        let alive = |alive| Incoming::Alive {
            node: "zone-1".into(),
            alive,
        };
        let supervised = |present| Incoming::Supervised {
            node: "zone-1".into(),
            present,
        };
        assert_eq!(p.update(&supervised(true)), Some(PresenceChange::Other));
        assert_eq!(
            p.update(&alive(true)),
            Some(PresenceChange::Arrived("zone-1".into()))
        );
        // Killed: its own token goes, its supervisor's stays while it restarts.
        assert_eq!(p.update(&alive(false)), Some(PresenceChange::Other));
        assert!(p.present("zone-1") && !p.alive("zone-1"));
        assert_eq!(
            p.update(&alive(true)),
            Some(PresenceChange::Arrived("zone-1".into()))
        );
        // Out of restarts: both go.
        assert_eq!(p.update(&alive(false)), Some(PresenceChange::Other));
        assert_eq!(
            p.update(&supervised(false)),
            Some(PresenceChange::Gone("zone-1".into()))
        );
        assert!(!p.present("zone-1"));
        // A node nobody supervises is gone when its own token goes.
        let mut p = Presence::default();
        p.update(&alive(true));
        assert_eq!(
            p.update(&alive(false)),
            Some(PresenceChange::Gone("zone-1".into()))
        );
        assert_eq!(p.update(&Incoming::Undecodable { key: "x".into() }), None);
    }

    #[test]
    fn waiting_for_nodes_names_the_missing_ones() {
        let (tx, rx) = std::sync::mpsc::channel();
        let expected: Vec<String> = ["zone-0", "zone-1", "controller"]
            .map(String::from)
            .to_vec();
        tx.send(Incoming::Alive {
            node: "zone-1".into(),
            alive: true,
        })
        .unwrap();
        tx.send(Incoming::Alive {
            node: "stranger".into(),
            alive: true,
        })
        .unwrap();
        let mut presence = Presence::default();
        let err = wait_for_nodes(
            &rx,
            &expected,
            Duration::from_millis(50),
            &mut presence,
            &|n| n.to_string(),
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("controller, zone-0") && !err.contains("zone-1"),
            "{err}"
        );
        tx.send(Incoming::Alive {
            node: "zone-1".into(),
            alive: true,
        })
        .unwrap();
        tx.send(Incoming::Alive {
            node: "zone-0".into(),
            alive: true,
        })
        .unwrap();
        tx.send(Incoming::Alive {
            node: "controller".into(),
            alive: true,
        })
        .unwrap();
        wait_for_nodes(
            &rx,
            &expected,
            Duration::from_millis(50),
            &mut presence,
            &|n| n.to_string(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert!(presence.alive("controller") && presence.alive("stranger"));
    }
}
