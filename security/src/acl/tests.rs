//! The access control on real zenoh sessions: a router on loopback TLS with the rules of one
//! run, and a client session per role, each with its own certificate. Every check that
//! something never arrives is bounded by something that did: a message allowed on the same
//! path, sent alongside it, so a slow machine can only make the test slower.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use zenoh::Wait;

use super::*;
use crate::certs::{self, Layout};
use crate::usrpwd;
use crate::zenoh_tls::{self, TlsFiles};

const RUN: &str = "acl-test";
const HOST: &str = "ws1";

/// A session of the swarm's default transport (low latency, so no QoS), which every session
/// of a network must share.
fn config(mode: &str) -> zenoh::Config {
    let mut config = zenoh::Config::default();
    for (key, value) in [
        ("mode", format!("\"{mode}\"")),
        ("scouting/multicast/enabled", "false".into()),
        ("transport/unicast/lowlatency", "true".into()),
        ("transport/unicast/qos/enabled", "false".into()),
    ] {
        config.insert_json5(key, &value).unwrap();
    }
    config
}

/// A loopback port no one listens on, below the ephemeral range (where the clients' own ports
/// come from), starting from one this process picks so that test binaries run side by side.
fn free_port() -> u16 {
    use std::sync::atomic::{AtomicU16, Ordering};
    static NEXT: AtomicU16 = AtomicU16::new(0);
    let start = 20_000 + (std::process::id() % 10_000) as u16;
    loop {
        let port = start + NEXT.fetch_add(1, Ordering::Relaxed) % 2_000;
        if std::net::TcpListener::bind(("127.0.0.1", port)).is_ok() {
            return port;
        }
    }
}

/// A TLS router on loopback with the run's access control for every role on `HOST`.
struct Fixture {
    layout: Layout,
    endpoint: String,
    _router: zenoh::Session,
    _dir: tempfile::TempDir,
}

impl Fixture {
    fn new() -> Fixture {
        let dir = tempfile::tempdir().unwrap();
        let layout = Layout::new(dir.path());
        certs::make(
            &layout,
            &[format!("{HOST}=127.0.0.1").parse().unwrap()],
            &[],
            1,
        )
        .unwrap();
        let endpoint = format!("tls/127.0.0.1:{}", free_port());
        let mut router = config("router");
        router
            .insert_json5(
                "listen/endpoints",
                &serde_json::to_string(&[&endpoint]).unwrap(),
            )
            .unwrap();
        zenoh_tls::listen_tls(
            &mut router,
            &TlsFiles::in_layout(&layout, HOST, Role::Router),
        )
        .unwrap();
        zenoh_tls::tls_only(&mut router).unwrap();
        let identities: Vec<Identity> = Role::ALL
            .iter()
            .map(|&role| Identity::certificate(role, HOST))
            .collect();
        apply(&mut router, RUN, &identities).unwrap();
        let router = zenoh::open(router).wait().unwrap();
        Fixture {
            layout,
            endpoint,
            _router: router,
            _dir: dir,
        }
    }

    /// A client session with `role`'s certificate.
    fn session(&self, role: Role) -> zenoh::Session {
        let mut client = config("client");
        client
            .insert_json5(
                "connect/endpoints",
                &serde_json::to_string(&[&self.endpoint]).unwrap(),
            )
            .unwrap();
        zenoh_tls::connect_tls(&mut client, &TlsFiles::in_layout(&self.layout, HOST, role))
            .unwrap();
        zenoh::open(client)
            .wait()
            .unwrap_or_else(|e| panic!("{role} cannot open a session: {e}"))
    }
}

fn key(topic: &str) -> String {
    format!("vavswarm/{RUN}/{topic}")
}

/// Payloads received, by key.
type Seen = Arc<Mutex<BTreeMap<String, Vec<String>>>>;

fn subscribe(
    session: &zenoh::Session,
    key_expr: &str,
    seen: &Seen,
) -> zenoh::pubsub::Subscriber<()> {
    let seen = seen.clone();
    session
        .declare_subscriber(key_expr.to_string())
        .callback(move |sample| {
            let payload = sample.payload().try_to_string().unwrap().into_owned();
            seen.lock()
                .unwrap()
                .entry(sample.key_expr().as_str().to_string())
                .or_default()
                .push(payload);
        })
        .wait()
        .unwrap()
}

/// Waits until `done` holds, putting `puts` (session, key, payload) every 20 ms meanwhile.
fn put_until(puts: &[(&zenoh::Session, String, String)], what: &str, done: impl Fn() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(60);
    while !done() {
        assert!(Instant::now() < deadline, "never happened: {what}");
        for (session, key, payload) in puts {
            // A denied put fails nowhere but in the router: the put itself succeeds.
            session.put(key.clone(), payload.clone()).wait().unwrap();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_zone_certificate_cannot_command_a_zone_and_the_controller_can() {
    let fixture = Fixture::new();
    let zone = fixture.session(Role::Zone);
    let intruder = fixture.session(Role::Zone);
    let controller = fixture.session(Role::Controller);
    let seen: Seen = Arc::default();
    let _sub = subscribe(&zone, &key("zone/0/command"), &seen);
    let command = key("zone/0/command");
    let received = |payload: &str| {
        seen.lock()
            .unwrap()
            .get(&command)
            .map_or(0, |v| v.iter().filter(|p| *p == payload).count())
    };
    // The intruder puts first on every round, so whatever reaches the zone from the
    // controller would have been preceded by it.
    put_until(
        &[
            (&intruder, command.clone(), "intruder".into()),
            (&controller, command.clone(), "controller".into()),
        ],
        "the controller's commands reach the zone",
        || received("controller") >= 20,
    );
    assert_eq!(received("intruder"), 0, "{:?}", seen.lock().unwrap());
}

#[test]
fn each_role_reads_only_what_it_reads_and_writes_only_what_it_writes() {
    let fixture = Fixture::new();
    let topics = [
        "site",
        "zone/0/sensors",
        "zone/0/state",
        "zone/0/command",
        "zone/0/actuation",
        "zone/0/reading",
        "zone/0/shadow/pid",
        "episode",
        "record",
        "record/ack",
    ];
    // Written out here, not derived from `rules`, so that a change to the rules shows.
    let readers = |topic: &str| -> BTreeSet<Role> {
        use Role::*;
        match topic {
            "site" | "zone/0/state" => [Controller, Shadows, Router].into(),
            "zone/0/sensors" => [Zone, Router].into(),
            "zone/0/command" => [Zone, Recorder, Router].into(),
            "zone/0/actuation" | "record/ack" => [Plant, Site, Router].into(),
            "zone/0/reading" => [Site, Router].into(),
            "zone/0/shadow/pid" | "record" => [Recorder, Router].into(),
            "episode" => Role::ALL.into(),
            _ => unreachable!(),
        }
    };
    let writers = |topic: &str| -> BTreeSet<Role> {
        use Role::*;
        match topic {
            "site" | "zone/0/sensors" | "record" | "episode" => [Plant, Site, Router].into(),
            "zone/0/state" | "zone/0/actuation" | "zone/0/reading" => [Zone, Router].into(),
            "zone/0/command" => [Controller, Router].into(),
            "zone/0/shadow/pid" => [Shadows, Router].into(),
            "record/ack" => [Recorder, Router].into(),
            _ => unreachable!(),
        }
    };
    let sessions: Vec<(Role, zenoh::Session)> = Role::ALL
        .iter()
        .map(|&role| (role, fixture.session(role)))
        .collect();
    let mut seen_by: BTreeMap<Role, Seen> = BTreeMap::new();
    let mut subscribers = Vec::new();
    for (role, session) in &sessions {
        let seen: Seen = Arc::default();
        for topic in topics {
            subscribers.push(subscribe(session, &key(topic), &seen));
        }
        seen_by.insert(*role, seen);
    }
    // Every role puts on every topic, its name as the payload.
    let mut puts = Vec::new();
    for (role, session) in &sessions {
        for topic in topics {
            puts.push((session, key(topic), role.to_string()));
        }
    }
    // What reached `reader` through the router: a session's own puts reach its own
    // subscribers inside the session, where no access control applies, so they are left out.
    let got = |reader: Role, topic: &str| -> BTreeSet<String> {
        seen_by[&reader]
            .lock()
            .unwrap()
            .get(&key(topic))
            .map(|v| v.iter().filter(|p| *p != reader.name()).cloned().collect())
            .unwrap_or_default()
    };
    let missing = || -> Vec<String> {
        let mut missing = Vec::new();
        for topic in topics {
            for reader in readers(topic) {
                for writer in writers(topic) {
                    if writer != reader && !got(reader, topic).contains(writer.name()) {
                        missing.push(format!("{reader} <- {writer} on {topic}"));
                    }
                }
            }
        }
        missing
    };
    let puts_ref: Vec<(&zenoh::Session, String, String)> = puts
        .iter()
        .map(|(s, k, p)| (*s, k.clone(), p.clone()))
        .collect();
    put_until(
        &puts_ref,
        "every allowed reader hears every allowed writer",
        || missing().is_empty(),
    );
    for topic in topics {
        for (reader, _) in &sessions {
            let expected: BTreeSet<String> = if readers(topic).contains(reader) {
                writers(topic)
                    .into_iter()
                    .filter(|w| w != reader)
                    .map(|w| w.to_string())
                    .collect()
            } else {
                BTreeSet::new()
            };
            assert_eq!(got(*reader, topic), expected, "{reader} on {topic}");
        }
    }
}

#[test]
fn a_role_declares_only_its_own_liveliness_token_and_everyone_sees_the_others() {
    let fixture = Fixture::new();
    let watcher = fixture.session(Role::Plant);
    let alive: Arc<Mutex<Vec<String>>> = Arc::default();
    let seen = alive.clone();
    let _watch = watcher
        .liveliness()
        .declare_subscriber(key("alive/*"))
        .history(true)
        .callback(move |sample| {
            seen.lock().unwrap().push(
                sample
                    .key_expr()
                    .as_str()
                    .rsplit('/')
                    .next()
                    .unwrap()
                    .to_string(),
            );
        })
        .wait()
        .unwrap();
    let zone = fixture.session(Role::Zone);
    // A zone posing as the controller would keep the zones from falling back when the real
    // one is gone; it is declared before the zone's own token, on the same link.
    let _fake = zone
        .liveliness()
        .declare_token(key("alive/controller"))
        .wait()
        .unwrap();
    let _own = zone
        .liveliness()
        .declare_token(key("alive/zone-0"))
        .wait()
        .unwrap();
    let has = |node: &str| alive.lock().unwrap().iter().any(|n| n == node);
    let deadline = Instant::now() + Duration::from_secs(60);
    while !has("zone-0") {
        assert!(Instant::now() < deadline, "the zone's token never arrived");
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(!has("controller"), "{:?}", alive.lock().unwrap());
    let controller = fixture.session(Role::Controller);
    let _real = controller
        .liveliness()
        .declare_token(key("alive/controller"))
        .wait()
        .unwrap();
    while !has("controller") {
        assert!(
            Instant::now() < deadline,
            "the controller's token never arrived"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn a_session_of_an_unknown_name_or_another_run_gets_nothing() {
    let fixture = Fixture::new();
    // A certificate of the same CA, for a host the access control does not list.
    certs::make(
        &fixture.layout,
        &["stranger=127.0.0.1".parse().unwrap()],
        &[Role::Controller],
        1,
    )
    .unwrap();
    let mut client = config("client");
    client
        .insert_json5(
            "connect/endpoints",
            &serde_json::to_string(&[&fixture.endpoint]).unwrap(),
        )
        .unwrap();
    zenoh_tls::connect_tls(
        &mut client,
        &TlsFiles::in_layout(&fixture.layout, "stranger", Role::Controller),
    )
    .unwrap();
    let stranger = zenoh::open(client).wait().unwrap();
    let controller = fixture.session(Role::Controller);
    let zone = fixture.session(Role::Zone);
    let seen: Seen = Arc::default();
    let _sub = subscribe(&zone, &key("zone/0/command"), &seen);
    let _other_run = subscribe(&zone, "vavswarm/other-run/zone/0/command", &seen);
    let command = key("zone/0/command");
    put_until(
        &[
            (&stranger, command.clone(), "stranger".into()),
            (
                &controller,
                "vavswarm/other-run/zone/0/command".into(),
                "other run".into(),
            ),
            (&controller, command.clone(), "controller".into()),
        ],
        "the controller's commands reach the zone",
        || {
            seen.lock()
                .unwrap()
                .get(&command)
                .is_some_and(|v| v.len() >= 20)
        },
    );
    let seen = seen.lock().unwrap();
    assert!(seen[&command].iter().all(|p| p == "controller"), "{seen:?}");
    assert!(
        !seen.contains_key("vavswarm/other-run/zone/0/command"),
        "{seen:?}"
    );
}

#[test]
fn identities_that_would_widen_the_rules_are_refused() {
    let err = access_control(
        RUN,
        &[Identity {
            role: Role::Zone,
            common_name: None,
            username: None,
        }],
    )
    .unwrap_err();
    assert_eq!(err, AclError::Anonymous(Role::Zone));
    let err = access_control(
        RUN,
        &[
            Identity::common_name(Role::Zone, "box"),
            Identity::common_name(Role::Controller, "box"),
        ],
    )
    .unwrap_err();
    assert!(err.to_string().contains("common name box"), "{err}");
    assert!(matches!(
        access_control("bad/run", &[]),
        Err(AclError::Run(_))
    ));
    assert!(matches!(
        access_control(RUN, &[Identity::username(Role::Zone, " ")]),
        Err(AclError::Empty(Role::Zone))
    ));
    // The same name as a common name and as a username is two different subjects.
    access_control(
        RUN,
        &[
            Identity::common_name(Role::Zone, "box"),
            Identity::username(Role::Controller, "box"),
        ],
    )
    .unwrap();
}

#[test]
fn every_rule_says_why_and_stays_on_the_run() {
    let section = access_control(
        RUN,
        &Role::ALL
            .iter()
            .map(|&r| Identity::certificate(r, HOST))
            .collect::<Vec<_>>(),
    )
    .unwrap();
    for role in Role::ALL {
        for rule in rules(role) {
            assert!(rule.why.len() > 10, "{role} {rule:?}");
        }
    }
    for rule in section["rules"].as_array().unwrap() {
        for key in rule["key_exprs"].as_array().unwrap() {
            assert!(
                key.as_str()
                    .unwrap()
                    .starts_with(&format!("vavswarm/{RUN}/")),
                "{rule}"
            );
        }
    }
    assert_eq!(section["default_permission"], "deny");
}

/// A router that requires a user and password from every session, over loopback TCP.
fn usrpwd_router(dir: &std::path::Path) -> (zenoh::Session, String) {
    let dictionary = dir.join("users.txt");
    usrpwd::write_dictionary(
        &dictionary,
        &[("zone.ws1", "zone-pw"), ("controller.ws1", "controller-pw")],
    )
    .unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut router = config("router");
    router
        .insert_json5(
            "listen/endpoints",
            &serde_json::to_string(&[&endpoint]).unwrap(),
        )
        .unwrap();
    usrpwd::require(&mut router, &dictionary).unwrap();
    apply(
        &mut router,
        RUN,
        &[
            Identity::username(Role::Zone, "zone.ws1"),
            Identity::username(Role::Controller, "controller.ws1"),
        ],
    )
    .unwrap();
    (zenoh::open(router).wait().unwrap(), endpoint)
}

fn usrpwd_session(
    endpoint: &str,
    credentials: Option<(&str, &str)>,
) -> zenoh::Result<zenoh::Session> {
    let mut client = config("client");
    client
        .insert_json5(
            "connect/endpoints",
            &serde_json::to_string(&[endpoint]).unwrap(),
        )
        .unwrap();
    if let Some((user, password)) = credentials {
        usrpwd::credentials(&mut client, user, password).unwrap();
    }
    zenoh::open(client).wait()
}

#[test]
fn a_wrong_password_or_none_opens_no_session_and_users_have_their_roles() {
    let dir = tempfile::tempdir().unwrap();
    let (_router, endpoint) = usrpwd_router(dir.path());
    for credentials in [
        Some(("zone.ws1", "controller-pw")),
        Some(("nobody", "zone-pw")),
        None,
    ] {
        assert!(
            usrpwd_session(&endpoint, credentials).is_err(),
            "{credentials:?} opened a session"
        );
    }
    let zone = usrpwd_session(&endpoint, Some(("zone.ws1", "zone-pw"))).unwrap();
    let intruder = usrpwd_session(&endpoint, Some(("zone.ws1", "zone-pw"))).unwrap();
    let controller = usrpwd_session(&endpoint, Some(("controller.ws1", "controller-pw"))).unwrap();
    let seen: Seen = Arc::default();
    let _sub = subscribe(&zone, &key("zone/0/command"), &seen);
    let command = key("zone/0/command");
    put_until(
        &[
            (&intruder, command.clone(), "intruder".into()),
            (&controller, command.clone(), "controller".into()),
        ],
        "the controller's commands reach the zone",
        || {
            seen.lock()
                .unwrap()
                .get(&command)
                .is_some_and(|v| v.len() >= 20)
        },
    );
    assert!(
        seen.lock().unwrap()[&command]
            .iter()
            .all(|p| p == "controller"),
        "{:?}",
        seen.lock().unwrap()
    );
}
