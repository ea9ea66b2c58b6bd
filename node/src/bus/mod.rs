//! The zenoh adapter: the only code that touches the transport. Nodes join a swarm's router
//! on an explicit TCP endpoint (no multicast), publish protobuf messages on the keys of
//! [`vavswarm_proto::Keys`], and receive what they subscribed to as typed [`Incoming`] events
//! on a channel, so each node is one loop over events.

use std::collections::HashMap;
use std::sync::Mutex;
use std::sync::mpsc::Sender;

use anyhow::{Result, anyhow, bail};
use vavswarm_proto::v1::*;
use vavswarm_proto::{Keys, Message, Topic};
use zenoh::Wait;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;

use vavswarm_security::acl::{self, Identity};
use vavswarm_security::zenoh_tls::{self, TlsFiles};

/// A message that arrived, decoded by the key it came on.
#[derive(Debug, Clone)]
pub enum Incoming {
    Site(SiteObservation),
    Sensors(u32, ZoneSensors),
    State(u32, ZoneState),
    Command(u32, ZoneCommand),
    /// What shadow controller `.1` would command zone `.0`.
    Shadow(u32, String, ZoneCommand),
    Actuation(u32, ZoneActuation),
    Reading(u32, ZoneReading),
    Episode(EpisodeControl),
    Record(StepRecord),
    RecordAck(RecordAck),
    /// A node's liveliness token appeared (`alive`) or vanished.
    Alive {
        node: String,
        alive: bool,
    },
    /// A supervisor's token for a node appeared (it runs the node, or will restart it) or
    /// vanished (the node is gone for good).
    Supervised {
        node: String,
        present: bool,
    },
    /// Bytes on one of our keys that are not the message that key carries.
    Undecodable {
        key: String,
    },
}

fn decode(topic: &Topic, bytes: &[u8]) -> Option<Incoming> {
    Some(match topic {
        Topic::Site => Incoming::Site(SiteObservation::decode(bytes).ok()?),
        Topic::ZoneSensors(i) => Incoming::Sensors(*i, ZoneSensors::decode(bytes).ok()?),
        Topic::ZoneState(i) => Incoming::State(*i, ZoneState::decode(bytes).ok()?),
        Topic::ZoneCommand(i) => Incoming::Command(*i, ZoneCommand::decode(bytes).ok()?),
        Topic::ZoneActuation(i) => Incoming::Actuation(*i, ZoneActuation::decode(bytes).ok()?),
        Topic::ZoneReading(i) => Incoming::Reading(*i, ZoneReading::decode(bytes).ok()?),
        Topic::ZoneShadow(i, name) => {
            Incoming::Shadow(*i, name.clone(), ZoneCommand::decode(bytes).ok()?)
        }
        Topic::Episode => Incoming::Episode(EpisodeControl::decode(bytes).ok()?),
        Topic::Record => Incoming::Record(StepRecord::decode(bytes).ok()?),
        Topic::RecordAck => Incoming::RecordAck(RecordAck::decode(bytes).ok()?),
        Topic::Alive(_) | Topic::Supervised(_) => return None,
    })
}

/// The largest message a session of the swarm takes, bytes.
pub const MAX_MESSAGE_BYTES: usize = 1 << 20;

fn base_config(mode: &str, low_latency: bool) -> Result<zenoh::Config> {
    let mut config = zenoh::Config::default();
    let set = |config: &mut zenoh::Config, key: &str, value: &str| {
        config
            .insert_json5(key, value)
            .map_err(|e| anyhow!("zenoh config {key}: {e}"))
    };
    set(&mut config, "mode", &format!("\"{mode}\""))?;
    set(&mut config, "scouting/multicast/enabled", "false")?;
    // The largest message of the contract, a step's record, grows by tens of bytes a zone, so
    // a megabyte is far above any building's: a larger one is no message of ours, and zenoh's
    // default limit (1 GiB) would let anyone on the bus fill a node's memory with one (with
    // `low_latency = false`; the low-latency transport does not fragment, so nothing over its
    // batch size passes).
    set(
        &mut config,
        "transport/link/rx/max_message_size",
        &MAX_MESSAGE_BYTES.to_string(),
    )?;
    if low_latency {
        // The low-latency transport has no QoS priorities; both must be set alike on every
        // session of the network, or the sessions do not open.
        set(&mut config, "transport/unicast/lowlatency", "true")?;
        set(&mut config, "transport/unicast/qos/enabled", "false")?;
    }
    Ok(config)
}

/// Starts a zenoh router listening on `endpoint` (e.g. `tcp/127.0.0.1:7447`), with or
/// without the low-latency transport (see `BusConfig::low_latency`).
pub fn start_router(endpoint: &str, low_latency: bool) -> Result<zenoh::Session> {
    start_linked_router(endpoint, &[], low_latency, None)
}

/// How a router of a swarm across hosts guards its links: its host's router certificate
/// (TLS with mutual authentication on every link, nothing else accepted) and, optionally, the
/// access control of run `run_id` by role.
#[derive(Debug, Clone)]
pub struct RouterGuard {
    pub tls: TlsFiles,
    pub access: Option<(String, Vec<Identity>)>,
}

/// Starts a zenoh router listening on `endpoint` and linked to the routers at `links` (a
/// host of a swarm across hosts, to the coordinator's); it dials them again whenever a link
/// drops. With a `guard`, every link is TLS and the access control is on.
pub fn start_linked_router(
    endpoint: &str,
    links: &[String],
    low_latency: bool,
    guard: Option<&RouterGuard>,
) -> Result<zenoh::Session> {
    let mut config = base_config("router", low_latency)?;
    config
        .insert_json5("listen/endpoints", &serde_json::to_string(&[endpoint])?)
        .map_err(|e| anyhow!("zenoh listen endpoint {endpoint}: {e}"))?;
    if !links.is_empty() {
        for (key, value) in [
            ("connect/endpoints", serde_json::to_string(links)?),
            (
                "connect/retry",
                "{ period_init_ms: 100, period_max_ms: 2000, period_increase_factor: 2 }"
                    .to_string(),
            ),
            // Go on while the coordinator is not up yet, or away: the router dials again.
            ("connect/exit_on_failure", "false".to_string()),
            ("connect/timeout_ms", "-1".to_string()),
        ] {
            config
                .insert_json5(key, &value)
                .map_err(|e| anyhow!("zenoh config {key}: {e}"))?;
        }
    }
    if let Some(guard) = guard {
        zenoh_tls::listen_and_connect_tls(&mut config, &guard.tls)?;
        zenoh_tls::tls_only(&mut config)?;
        if let Some((run_id, identities)) = &guard.access {
            acl::apply(&mut config, run_id, identities)?;
        }
    }
    zenoh::open(config)
        .wait()
        .map_err(|e| anyhow!("cannot start the zenoh router on {endpoint}: {e}"))
}

/// A mesh peer's zenoh config: listening on `listen`, linking to each of `peers`, and to no
/// one else (no scouting: with it, two peers that found each other could both dial, and zenoh
/// then closed both links). Each pair of peers is linked by exactly one of them, so the
/// launcher hands each node the endpoints of the nodes started before it; a peer whose link
/// drops keeps dialling that endpoint, so a restarted node is linked again.
fn mesh_config(
    id: &str,
    listen: &str,
    peers: &[MeshPeer],
    low_latency: bool,
) -> Result<zenoh::Config> {
    let mut config = base_config("peer", low_latency)?;
    let dialled: Vec<&str> = peers.iter().map(|p| p.endpoint.as_str()).collect();
    for (key, value) in [
        // Off altogether: with gossip on, even with no autoconnect, 8 launches in 20 had a
        // pair of peers that never linked. (Each peer then warns once that it "cannot
        // de-duplicate data traversing region gateways": there are none here.)
        ("scouting/gossip/enabled", "false".to_string()),
        // `join_mesh` waits for the links itself, naming any that do not come up.
        (
            "open/return_conditions/connect_scouted",
            "false".to_string(),
        ),
        // JSON strings and lists, so any endpoint text arrives quoted as zenoh reads it.
        ("id", serde_json::to_string(id)?),
        ("listen/endpoints", serde_json::to_string(&[listen])?),
        ("connect/endpoints", serde_json::to_string(&dialled)?),
        // Dial again soon: the peer may be starting, or restarting after a crash.
        (
            "connect/retry",
            "{ period_init_ms: 20, period_max_ms: 500, period_increase_factor: 2 }".to_string(),
        ),
    ] {
        config
            .insert_json5(key, &value)
            .map_err(|e| anyhow!("zenoh config {key} = {value}: {e}"))?;
    }
    Ok(config)
}

/// One node of a mesh as the others know it: its zenoh id (the launcher hands them out, so a
/// node can tell which of its links are up) and where it listens.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MeshPeer {
    pub id: String,
    pub endpoint: String,
}

impl MeshPeer {
    /// The ids of a launch's mesh: `count` of them, distinct from any other launch's.
    pub fn ids(count: usize) -> Vec<String> {
        // Nonzero leading digit.
        let base = launch_seed() | (1 << 63);
        (0..count).map(|i| format!("{base:016x}{i:04x}")).collect()
    }
}

impl std::fmt::Display for MeshPeer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}@{}", self.id, self.endpoint)
    }
}

impl std::str::FromStr for MeshPeer {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        let (id, endpoint) = s
            .split_once('@')
            .ok_or_else(|| anyhow!("a mesh peer is <zenoh id>@<endpoint>, not {s:?}"))?;
        Ok(MeshPeer {
            id: id.to_string(),
            endpoint: endpoint.to_string(),
        })
    }
}

/// Starts the launcher's own mesh peer (`me`); the nodes link to it.
pub fn start_mesh_peer(me: &MeshPeer, low_latency: bool) -> Result<zenoh::Session> {
    let endpoint = &me.endpoint;
    zenoh::open(mesh_config(&me.id, endpoint, &[], low_latency)?)
        .wait()
        .map_err(|e| anyhow!("cannot listen on {endpoint} for the swarm's mesh: {e}"))
}

/// `count` free TCP ports on `host` to listen on (the launcher's, a mesh's nodes'), below the
/// kernel's range of ephemeral ports: a port in that range, found free and handed to a node,
/// could be taken as the local port of any outgoing connection before the node listened on it
/// (a test suite run three times at once saw a zone fail to listen three times running). Each
/// launch starts at a random place, so launches side by side rarely try the same ports.
pub fn free_listen_ports(host: &str, count: usize) -> Result<Vec<u16>> {
    let (low, high) = (10_000u16, first_ephemeral_port().max(10_001));
    let span = u32::from(high - low);
    let seed = launch_seed() as u32;
    let mut ports = Vec::with_capacity(count);
    for step in 0..span {
        if ports.len() == count {
            break;
        }
        let port = low + ((seed.wrapping_add(step.wrapping_mul(7919))) % span) as u16;
        if !ports.contains(&port) && std::net::TcpListener::bind((host, port)).is_ok() {
            ports.push(port);
        }
    }
    if ports.len() < count {
        bail!(
            "only {} free ports on {host} below {high} for the swarm to listen on",
            ports.len()
        );
    }
    Ok(ports)
}

/// A launch's mesh nodes as the others will know them: one of `ids` each, listening on a free
/// port of `host` (below the ephemeral range).
pub fn mesh_nodes(host: &str, ids: Vec<String>) -> Result<Vec<MeshPeer>> {
    Ok(free_listen_ports(host, ids.len())?
        .into_iter()
        .zip(ids)
        .map(|(port, id)| MeshPeer {
            id,
            endpoint: format!("tcp/{host}:{port}"),
        })
        .collect())
}

/// The `ZENOH_RUNTIME` of a mesh node in a mesh of `peers` sessions (the launcher's and the
/// nodes'): a receiving thread for each link it can have, and one more. In zenoh a
/// low-latency send made while declaring holds the routing lock and can wait on a task of
/// the receiving runtime; with one receiving thread, that thread blocked on the same lock
/// (handling a peer's declaration) deadlocked the node at start-up (docs/experiments/mesh.md).
/// With a thread for every link, one is always free. (A router's client has one link: it
/// keeps the single thread the lock-step round prefers, `launcher::node_command`.)
pub fn mesh_runtime(peers: usize) -> String {
    format!("(rx: (worker_threads: {}))", peers.max(1))
}

/// The flags that put node `index` of `nodes` into a mesh: where it listens, and a `--peer`
/// for `first` (the launcher's peer) and for every node started before it.
pub fn mesh_flags(first: &MeshPeer, nodes: &[MeshPeer], index: usize) -> Vec<String> {
    let mut flags = vec!["--listen".to_string(), nodes[index].to_string()];
    for peer in std::iter::once(first).chain(&nodes[..index]) {
        flags.extend(["--peer".to_string(), peer.to_string()]);
    }
    flags
}

/// A number that differs between launches: the clock's nanoseconds, with the process id to
/// tell apart launches in the same instant.
pub fn launch_seed() -> u64 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    nanos ^ u64::from(std::process::id()).rotate_left(40)
}

/// The first port of the kernel's ephemeral range (Linux's default where it cannot be read).
fn first_ephemeral_port() -> u16 {
    std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|range| range.split_whitespace().next()?.parse().ok())
        .unwrap_or(32768)
}

/// One node's connection to its swarm.
pub struct Bus {
    session: zenoh::Session,
    pub keys: Keys,
    /// One declared publisher per key put on: zenoh then resolves the key's routes once,
    /// not on every message, which costs the router CPU on every step.
    publishers: Mutex<HashMap<String, Publisher<'static>>>,
    subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    liveliness: Vec<zenoh::liveliness::LivelinessToken>,
}

impl Bus {
    /// Connects to the router at `endpoint` as a client of run `run_id`, with the router's
    /// transport setting, and over TLS with these files (the node's certificate) if given.
    pub fn connect(
        endpoint: &str,
        run_id: &str,
        low_latency: bool,
        tls: Option<&TlsFiles>,
    ) -> Result<Bus> {
        Keys::new(run_id)?; // a bad run id fails before any connection is made
        let mut config = base_config("client", low_latency)?;
        config
            .insert_json5("connect/endpoints", &serde_json::to_string(&[endpoint])?)
            .map_err(|e| anyhow!("zenoh connect endpoint {endpoint}: {e}"))?;
        if let Some(files) = tls {
            zenoh_tls::connect_tls(&mut config, files)?;
            zenoh_tls::tls_only(&mut config)?;
        }
        let session = zenoh::open(config)
            .wait()
            .map_err(|e| anyhow!("cannot reach the swarm's zenoh router at {endpoint}: {e}"))?;
        Bus::attach(session, run_id)
    }

    /// [`Bus::connect`], tried again every 100 ms until `within` has passed: a router that is
    /// just starting (a joining host's, the bench's host b) refuses connections for a moment.
    pub fn connect_within(
        endpoint: &str,
        run_id: &str,
        low_latency: bool,
        tls: Option<&TlsFiles>,
        within: std::time::Duration,
    ) -> Result<Bus> {
        Keys::new(run_id)?;
        let deadline = std::time::Instant::now() + within;
        loop {
            match Bus::connect(endpoint, run_id, low_latency, tls) {
                Ok(bus) => return Ok(bus),
                Err(e) if std::time::Instant::now() >= deadline => return Err(e),
                Err(_) => std::thread::sleep(std::time::Duration::from_millis(100)),
            }
        }
    }

    /// Joins a mesh as peer `me`, linked to each of `peers`; returns once every one of those
    /// links is up, so that a node declared alive after it can reach, and be reached by,
    /// every node started before it.
    pub fn join_mesh(
        me: &MeshPeer,
        peers: &[MeshPeer],
        run_id: &str,
        low_latency: bool,
        within: std::time::Duration,
    ) -> Result<Bus> {
        Keys::new(run_id)?;
        let session = zenoh::open(mesh_config(&me.id, &me.endpoint, peers, low_latency)?)
            .wait()
            .map_err(|e| anyhow!("cannot join the swarm's mesh on {}: {e}", me.endpoint))?;
        let started = std::time::Instant::now();
        let deadline = started + within;
        // Said once, after a while, so that a mesh that never forms leaves in this node's log
        // which of its links were missing (one CI run had a node that never came alive).
        let mut reported = false;
        loop {
            let linked: Vec<String> = session
                .info()
                .peers_zid()
                .wait()
                .map(|id| id.to_string())
                .collect();
            let missing: Vec<String> = peers
                .iter()
                .filter(|p| !linked.contains(&p.id))
                .map(|p| p.endpoint.clone())
                .collect();
            if missing.is_empty() {
                tracing::info!(
                    links = peers.len(),
                    ms = started.elapsed().as_millis() as u64,
                    "mesh links up"
                );
                break;
            }
            if !reported && started.elapsed() >= std::time::Duration::from_secs(5) {
                tracing::warn!(
                    missing = missing.join(", "),
                    "still no mesh link to these endpoints after 5 s"
                );
                reported = true;
            }
            if std::time::Instant::now() >= deadline {
                bail!(
                    "no mesh link to {} within {:.0} s (the nodes started before this one listen there): see their logs in the run folder",
                    missing.join(", "),
                    within.as_secs_f64()
                );
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        Bus::attach(session, run_id)
    }

    /// Uses an open session (e.g. the launcher's router) for run `run_id`.
    pub fn attach(session: zenoh::Session, run_id: &str) -> Result<Bus> {
        Ok(Bus {
            session,
            keys: Keys::new(run_id)?,
            publishers: Mutex::new(HashMap::new()),
            subscribers: Vec::new(),
            liveliness: Vec::new(),
        })
    }

    /// Publishes `message` on `topic`. Never dropped under load (a lost step record is a
    /// hole in the KPIs), and never held back for batching (every message is on the critical
    /// path of a lock-step round).
    pub fn put(&self, topic: &Topic, message: &impl Message) -> Result<()> {
        let key = self.keys.key(topic);
        let publishers = self.declared(std::slice::from_ref(&key))?;
        publishers[&key]
            .put(message.encode_to_vec())
            .wait()
            .map_err(|e| anyhow!("cannot publish on {key}: {e}"))
    }

    /// Declares now the publishers of `topics` that [`Bus::put`] would otherwise declare at
    /// its first message on each. A node calls this before it declares itself alive: a
    /// publisher's declaration takes zenoh's routing lock and goes to every peer, and in
    /// zenoh a peer declaring while a later node links to it can deadlock
    /// (docs/experiments/mesh.md), so in a mesh nothing is declared after the alive token.
    pub fn declare_publishers(&self, topics: impl IntoIterator<Item = Topic>) -> Result<()> {
        let keys: Vec<String> = topics.into_iter().map(|t| self.keys.key(&t)).collect();
        self.declared(&keys).map(drop)
    }

    /// The publishers, with one declared on each of `keys` that had none.
    fn declared(
        &self,
        keys: &[String],
    ) -> Result<std::sync::MutexGuard<'_, HashMap<String, Publisher<'static>>>> {
        let mut publishers = self
            .publishers
            .lock()
            .map_err(|_| anyhow!("the bus's publishers were poisoned by a panic"))?;
        for key in keys {
            if !publishers.contains_key(key) {
                let publisher = self
                    .session
                    .declare_publisher(key.clone())
                    .congestion_control(CongestionControl::Block)
                    .express(true)
                    .wait()
                    .map_err(|e| anyhow!("cannot declare a publisher on {key}: {e}"))?;
                publishers.insert(key.clone(), publisher);
            }
        }
        Ok(publishers)
    }

    /// Delivers every message on `key_expr` (a key of this run, wildcards allowed) to `events`.
    pub fn subscribe(&mut self, key_expr: &str, events: Sender<Incoming>) -> Result<()> {
        let keys = self.keys.clone();
        let subscriber = self
            .session
            .declare_subscriber(key_expr.to_string())
            .callback(move |sample| {
                let key = sample.key_expr().as_str();
                let Some(topic) = keys.parse(key) else { return };
                let bytes = sample.payload().to_bytes();
                let event = decode(&topic, &bytes).unwrap_or(Incoming::Undecodable {
                    key: key.to_string(),
                });
                let _ = events.send(event);
            })
            .wait()
            .map_err(|e| anyhow!("cannot subscribe to {key_expr}: {e}"))?;
        self.subscribers.push(subscriber);
        Ok(())
    }

    /// Declares this node alive for as long as the bus lives.
    pub fn declare_alive(&mut self, node: &str) -> Result<()> {
        let token = self.declare_token(&Topic::Alive(node.to_string()))?;
        tracing::info!(node, "declared alive");
        self.liveliness.push(token);
        Ok(())
    }

    /// A liveliness token on `topic` (an `Alive` or `Supervised` one), there until dropped.
    pub fn declare_token(&self, topic: &Topic) -> Result<zenoh::liveliness::LivelinessToken> {
        let key = self.keys.key(topic);
        self.session
            .liveliness()
            .declare_token(key.clone())
            .wait()
            .map_err(|e| anyhow!("cannot declare liveliness on {key}: {e}"))
    }

    /// Delivers the nodes that are alive now, and every later arrival and departure; and the
    /// same of the supervisors' tokens for their nodes.
    pub fn watch_alive(&mut self, events: Sender<Incoming>) -> Result<()> {
        for key_expr in [self.keys.all_alive(), self.keys.all_supervised()] {
            let keys = self.keys.clone();
            let events = events.clone();
            let subscriber = self
                .session
                .liveliness()
                .declare_subscriber(key_expr)
                .history(true)
                .callback(move |sample| {
                    let present = sample.kind() == SampleKind::Put;
                    let event = match keys.parse(sample.key_expr().as_str()) {
                        Some(Topic::Alive(node)) => Incoming::Alive {
                            node,
                            alive: present,
                        },
                        Some(Topic::Supervised(node)) => Incoming::Supervised { node, present },
                        _ => return,
                    };
                    let _ = events.send(event);
                })
                .wait()
                .map_err(|e| anyhow!("cannot watch liveliness: {e}"))?;
            self.subscribers.push(subscriber);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use std::time::Duration;

    /// An outside session puts a small message, then one over [`MAX_MESSAGE_BYTES`], on a
    /// key a node of ours hears: the node gets the first and never the second. Without the
    /// low-latency transport, which fragments large messages (the low-latency one does not,
    /// and drops what does not fit its batch): there the limit is what stops it.
    #[test]
    fn a_message_over_the_size_limit_never_reaches_a_node() {
        use vavswarm_proto::v1::ZoneSensors;
        use zenoh::Wait;
        let port = free_listen_ports("127.0.0.1", 1).unwrap()[0];
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let _router = start_router(&endpoint, false).unwrap();
        let mut bus =
            Bus::connect_within(&endpoint, "size-test", false, None, Duration::from_secs(5))
                .unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        let key = bus.keys.key(&Topic::ZoneSensors(0));
        bus.subscribe(&key, tx).unwrap();
        // Someone else's session, with zenoh's defaults but the swarm's transport.
        let mut config = zenoh::Config::default();
        for (k, v) in [
            ("mode", "\"client\"".to_string()),
            ("scouting/multicast/enabled", "false".into()),
            ("connect/endpoints", format!("[\"{endpoint}\"]")),
        ] {
            config.insert_json5(k, &v).unwrap();
        }
        let outsider = zenoh::open(config).wait().unwrap();
        std::thread::sleep(Duration::from_millis(300));
        let small = ZoneSensors {
            zone: 0,
            temperature_c: 21.0,
            ..Default::default()
        };
        outsider.put(&key, small.encode_to_vec()).wait().unwrap();
        let heard = rx
            .recv_timeout(Duration::from_secs(5))
            .expect("the small one");
        assert!(matches!(heard, Incoming::Sensors(0, _)), "{heard:?}");
        outsider
            .put(&key, vec![0x55u8; 2 * MAX_MESSAGE_BYTES])
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait()
            .unwrap();
        match rx.recv_timeout(Duration::from_secs(5)) {
            Err(_) => {}
            Ok(event) => panic!(
                "a {} byte message reached the node: {event:?}",
                2 * MAX_MESSAGE_BYTES
            ),
        }
    }

    #[test]
    fn a_mesh_peer_reads_back_what_it_writes_and_names_a_bad_one() {
        let peer = MeshPeer {
            id: "8000000000000001000a".into(),
            endpoint: "tcp/127.0.0.1:7447".into(),
        };
        let text = peer.to_string();
        assert_eq!(text, "8000000000000001000a@tcp/127.0.0.1:7447");
        assert_eq!(text.parse::<MeshPeer>().unwrap(), peer);
        let err = "tcp/127.0.0.1:7447".parse::<MeshPeer>().unwrap_err();
        assert!(err.to_string().contains("<zenoh id>@<endpoint>"), "{err}");
    }

    #[test]
    fn listen_ports_are_distinct_free_and_below_the_ephemeral_range() {
        let ports = free_listen_ports("127.0.0.1", 12).unwrap();
        let distinct: std::collections::BTreeSet<&u16> = ports.iter().collect();
        assert_eq!(distinct.len(), 12);
        for port in &ports {
            assert!((10_000..first_ephemeral_port()).contains(port), "{port}");
            std::net::TcpListener::bind(("127.0.0.1", *port)).unwrap();
        }
    }

    #[test]
    fn mesh_ids_are_distinct_and_zenoh_takes_them() {
        let ids = MeshPeer::ids(10);
        let distinct: std::collections::BTreeSet<&String> = ids.iter().collect();
        assert_eq!(distinct.len(), 10);
        for id in &ids {
            // zenoh refuses an id it cannot use, so a bad one fails here, not in a node.
            mesh_config(id, "tcp/127.0.0.1:0", &[], true).unwrap_or_else(|e| panic!("{id}: {e}"));
        }
    }
}
