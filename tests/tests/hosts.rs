//! Whole swarms across hosts that are network namespaces on one bridge: `vavswarm launch` on
//! the coordinator, `vavswarm join` on the other host, every link TLS with mutual
//! authentication and every router enforcing the access control by role, certificates from
//! `vavswarm certs`. The real engine, real processes, real sockets. Needs root (CI runs as
//! root); without it the tests fail saying so.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

use vavswarm_tests::netns::{Host, Network};
use vavswarm_tests::probe::Probe;
use vavswarm_tests::proxy::DelayProxy;

const PORT: u16 = 7447;

fn network(hosts: usize) -> Network {
    Network::new(hosts).unwrap_or_else(|e| panic!("{e}"))
}

/// Certificates for every role on hosts `a` and `b`, as a user makes them; host a's also
/// name `also` (where a proxy in front of it is dialled).
fn certificates(dir: &Path, net: &Network, also: &str) -> PathBuf {
    let out = dir.join("certs");
    let output = vavswarm_tests::vavswarm()
        .args(["certs", "--out"])
        .arg(&out)
        .args(["--host", &format!("a={},{also}", net.host(0).address())])
        .args(["--host", &format!("b={}", net.host(1).address())])
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "vavswarm certs failed:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    out
}

/// January days `begin`..`end` of plan A, a PID controller (its commands follow the zones'
/// states, so a decision on a stale state would show in the records), with `extra` added.
fn swarm_text(name: &str, top: &str, end: &str, extra: &str) -> String {
    format!(
        "name = \"{name}\"\n{top}\n[scenario]\nplan = \"plan-a\"\nvariant = \"open\"\nlocation = \"greenville\"\n\
         run_period = {{ begin = \"01-04\", end = \"{end}\" }}\n[controller]\nkind = \"pid\"\n{extra}\n"
    )
}

/// The swarm file of hosts a (the coordinator: plant, recorder, zones 0-2) and b (zones
/// 3-5), the controller on `controller_on`, host a reached at `a_at` (its own address, or a
/// proxy's). Named after the run and where host a is reached.
fn across(
    dir: &Path,
    run_id: &str,
    end: &str,
    a_at: (String, u16),
    b: &Host,
    certs: &Path,
    controller_on: &str,
) -> PathBuf {
    let extra = format!(
        "[[hosts]]\nname = \"a\"\naddress = \"{}\"\nport = {}\n\
         [[hosts]]\nname = \"b\"\naddress = \"{}\"\nport = {PORT}\n\
         [placement]\ncontroller = \"{controller_on}\"\nzones = {{ \"3-5\" = \"b\" }}\n\
         [security]\ncerts = \"{}\"\n",
        a_at.0,
        a_at.1,
        b.address(),
        certs.display()
    );
    let path = dir.join(format!("{run_id}-via-{}.toml", a_at.0));
    std::fs::write(
        &path,
        swarm_text("across", &format!("run_id = \"{run_id}\""), end, &extra),
    )
    .unwrap();
    path
}

/// The same days in one process: the records every swarm must reproduce.
fn in_process(dir: &Path, end: &str) -> String {
    let file = dir.join("one-process.toml");
    std::fs::write(&file, swarm_text("one-process", "", end, "")).unwrap();
    let out = dir.join("one-process");
    vavswarm_tests::succeeded(
        vavswarm_tests::vavswarm()
            .args(["launch", "--in-process", "--quiet", "--json", "--out"])
            .arg(&out)
            .arg(&file),
    );
    std::fs::read_to_string(out.join("steps.csv")).unwrap()
}

/// `vavswarm launch` (coordinator) or `vavswarm join --host b` inside `host`'s namespace.
fn start(host: &Host, verb: &[&str], swarm: &Path, out: &Path) -> Child {
    host.command(vavswarm_tests::vavswarm_exe())
        .args(verb)
        .args(["--quiet", "--out"])
        .arg(out)
        .arg(swarm)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Hosts a and b of `net` running `run_id` over `end`'s days (host b joined first), once the
/// plant has stepped a day: the coordinator's `launch`, host b's `join`, a's run folder.
fn running_across(
    net: &Network,
    dir: &Path,
    run_id: &str,
    end: &str,
    controller_on: &str,
) -> (Child, Child, PathBuf) {
    let (a, b) = (net.host(0), net.host(1));
    let certs = certificates(dir, net, "127.0.0.1");
    let swarm = across(
        dir,
        run_id,
        end,
        (a.address().to_string(), PORT),
        b,
        &certs,
        controller_on,
    );
    let join = start(b, &["join", "--host", "b"], &swarm, &dir.join("b"));
    let launch = start(a, &["launch", "--json"], &swarm, &dir.join("a"));
    let run_dir = dir.join("a");
    vavswarm_tests::wait_for_plant_steps(&run_dir, 288);
    (launch, join, run_dir)
}

/// Waits for the coordinator and the joining host; both must have completed the run. The
/// coordinator's report and what host b's `join` said.
fn both_done(launch: Child, join: Child, dir: &Path) -> (serde_json::Value, String) {
    let ended = |child: Child| -> Output { child.wait_with_output().unwrap() };
    let (a, b) = (ended(launch), ended(join));
    let report: serde_json::Value = serde_json::from_slice(&a.stdout).unwrap_or_else(|e| {
        panic!(
            "no JSON report from host a ({e}): {}",
            String::from_utf8_lossy(&a.stderr)
        )
    });
    assert!(
        a.status.success() && report["completed"] == true,
        "{report}\n{}\n{}",
        String::from_utf8_lossy(&a.stderr),
        vavswarm_tests::log_tails(&dir.join("a"))
    );
    let b_said = String::from_utf8_lossy(&b.stderr).into_owned();
    assert!(
        b.status.success(),
        // How it ended too: once it ended with nothing said (a signal from outside?).
        "host b's join failed ({:?}, signal {:?}): {b_said}\n{}",
        b.status,
        std::os::unix::process::ExitStatusExt::signal(&b.status),
        vavswarm_tests::log_tails(&dir.join("b"))
    );
    (report, b_said)
}

/// Processes that keep every core busy while they live.
struct CpuLoad(Vec<Child>);

impl CpuLoad {
    fn on_every_core() -> CpuLoad {
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        CpuLoad(
            (0..cores)
                .map(|_| {
                    Command::new("sh")
                        .args(["-c", "while :; do :; done"])
                        .spawn()
                        .unwrap()
                })
                .collect(),
        )
    }
}

impl Drop for CpuLoad {
    fn drop(&mut self) {
        for child in &mut self.0 {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

fn column(csv: &str, name: &str) -> Vec<f64> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    lines
        .map(|l| l.split(',').nth(at).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn over_tls_through_a_slow_link_under_cpu_load_with_intruders_two_hosts_record_what_one_process_does()
 {
    let net = network(2);
    let (a, b) = (net.host(0), net.host(1));
    let dir = tempfile::tempdir().unwrap();
    let expected = in_process(dir.path(), "01-05");
    // Host b reaches host a through a proxy on the switch that holds every chunk 5 ms each
    // way: every lock-step round crosses it four times.
    let proxy = DelayProxy::start_in(
        net.switch(),
        (net.switch_address(), PORT).into(),
        (a.address(), PORT).into(),
        Duration::from_millis(5),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let certs = certificates(dir.path(), &net, &net.switch_address().to_string());
    let on_a = across(
        dir.path(),
        "across-1",
        "01-05",
        (a.address().to_string(), PORT),
        b,
        &certs,
        "b",
    );
    let on_b = across(
        dir.path(),
        "across-1",
        "01-05",
        (net.switch_address().to_string(), PORT),
        b,
        &certs,
        "b",
    );
    let _load = CpuLoad::on_every_core();
    let join = start(b, &["join", "--host", "b"], &on_b, &dir.path().join("b"));
    let launch = start(a, &["launch", "--json"], &on_a, &dir.path().join("a"));
    // Once the run steps, every router listens.
    vavswarm_tests::wait_for_plant_steps(&dir.path().join("a"), 1);

    // Host b's own router, dialled without a certificate: no session opens.
    let b_router = format!("tls/{}:{PORT}", b.address());
    let mut bare = Probe::start(
        b,
        "no certificate",
        &[
            "--mode",
            "client",
            "--connect",
            &b_router,
            "--no-certificate",
            "--ca",
            &certs.join("ca.pem").display().to_string(),
        ],
    );
    let status = bare.wait_exit();
    assert!(
        !status.success() && !bare.seen.iter().any(|l| l.starts_with("OPEN")),
        "a session without a certificate opened: {:?}",
        bare.seen
    );
    assert!(
        !bare.stderr().contains("Connection refused"),
        "refused for want of a listener, not of a certificate: {}",
        bare.stderr()
    );
    // A valid certificate of another role (host b's zone agents'), commanding zone 0 and
    // claiming to be the controller: its session opens, and the access control passes none
    // of it on.
    let command = "vavswarm/across-1/zone/0/command=intruder";
    let mut intruder = Probe::start(
        b,
        "intruder",
        &[
            "--mode",
            "client",
            "--connect",
            &b_router,
            "--certs",
            &certs.display().to_string(),
            "--host",
            "b",
            "--role",
            "zone",
            "--put",
            command,
            "--every-ms",
            "20",
            "--token",
            "vavswarm/across-1/alive/controller",
        ],
    );
    intruder.wait_open();

    both_done(launch, join, dir.path());
    assert!(intruder.running(), "{}", intruder.stderr());
    assert!(proxy.connections() >= 1 && proxy.bytes_forwarded() > 0);
    // Had one of the intruder's commands reached a zone, it would have been counted as
    // undecodable there (its payload is no command), and the records would differ.
    for (host, zones) in [("a", 0..3), ("b", 3..6)] {
        for i in zones {
            let log = dir.path().join(format!("{host}/logs/zone-{i}.log"));
            let text = std::fs::read_to_string(&log).unwrap();
            let over = text
                .lines()
                .find(|l| l.contains("episode over"))
                .unwrap_or_else(|| panic!("zone-{i} logged no counters:\n{text}"));
            let count = |field: &str| -> u64 {
                let at = over.find(&format!("{field}: ")).unwrap() + field.len() + 2;
                let digits: String = over[at..]
                    .chars()
                    .take_while(char::is_ascii_digit)
                    .collect();
                digits.parse().unwrap()
            };
            assert_eq!(count("undecodable"), 0, "zone-{i}: {over}");
            assert_eq!(count("accepted_commands"), 576, "zone-{i}: {over}");
        }
    }
    vavswarm_tests::assert_ran_on(dir.path(), &vavswarm_tests::SPLIT_SAMPLE);
    let got = std::fs::read_to_string(dir.path().join("a/steps.csv")).unwrap();
    if let Some(diff) = vavswarm_tests::csv_difference(&got, &expected) {
        panic!("two hosts' records differ from one process's: {diff}");
    }
}

#[test]
fn a_host_cut_off_past_the_lease_falls_back_is_held_rejoins_and_every_step_is_recorded() {
    let net = network(2);
    let dir = tempfile::tempdir().unwrap();
    // Host b holds the controller and zones 3-5. Long enough that the run goes on well after
    // the cable is back.
    let (launch, join, run_dir) = running_across(&net, dir.path(), "cut-1", "01-31", "b");
    // Host b's cable pulled for longer than zenoh's lease (10 s): the plant and zones 0-2
    // lose the controller and zones 3-5.
    net.set_link(1, false).unwrap();
    std::thread::sleep(Duration::from_secs(15));
    net.set_link(1, true).unwrap();
    let (report, _) = both_done(launch, join, dir.path());

    let csv = std::fs::read_to_string(run_dir.join("steps.csv")).unwrap();
    let steps = 28 * 24 * 12;
    assert_eq!(csv.lines().count() - 1, steps, "every step recorded");
    assert_eq!(report["completed"], true);
    let flags = |zone: usize, field: &str, value: f64| -> Vec<bool> {
        column(&csv, &format!("zone{zone}_{field}"))
            .iter()
            .map(|m| *m == value)
            .collect()
    };
    let window = |flags: &[bool]| -> (usize, usize) {
        let first = flags.iter().position(|f| *f).expect("a step flagged");
        (first, flags.iter().rposition(|f| *f).unwrap())
    };
    // The cut: zones 0-2 follow the schedule once the controller is gone; the plant holds
    // zones 3-5's set points. Before and after it, neither.
    let (first_fallback, last_fallback) = window(&flags(0, "mode", 2.0));
    let (first_missed, last_missed) = window(&flags(3, "missed", 1.0));
    assert!(first_fallback >= 288 && first_missed >= 288);
    assert!(
        last_fallback.max(last_missed) + 100 < steps,
        "the cable came back {} steps before the end: rejoined too late to see",
        steps - last_fallback.max(last_missed)
    );
    for zone in 0..3 {
        let fallback = flags(zone, "mode", 2.0);
        assert!(fallback[first_fallback..=last_fallback].iter().any(|f| *f));
        // Commanded again once the controller is back.
        assert!(
            flags(zone, "mode", 1.0)[last_fallback + 1..]
                .iter()
                .all(|c| *c),
            "zone {zone}"
        );
        assert!(flags(zone, "missed", 1.0).iter().all(|m| !m), "zone {zone}");
    }
    for zone in 3..6 {
        let missed = flags(zone, "missed", 1.0);
        assert!(missed[first_missed..=last_missed].iter().any(|m| *m));
        assert!(missed[last_missed + 1..].iter().all(|m| !m), "zone {zone}");
    }
    // Zones 0-2 fell back within fallback_after_steps (3) of the last step they were held
    // to the controller's last command.
    let commanded_until = flags(0, "mode", 1.0)[..first_fallback]
        .iter()
        .rposition(|c| *c)
        .unwrap();
    assert!(
        first_fallback - commanded_until <= 4,
        "zone 0: commanded until step {commanded_until}, fell back at {first_fallback}"
    );
}

#[test]
fn a_killed_router_is_started_again_by_its_join_and_every_step_is_recorded() {
    let net = network(2);
    let dir = tempfile::tempdir().unwrap();
    let (launch, join, run_dir) = running_across(&net, dir.path(), "router-1", "01-10", "b");
    let b_swarm = dir.path().join("b/swarm.toml").display().to_string();
    let zones_before = vavswarm_tests::pids_with(&[&b_swarm, "node zone"]);
    let router = vavswarm_tests::pids_with(&[&b_swarm, "node router"]);
    assert_eq!(
        router.len(),
        1,
        "host b runs one router process: {router:?}"
    );
    Command::new("kill")
        .args(["-9", &router[0].to_string()])
        .status()
        .unwrap();
    // Well after the kill (a restarted zone would have a new pid by then).
    vavswarm_tests::wait_for_plant_steps(&run_dir, 3 * 288);
    let zones_after_kill = vavswarm_tests::pids_with(&[&b_swarm, "node zone"]);
    let (report, b_err) = both_done(launch, join, dir.path());
    assert_eq!(report["completed"], true);
    assert!(b_err.contains("router exited"), "{b_err}");
    let router_log = std::fs::read_to_string(dir.path().join("b/logs/router.log")).unwrap();
    assert_eq!(
        router_log.matches("router listening").count(),
        2,
        "{router_log}"
    );
    // The zone agents lived through it: the same processes, none restarted.
    assert_eq!(zones_before.len(), 3);
    assert_eq!(zones_after_kill, zones_before);
    assert!(!b_err.contains("restarting"), "{b_err}");
    let csv = std::fs::read_to_string(run_dir.join("steps.csv")).unwrap();
    let steps = 7 * 24 * 12;
    assert_eq!(csv.lines().count() - 1, steps, "every step recorded");
    // Commanded again at the end: zone 0 by the controller on host b, zone 3 acting itself.
    let tail = steps - 100..steps;
    assert!(
        column(&csv, "zone0_mode")[tail.clone()]
            .iter()
            .all(|m| *m == 1.0)
    );
    assert!(column(&csv, "zone3_missed")[tail].iter().all(|m| *m == 0.0));
}
