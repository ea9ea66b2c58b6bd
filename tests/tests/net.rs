//! Hosts in network namespaces, linked over TLS with mutual authentication: zenoh routers
//! and sessions as processes of their own (`vavswarm bench zenoh-probe`), certificates from
//! `vavswarm certs`. Needs root (CI runs as root); without it the tests fail saying so.
//!
//! Every check that something never arrives is bounded by something that did, sent alongside
//! it on the same path.

use std::path::{Path, PathBuf};
use std::time::Duration;

use vavswarm_tests::netns::{Host, Network};
use vavswarm_tests::probe::Probe;
use vavswarm_tests::proxy::DelayProxy;

const RUN: &str = "net-test";
const PORT: u16 = 7447;

fn network(hosts: usize) -> Network {
    Network::new(hosts).unwrap_or_else(|e| panic!("{e}"))
}

fn key(topic: &str) -> String {
    format!("vavswarm/{RUN}/{topic}")
}

/// Certificates for every role on each of `hosts` (from `vavswarm certs`, as a user makes them).
fn certificates(dir: &Path, hosts: &[&Host]) -> PathBuf {
    let out = dir.join("certs");
    let mut certs = vavswarm_tests::vavswarm();
    certs.arg("certs").arg("--out").arg(&out);
    for (i, host) in hosts.iter().enumerate() {
        certs.args(["--host", &format!("h{}={}", i + 1, host.address())]);
    }
    let output = certs.output().unwrap();
    assert!(
        output.status.success(),
        "vavswarm certs failed:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    out
}

fn tls(host: &Host, port: u16) -> String {
    format!("tls/{}:{port}", host.address())
}

/// The flags of a session with `role`'s certificate of host `h<n>`.
fn identity(certs: &Path, n: usize, role: &str) -> Vec<String> {
    vec![
        "--certs".into(),
        certs.display().to_string(),
        "--host".into(),
        format!("h{n}"),
        "--role".into(),
        role.into(),
    ]
}

/// The access control's flags: every role on hosts h1 and h2, by common name.
fn acl() -> Vec<String> {
    let mut flags = vec!["--acl-run".to_string(), RUN.to_string()];
    for n in [1, 2] {
        for role in [
            "plant",
            "site",
            "zone",
            "controller",
            "shadows",
            "recorder",
            "router",
        ] {
            flags.extend(["--allow-cn".to_string(), format!("{role}={role}.h{n}")]);
        }
    }
    flags
}

fn strs(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}

/// Router 1 on h1, router 2 on h2 dialling router 1 (through `via`, if given, instead of
/// router 1's own address).
fn routers(net: &Network, certs: &Path, extra: &[String], via: Option<String>) -> (Probe, Probe) {
    let (h1, h2) = (net.host(0), net.host(1));
    // On the host's address for the other hosts, on loopback for its own nodes.
    let mut args = vec![
        "--mode".to_string(),
        "router".into(),
        "--listen".into(),
        tls(h1, PORT),
        "--listen".into(),
        format!("tls/127.0.0.1:{PORT}"),
    ];
    args.extend(identity(certs, 1, "router"));
    args.extend(extra.iter().cloned());
    let mut r1 = Probe::start(h1, "router 1", &strs(&args));
    r1.wait_open();
    let mut args = vec![
        "--mode".to_string(),
        "router".into(),
        "--listen".into(),
        tls(h2, PORT),
        "--listen".into(),
        format!("tls/127.0.0.1:{PORT}"),
        "--connect".into(),
        via.unwrap_or_else(|| tls(h1, PORT)),
    ];
    args.extend(identity(certs, 2, "router"));
    args.extend(extra.iter().cloned());
    let mut r2 = Probe::start(h2, "router 2", &strs(&args));
    r2.wait_open();
    (r1, r2)
}

/// A client of host `n`'s router, dialled on loopback as a host's own nodes do.
fn client(host: &Host, name: &str, certs: &Path, n: usize, role: &str, extra: &[&str]) -> Probe {
    let mut args = vec![
        "--mode".to_string(),
        "client".into(),
        "--connect".into(),
        format!("tls/127.0.0.1:{PORT}"),
    ];
    args.extend(identity(certs, n, role));
    let mut args = strs(&args);
    args.extend(extra);
    let mut probe = Probe::start(host, name, &args);
    probe.wait_open();
    probe
}

#[test]
fn two_hosts_over_mutual_tls_carry_a_put_and_refuse_sessions_without_a_good_certificate() {
    let net = network(2);
    let dir = tempfile::tempdir().unwrap();
    let certs = certificates(dir.path(), &[net.host(0), net.host(1)]);
    let (_r1, _r2) = routers(&net, &certs, &[], None);
    let (h1, h2) = (net.host(0), net.host(1));
    let record = key("record");
    let mut recorder = client(h1, "recorder", &certs, 1, "recorder", &["--sub", &record]);
    let put = format!("{record}=crossed");
    let _plant = client(h2, "plant", &certs, 2, "plant", &["--put", &put]);
    recorder.wait_for(&format!("SAMPLE {record} crossed"), 3);

    // No certificate: the TLS handshake asks for one, so the session never opens.
    let ca = certs.join("h2/ca.pem").display().to_string();
    let mut bare = Probe::start(
        h2,
        "no certificate",
        &[
            "--mode",
            "client",
            "--connect",
            &tls(h1, PORT),
            "--no-certificate",
            "--ca",
            &ca,
        ],
    );
    let status = bare.wait_exit();
    assert!(!status.success() && !bare.seen.iter().any(|l| l.starts_with("OPEN")));
    // Refused at the link, not for a mistake in its own settings.
    assert!(
        bare.stderr().contains("Unable to connect"),
        "{}",
        bare.stderr()
    );

    // A certificate of another CA, with the right common name.
    let other = dir.path().join("other");
    let output = vavswarm_tests::vavswarm()
        .arg("certs")
        .arg("--out")
        .arg(&other)
        .args([
            "--host",
            &format!("h2={}", h2.address()),
            "--roles",
            "router",
        ])
        .output()
        .unwrap();
    assert!(output.status.success());
    let cert = other.join("h2/router.pem").display().to_string();
    let key_file = other.join("h2/router.key").display().to_string();
    let mut forged = Probe::start(
        h2,
        "another CA",
        &[
            "--mode",
            "client",
            "--connect",
            &tls(h1, PORT),
            "--ca",
            &ca,
            "--cert",
            &cert,
            "--key",
            &key_file,
        ],
    );
    let status = forged.wait_exit();
    assert!(!status.success() && !forged.seen.iter().any(|l| l.starts_with("OPEN")));
    assert!(
        forged.stderr().contains("Unable to connect"),
        "{}",
        forged.stderr()
    );

    // Plain TCP to another host is refused before anything is dialled.
    let mut plain = Probe::start(
        h2,
        "plain tcp",
        &[
            "--mode",
            "client",
            "--connect",
            &format!("tcp/{}:{PORT}", h1.address()),
        ],
    );
    assert!(!plain.wait_exit().success());
    assert!(
        plain.stderr().contains("insecure = true"),
        "{}",
        plain.stderr()
    );

    // The session that could open is still served: the failures above were theirs alone.
    let seen = recorder.seen.len();
    recorder.wait_for(&format!("SAMPLE {record} crossed"), seen + 1);
}

#[test]
fn across_hosts_the_access_control_drops_the_commands_of_a_zone_certificate() {
    let net = network(2);
    let dir = tempfile::tempdir().unwrap();
    let certs = certificates(dir.path(), &[net.host(0), net.host(1)]);
    let (_r1, _r2) = routers(&net, &certs, &acl(), None);
    let (h1, h2) = (net.host(0), net.host(1));
    let command = key("zone/0/command");
    let mut zone = client(h1, "zone", &certs, 1, "zone", &["--sub", &command]);
    // A host with a valid certificate of the zone role, commanding zone 0; it starts first.
    let intrusion = format!("{command}=intruder");
    let mut intruder = client(h2, "intruder", &certs, 2, "zone", &["--put", &intrusion]);
    let order = format!("{command}=controller");
    let _controller = client(
        h2,
        "controller",
        &certs,
        2,
        "controller",
        &["--put", &order],
    );
    zone.wait_for(&format!("SAMPLE {command} controller"), 20);
    zone.drain();
    assert!(
        !zone.seen.iter().any(|l| l.ends_with(" intruder")),
        "{:?}",
        zone.seen
    );
    // The intruder's session was open all along, its puts refused by the routers.
    intruder.drain();
    assert!(intruder.running(), "{}", intruder.stderr());
}

#[test]
fn a_delaying_proxy_between_hosts_carries_the_link_and_a_paused_one_cuts_it() {
    let net = network(2);
    let dir = tempfile::tempdir().unwrap();
    let certs = certificates(dir.path(), &[net.host(0), net.host(1)]);
    let (h1, h2) = (net.host(0), net.host(1));
    // In h2, on loopback (router 1's certificate names 127.0.0.1 too), to router 1.
    let proxy = DelayProxy::start_in(
        h2.namespace(),
        "127.0.0.1:0".parse().unwrap(),
        (h1.address(), PORT).into(),
        Duration::from_millis(50),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let via = format!("tls/{}", proxy.address());
    let (_r1, _r2) = routers(&net, &certs, &[], Some(via));
    let site = key("site");
    let mut controller = client(h1, "controller", &certs, 1, "controller", &["--sub", &site]);
    let _plant = {
        let put = format!("{site}=step");
        client(
            h2,
            "plant",
            &certs,
            2,
            "plant",
            &["--put", &put, "--every-ms", "20"],
        )
    };
    let step = format!("SAMPLE {site} step");
    let steps = |probe: &Probe| probe.seen.iter().filter(|l| **l == step).count();
    controller.wait_for(&step, 3);
    assert!(proxy.connections() >= 1 && proxy.bytes_forwarded() > 0);

    proxy.pause();
    // What was on its way when the link was cut may still land; then nothing does.
    std::thread::sleep(Duration::from_millis(500));
    controller.drain();
    let before = steps(&controller);
    let forwarded = proxy.bytes_forwarded();
    std::thread::sleep(Duration::from_secs(2));
    controller.drain();
    assert_eq!(steps(&controller), before, "samples crossed a cut link");
    assert_eq!(proxy.bytes_forwarded(), forwarded);

    proxy.resume();
    controller.wait_for(&step, before + 3);
}
