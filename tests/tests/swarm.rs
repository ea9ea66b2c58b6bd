//! The multi-process swarm on loopback: `vavswarm launch` with the real engine, two January
//! days (576 lock-step rounds), and the faults a deployment meets.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use vavswarm_tests::{vavswarm, wait_for_plant_steps, wait_for_steps};

const DAYS: u64 = 2;
const STEPS: u64 = DAYS * 24 * 12;

/// A swarm file for two January days, with `top` (plain keys) and `extra` (tables) added.
fn swarm_file(dir: &Path, name: &str, top: &str, extra: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    let text = format!(
        "name = \"{name}\"\n{top}\n[scenario]\nplan = \"plan-a\"\nvariant = \"open\"\nlocation = \"greenville\"\n\
         run_period = {{ begin = \"01-04\", end = \"01-05\" }}\n{extra}\n"
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn launch(swarm: &Path, out: &Path) -> Command {
    let mut command = vavswarm();
    command
        .args(["launch", "--quiet", "--json", "--out"])
        .arg(out)
        .arg(swarm);
    command.stdout(Stdio::piped()).stderr(Stdio::piped());
    command
}

fn finished(child: Child) -> (Output, serde_json::Value) {
    let output = child.wait_with_output().unwrap();
    let report = serde_json::from_slice(&output.stdout).unwrap_or_else(|e| {
        panic!(
            "no JSON report ({e}): {}",
            String::from_utf8_lossy(&output.stderr)
        )
    });
    (output, report)
}

/// The KPIs of the run's (only) episode.
fn episode(report: &serde_json::Value) -> &serde_json::Value {
    &report["summary"]["kpis"]["episodes"][0]
}

fn kpi_energy_mj(report: &serde_json::Value) -> f64 {
    episode(report)["energy"]["hvac_mj"]
        .as_f64()
        .unwrap_or_else(|| panic!("no energy in {report}"))
}

/// The plant alone over the two days, our schedule through the actuators, once per process
/// (`vavswarm_tests::schedule_alone_mj`).
fn plant_alone_mj() -> f64 {
    static ALONE: std::sync::OnceLock<f64> = std::sync::OnceLock::new();
    *ALONE.get_or_init(|| vavswarm_tests::schedule_alone_mj("01-04", "01-05"))
}

fn csv_rows(out: &Path) -> u64 {
    std::fs::read_to_string(out.join("steps.csv"))
        .unwrap()
        .lines()
        .count() as u64
        - 1
}

/// The pids of a run's node processes whose command line holds `needle`.
fn node_pids(run_dir: &Path, needle: &str) -> Vec<u32> {
    let swarm = run_dir.join("swarm.toml").display().to_string();
    vavswarm_tests::pids_with(&[&swarm, needle])
}

fn kill(pid: u32) {
    Command::new("kill")
        .args(["-9", &pid.to_string()])
        .status()
        .unwrap();
}

#[test]
fn the_baseline_swarm_uses_the_energy_of_the_plant_alone() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let swarm = swarm_file(dir.path(), "baseline", "", "");
    let (output, report) = finished(launch(&swarm, &out).spawn().unwrap());
    assert!(output.status.success(), "{report}");
    assert_eq!(report["completed"], true);
    assert_eq!(report["plant"]["steps"], STEPS);
    assert_eq!(
        report["plant"]["missed_zone_steps"], 0,
        "lock-step with no faults misses nothing"
    );
    assert_eq!(
        csv_rows(&out),
        STEPS,
        "every step record reached the recorder"
    );
    let swarm_mj = kpi_energy_mj(&report);
    let alone_mj = plant_alone_mj();
    // Separate processes are bit-exact: the same set points give the same joules.
    assert!(
        (swarm_mj - alone_mj).abs() <= 1e-9 * alone_mj,
        "swarm {swarm_mj} MJ, plant alone {alone_mj} MJ"
    );
    for file in [
        "swarm.toml",
        "summary.json",
        "plant.json",
        "logs/plant.log",
        "logs/zone-5.log",
    ] {
        assert!(out.join(file).is_file(), "{file} missing");
    }
}

#[test]
fn the_router_bus_and_the_mesh_carry_the_same_records() {
    let dir = tempfile::tempdir().unwrap();
    let mut csv = Vec::new();
    for mode in ["router", "mesh"] {
        let out = dir.path().join(mode);
        let swarm = swarm_file(dir.path(), mode, "", &format!("[bus]\nmode = \"{mode}\"\n"));
        let (output, report) = finished(launch(&swarm, &out).spawn().unwrap());
        assert!(
            output.status.success(),
            "{mode}: {report}\n{}",
            vavswarm_tests::log_tails(&out)
        );
        assert_eq!(report["plant"]["missed_zone_steps"], 0, "{mode}: {report}");
        let resolved = std::fs::read_to_string(out.join("swarm.toml")).unwrap();
        assert!(
            resolved.contains(&format!("mode = \"{mode}\"")),
            "{resolved}"
        );
        csv.push(std::fs::read_to_string(out.join("steps.csv")).unwrap());
    }
    assert_eq!(csv[0].lines().count() as u64, STEPS + 1);
    assert!(csv[0] == csv[1], "the two buses' steps.csv differ");
}

#[test]
fn a_killed_zone_process_is_restarted_and_the_records_stay_complete() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let swarm = swarm_file(
        dir.path(),
        "killzone",
        "",
        "[timeouts]\nactuation_ms = 400\ncommand_ms = 100\n",
    );
    let child = launch(&swarm, &out).spawn().unwrap();
    wait_for_steps(&out, 100);
    let pids = node_pids(&out, "--zone 2");
    assert_eq!(pids.len(), 1, "one zone-2 process");
    kill(pids[0]);
    let (output, report) = finished(child);
    assert!(output.status.success(), "{report}");
    assert_eq!(report["restarts"]["zone-2"], 1, "{report}");
    assert_eq!(report["plant"]["steps"], STEPS);
    assert_eq!(csv_rows(&out), STEPS, "no record lost");
    // A restarting zone is slow, not dead: the others wait for it, and no step is missed.
    let kpis = episode(&report);
    assert_eq!(kpis["missed_zone_steps"], 0, "{kpis}");
    let alone = plant_alone_mj();
    assert!(
        (kpi_energy_mj(&report) - alone).abs() < 1e-3 * alone,
        "{report}"
    );
}

/// The same two days in this process, undisturbed: the records a swarm must reproduce.
fn undisturbed(dir: &Path, swarm: &Path) -> (String, serde_json::Value) {
    let out = dir.join("undisturbed");
    let output = vavswarm_tests::succeeded(
        vavswarm()
            .args(["launch", "--in-process", "--json", "--out"])
            .arg(&out)
            .arg(swarm),
    );
    let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    (
        std::fs::read_to_string(out.join("steps.csv")).unwrap(),
        report,
    )
}

/// Launches `swarm` into `out`, SIGKILLs each victim (a command-line fragment naming one
/// node process) once the plant has simulated its step, and returns the report of a run
/// that must have completed.
fn run_killing(swarm: &Path, out: &Path, victims: &[(u64, &str)]) -> serde_json::Value {
    let child = launch(swarm, out).spawn().unwrap();
    for &(step, who) in victims {
        wait_for_plant_steps(out, step);
        let pids = node_pids(out, who);
        assert_eq!(pids.len(), 1, "one {who} process at step {step}");
        kill(pids[0]);
    }
    let (output, report) = finished(child);
    assert!(
        output.status.success(),
        "{report}\n{}",
        vavswarm_tests::log_tails(out)
    );
    assert_eq!(report["completed"], true, "{report}");
    report
}

#[test]
fn zones_the_controller_the_recorder_and_the_plant_killed_mid_run_lose_no_record() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let swarm = swarm_file(dir.path(), "chaos", "", "");
    let (expected_csv, expected) = undisturbed(dir.path(), &swarm);
    // SIGKILL, one node at a time, as the run goes on; the plant and the recorder twice.
    let victims = [
        (60, "--zone 1"),
        (110, "node controller"),
        (160, "node recorder"),
        (210, "node plant"),
        (260, "--zone 4"),
        (310, "node recorder"),
        (360, "node plant"),
        (410, "--zone 0"),
    ];
    let report = run_killing(&swarm, &out, &victims);
    for (node, times) in [
        ("plant", 2),
        ("recorder", 2),
        ("controller", 1),
        ("zone-0", 1),
        ("zone-1", 1),
        ("zone-4", 1),
    ] {
        assert_eq!(report["restarts"][node], times, "{node}: {report}");
    }
    // Every step recorded once, exactly as the undisturbed run recorded it.
    let records = &report["summary"]["records"];
    assert_eq!(records["steps"], STEPS, "{records}");
    assert_eq!(records["missing"], serde_json::json!([]), "{records}");
    let csv = std::fs::read_to_string(out.join("steps.csv")).unwrap();
    if let Some(d) = vavswarm_tests::csv_difference(&csv, &expected_csv) {
        panic!("steps.csv differs from the undisturbed run's: {d}");
    }
    // The energy of the plant, the records and the undisturbed run, to the bit.
    assert_eq!(
        report["plant"]["hvac_energy_j"].as_f64().map(f64::to_bits),
        expected["plant"]["hvac_energy_j"]
            .as_f64()
            .map(f64::to_bits),
    );
    assert_eq!(
        kpi_energy_mj(&report).to_bits(),
        kpi_energy_mj(&expected).to_bits()
    );
    // The recorder's counts and the plant's agree.
    let kpis = episode(&report);
    assert_eq!(
        kpis["missed_zone_steps"],
        report["plant"]["missed_zone_steps"]
    );
    assert_eq!(
        kpis["fallback_zone_steps"],
        report["plant"]["fallback_zone_steps"]
    );
    assert_eq!(
        report["plant"]["resumed_at_step"]
            .as_u64()
            .map(|s| s >= 360),
        Some(true)
    );
}

#[test]
fn a_learning_dqn_killed_mid_run_resumes_from_its_journal_and_learns_every_step_once() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // A seeded DQN learning from its 33rd step: a transition lost or learnt twice shows in
    // the networks, the optimiser's moments and the replay buffer.
    let swarm = swarm_file(
        dir.path(),
        "dqn-chaos",
        "",
        "[controller]\nkind = \"dqn\"\n[controller.learner]\nlearning_starts = 32\nbatch_size = 16\nseed = 5\n",
    );
    let (expected_csv, _) = undisturbed(dir.path(), &swarm);
    let victims = [
        (90, "node controller"),
        (170, "node plant"),
        (250, "node controller"),
        (330, "node recorder"),
        (410, "--zone 2"),
        (480, "node controller"),
    ];
    let report = run_killing(&swarm, &out, &victims);
    assert_eq!(report["restarts"]["controller"], 3, "{report}");
    let csv = std::fs::read_to_string(out.join("steps.csv")).unwrap();
    if let Some(d) = vavswarm_tests::csv_difference(&csv, &expected_csv) {
        panic!("steps.csv differs from the undisturbed run's: {d}");
    }
    // What it learnt, file for file, is what the undisturbed controller learnt.
    let undisturbed = dir.path().join("undisturbed").join("checkpoint");
    let mut files = 0;
    for entry in std::fs::read_dir(&undisturbed).unwrap() {
        let name = entry.unwrap().file_name();
        let expected = std::fs::read(undisturbed.join(&name)).unwrap();
        let got = std::fs::read(out.join("checkpoint").join(&name))
            .unwrap_or_else(|e| panic!("checkpoint/{}: {e}", name.to_string_lossy()));
        assert!(
            got == expected,
            "checkpoint/{} differs",
            name.to_string_lossy()
        );
        files += 1;
    }
    assert!(files >= 4, "{files} checkpoint files");
    // One gradient step per step from the learning start on: none lost, none twice.
    let meta: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("checkpoint").join("learner.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(meta["updates"].as_u64(), Some(STEPS - 1 - 32 + 1), "{meta}");
}

#[test]
fn a_recorder_away_longer_than_the_backlog_fails_the_run_naming_the_lost_steps() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // The plant keeps 40 records; the recorder comes back 3 s after it died.
    let swarm = swarm_file(
        dir.path(),
        "lost",
        "",
        "[recorder]\nbacklog_steps = 40\nrestart = { policy = \"on-failure\", max_restarts = 1, backoff_ms = 3000 }\n",
    );
    let child = launch(&swarm, &out).spawn().unwrap();
    wait_for_plant_steps(&out, 100);
    let pids = node_pids(&out, "node recorder");
    assert_eq!(pids.len(), 1);
    kill(pids[0]);
    let (output, report) = finished(child);
    assert!(
        !output.status.success(),
        "a run with holes must fail: {report}"
    );
    assert_eq!(report["completed"], false);
    let problems = report["problems"].to_string();
    assert!(
        problems.contains("dropped the records of steps") && problems.contains("backlog_steps"),
        "{problems}"
    );
    let missing = report["summary"]["records"]["missing"].as_array().unwrap();
    assert!(!missing.is_empty(), "{report}");
    let held = report["summary"]["records"]["steps"].as_u64().unwrap();
    assert!(held < STEPS && held > 100, "{held}");
    // What the recorder's summary lacks the plant dropped; the plant dropped no more than the
    // records the recorder got but had not yet acknowledged when it died (it acknowledges
    // every quarter of the backlog, 10 records here).
    let ranges = |v: &serde_json::Value| -> Vec<(u64, u64)> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|r| (r[0].as_u64().unwrap(), r[1].as_u64().unwrap()))
            .collect()
    };
    let lost = ranges(&report["plant"]["lost_records"]);
    let lacking = ranges(&report["summary"]["records"]["missing"]);
    for (first, last) in &lacking {
        assert!(
            lost.iter().any(|(a, b)| a <= first && last <= b),
            "steps {first}-{last} are missing but the plant did not drop them: {report}"
        );
    }
    let count = |r: &[(u64, u64)]| r.iter().map(|(a, b)| b - a + 1).sum::<u64>();
    assert!(
        count(&lost) - count(&lacking) < 10,
        "the plant dropped {lost:?}, the recorder lacks {lacking:?}"
    );
}

#[test]
fn a_node_out_of_restarts_ends_the_run_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let swarm = swarm_file(
        dir.path(),
        "exhausted",
        "",
        "[zones]\nrestart = { policy = \"on-failure\", max_restarts = 0 }\n",
    );
    let child = launch(&swarm, &out).spawn().unwrap();
    wait_for_plant_steps(&out, 100);
    let pids = node_pids(&out, "--zone 3");
    assert_eq!(pids.len(), 1);
    kill(pids[0]);
    let (output, report) = finished(child);
    assert!(!output.status.success(), "{report}");
    let problems = report["problems"].to_string();
    assert!(
        problems.contains("zone-3 exited") && problems.contains("0 restart(s)"),
        "{problems}"
    );
    let steps = report["plant"]["steps"].as_u64().unwrap();
    assert!(steps < STEPS, "stopped early: {steps}");
    // What was simulated is all recorded: every step but the one the stop arrived at.
    assert_eq!(report["plant"]["records"], steps - 1, "{report}");
    assert_eq!(report["summary"]["records"]["steps"], steps - 1, "{report}");
    assert_eq!(csv_rows(&out), steps - 1);
}

#[test]
fn a_dead_controller_makes_the_zones_fall_back_to_the_schedule() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let swarm = swarm_file(
        dir.path(),
        "deadcontroller",
        "",
        "[controller]\nkind = \"schedule\"\nrestart = { policy = \"never\" }\n[timeouts]\nactuation_ms = 400\ncommand_ms = 100\n",
    );
    let child = launch(&swarm, &out).spawn().unwrap();
    wait_for_steps(&out, 100);
    let pids = node_pids(&out, "node controller");
    assert_eq!(pids.len(), 1);
    kill(pids[0]);
    let (output, report) = finished(child);
    assert!(output.status.success(), "{report}");
    assert_eq!(report["plant"]["steps"], STEPS);
    let kpis = episode(&report);
    assert!(
        kpis["fallback_zone_steps"].as_u64().unwrap() > 6 * 100,
        "zones follow the schedule on their own: {kpis}"
    );
    // The zones' own schedule is the controller's: the energy stays that of the baseline.
    let alone = plant_alone_mj();
    assert!(
        (kpi_energy_mj(&report) - alone).abs() < 1e-3 * alone,
        "{report}"
    );
}

#[test]
fn a_bad_swarm_file_is_refused_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let swarm = swarm_file(dir.path(), "bad", "", "[zones]\ncount = 0\n");
    let output = launch(&swarm, &dir.path().join("run")).output().unwrap();
    assert_eq!(output.status.code(), Some(1));
    let text = String::from_utf8_lossy(&output.stderr);
    assert!(
        text.contains("zones.count") && !text.contains("panicked"),
        "{text}"
    );
}

/// Launches a swarm of run `<name>-<pid>` into `dir/run` whose launcher's endpoint listens
/// on a free port, for outside sessions: its run folder, run id, port and launcher.
fn launch_with_a_port(dir: &Path, name: &str) -> (PathBuf, String, u16, Child) {
    let out = dir.join("run");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let run_id = format!("{name}-{}", std::process::id());
    let swarm = swarm_file(
        dir,
        name,
        &format!("run_id = \"{run_id}\""),
        &format!("[bus]\nport = {port}\n"),
    );
    let child = launch(&swarm, &out).spawn().unwrap();
    (out, run_id, port, child)
}

/// A zenoh session of someone else's, a client of the launcher's endpoint at `port`, with the
/// swarm's default transport (which docs/swarm.md tells outside sessions to match).
fn outside_session(port: u16) -> zenoh::Session {
    use zenoh::Wait;
    let mut config = zenoh::Config::default();
    config.insert_json5("mode", "\"client\"").unwrap();
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    config
        .insert_json5("connect/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]"))
        .unwrap();
    config
        .insert_json5("transport/unicast/lowlatency", "true")
        .unwrap();
    config
        .insert_json5("transport/unicast/qos/enabled", "false")
        .unwrap();
    zenoh::open(config).wait().unwrap()
}

#[test]
fn foreign_run_ids_and_garbage_payloads_are_ignored_and_counted() {
    use vavswarm_proto::v1::{Header, ZoneSensors};
    use vavswarm_proto::{Keys, Message, Topic};
    use zenoh::Wait;

    let dir = tempfile::tempdir().unwrap();
    let (out, run_id, port, child) = launch_with_a_port(dir.path(), "intruders");
    wait_for_steps(&out, 50);

    // Someone else on the same network: a stranger speaking our keys with the wrong run id,
    // and bytes that are no message at all.
    let session = outside_session(port);
    let keys = Keys::new(&run_id).unwrap();
    // An outside session hears the swarm too (a gateway or a controller of someone else's
    // would): the launcher's endpoint relays the nodes' messages to it.
    let heard = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let counter = heard.clone();
    let _listener = session
        .declare_subscriber(keys.key(&Topic::Site))
        .callback(move |_| {
            counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })
        .wait()
        .unwrap();
    let stranger = ZoneSensors {
        header: Some(Header {
            run_id: "someone-else".into(),
            episode: 1,
            step: 1_000_000,
            sim_hours: 0.0,
        }),
        zone: 1,
        temperature_c: 40.0,
        rh_pct: 50.0,
        ..Default::default()
    };
    for _ in 0..20 {
        session
            .put(keys.key(&Topic::ZoneSensors(1)), stranger.encode_to_vec())
            .wait()
            .unwrap();
        session
            .put(
                keys.key(&Topic::ZoneSensors(1)),
                vec![0xff, 0xfe, 0x01, 0x07],
            )
            .wait()
            .unwrap();
        session
            .put(keys.key(&Topic::ZoneCommand(3)), b"not protobuf".to_vec())
            .wait()
            .unwrap();
    }
    let deadline = Instant::now() + Duration::from_secs(20);
    while heard.load(std::sync::atomic::Ordering::Relaxed) < 10 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(10));
    }
    drop(session);
    assert!(
        heard.load(std::sync::atomic::Ordering::Relaxed) >= 10,
        "the outside session heard no site observations"
    );

    let (output, report) = finished(child);
    assert!(
        output.status.success(),
        "{report}\n{}",
        vavswarm_tests::log_tails(&out)
    );
    assert_eq!(report["plant"]["steps"], STEPS);
    let dropped = report["summary"]["dropped_messages"]["by_zone_agents"]
        .as_u64()
        .unwrap();
    assert!(
        dropped >= 60,
        "60 bad messages were sent, {dropped} counted: {report}"
    );
    let alone = plant_alone_mj();
    assert!(
        (kpi_energy_mj(&report) - alone).abs() <= 1e-9 * alone,
        "the intruders changed nothing: {report}"
    );
}

/// Poison on the bus from an outside session: after each zone's real actuation, a copy of it
/// with NaN set points for the same step; another run's stop request; a STOP of another run
/// announcing `u64::MAX` steps. None of it ends or changes the run: the poison is refused
/// before the plant journals it and counted, the rest ignored, and the records are the
/// undisturbed run's (its energy is the plant's alone under the same schedule).
#[test]
fn poison_actuations_and_other_runs_stops_neither_end_nor_change_the_run() {
    use vavswarm_proto::v1::{EpisodeControl, Header, ZoneActuation, episode_control};
    use vavswarm_proto::{Keys, Message, Topic};
    use zenoh::Wait;

    let dir = tempfile::tempdir().unwrap();
    let (out, run_id, port, child) = launch_with_a_port(dir.path(), "poison");
    wait_for_steps(&out, 20);
    let session = std::sync::Arc::new(outside_session(port));
    let keys = Keys::new(&run_id).unwrap();
    let poisoned = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let (sender, counter) = (session.clone(), poisoned.clone());
    let poison_keys = keys.clone();
    let _poisoner = session
        .declare_subscriber(keys.all_zones("actuation"))
        .callback(move |sample| {
            // This session hears its own puts too: poison only the zones' own.
            let Ok(real) = ZoneActuation::decode(&*sample.payload().to_bytes()) else {
                return;
            };
            if real.heating_setpoint_c.is_nan() {
                return;
            }
            let poison = ZoneActuation {
                heating_setpoint_c: f64::NAN,
                cooling_setpoint_c: f64::NAN,
                ..real.clone()
            };
            let key = poison_keys.key(&Topic::ZoneActuation(real.zone));
            if sender.put(key, poison.encode_to_vec()).wait().is_ok() {
                counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
        })
        .wait()
        .unwrap();
    let episode_message = |run: &str, kind: episode_control::Kind, total_steps| EpisodeControl {
        header: Some(Header {
            run_id: run.into(),
            episode: 1,
            step: 0,
            sim_hours: 0.0,
        }),
        kind: kind as i32,
        reason: "an outsider".into(),
        total_steps,
    };
    for message in [
        episode_message("someone-else", episode_control::Kind::Reset, 0),
        episode_message("someone-else", episode_control::Kind::Stop, u64::MAX),
    ] {
        session
            .put(keys.key(&Topic::Episode), message.encode_to_vec())
            .wait()
            .unwrap();
    }
    let (output, report) = finished(child);
    drop(_poisoner);
    assert!(
        output.status.success(),
        "{report}\n{}",
        vavswarm_tests::log_tails(&out)
    );
    assert_eq!(report["completed"], true, "{report}");
    assert_eq!(report["plant"]["steps"], STEPS);
    assert_eq!(report["summary"]["records"]["of"], STEPS);
    let sent = poisoned.load(std::sync::atomic::Ordering::Relaxed);
    let refused = report["plant"]["refused_actuations"].as_u64().unwrap();
    assert!(
        sent > 100 && refused > 0 && refused <= sent,
        "{sent} poison actuations sent, {refused} refused: {report}"
    );
    assert_eq!(report["plant"]["foreign_stops"], 1, "{report}");
    let alone = plant_alone_mj();
    assert!(
        (kpi_energy_mj(&report) - alone).abs() <= 1e-9 * alone,
        "the poison changed nothing: {report}"
    );
}

#[test]
fn ctrl_c_stops_every_node_and_keeps_the_records_up_to_the_last_step() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let swarm = swarm_file(dir.path(), "interrupted", "", "");
    let child = launch(&swarm, &out).spawn().unwrap();
    wait_for_steps(&out, 100);
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    let (output, report) = finished(child);
    assert_eq!(
        output.status.code(),
        Some(1),
        "an interrupted episode is not a success: {report}"
    );
    assert_eq!(report["completed"], false);
    // The verdict says who stopped it and what was not simulated.
    let problems = report["problems"].to_string();
    assert!(
        problems.contains("stopped early") && problems.contains("by a stop request: interrupted"),
        "{problems}"
    );
    assert!(problems.contains(&format!(" of {STEPS} (")), "{problems}");
    assert!(
        node_pids(&out, "node").is_empty(),
        "no node outlives the launcher"
    );
    let steps = report["plant"]["steps"].as_u64().unwrap();
    assert!(steps > 100 && steps < STEPS, "stopped part-way: {steps}");
    // The step the stop arrived at was not simulated: every other one has its record.
    assert_eq!(report["plant"]["records"], steps - 1, "{report}");
    assert_eq!(csv_rows(&out), steps - 1);
    assert_eq!(episode(&report)["steps"], steps - 1);
}

#[test]
fn a_free_running_plant_completes_without_waiting_for_the_zones() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let swarm = swarm_file(dir.path(), "free", "", "[plant]\nbarrier = false\n");
    let (output, report) = finished(launch(&swarm, &out).spawn().unwrap());
    assert!(
        output.status.success(),
        "{report}\n{}",
        vavswarm_tests::log_tails(&out)
    );
    assert_eq!(report["plant"]["steps"], STEPS);
    assert_eq!(csv_rows(&out), STEPS);
    // Free running, actuations land whenever the zones get to them (steps late, a set point
    // meant for 18:55 applied at 19:10), so the energy depends on timing: only a gross error
    // is caught here.
    let alone = plant_alone_mj();
    assert!(
        (kpi_energy_mj(&report) - alone).abs() < 0.3 * alone,
        "{report}"
    );
}

#[test]
fn nodes_do_not_outlive_a_launcher_killed_outright() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let swarm = swarm_file(dir.path(), "orphans", "", "");
    let mut child = launch(&swarm, &out).spawn().unwrap();
    wait_for_steps(&out, 50);
    child.kill().unwrap(); // SIGKILL: the launcher can clean nothing up itself
    let _ = child.wait();
    let deadline = Instant::now() + Duration::from_secs(10);
    while !node_pids(&out, "node").is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(
        node_pids(&out, "node").is_empty(),
        "nodes left running: {:?}",
        node_pids(&out, "node")
    );
}

#[test]
fn a_zone_count_that_does_not_match_the_model_stops_at_once_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let swarm = swarm_file(dir.path(), "fivezones", "", "[zones]\ncount = 5\n");
    let started = Instant::now();
    let output = launch(&swarm, &dir.path().join("run")).output().unwrap();
    assert_eq!(output.status.code(), Some(1));
    let text = String::from_utf8_lossy(&output.stderr);
    assert!(
        text.contains("zones.count = 6") && text.contains("Zone 6"),
        "{text}"
    );
    assert!(
        started.elapsed() < Duration::from_secs(60),
        "it stops at the first step"
    );
}

#[test]
fn the_bus_bench_times_every_exchange_of_both_buses_and_across_hosts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bench");
    let output = vavswarm()
        .args([
            "bench", "bus", "--zones", "2", "--hops", "200", "--rounds", "300", "--hosts",
        ])
        .args(["--json", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&output.stderr);
    if !output.status.success() {
        // The nodes' own words, from each bench's folder of logs.
        let logs: String = ["mesh", "router", "hosts-tcp", "hosts-tls"]
            .iter()
            .map(|bench| vavswarm_tests::file_tails(&out.join(bench), 6))
            .collect();
        panic!("{text}\n{logs}");
    }
    let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let runs = report["runs"].as_array().unwrap();
    let buses: Vec<(&str, &str)> = runs
        .iter()
        .map(|r| (r["bus"].as_str().unwrap(), r["link"].as_str().unwrap()))
        .collect();
    assert_eq!(
        buses,
        [
            ("mesh", "loopback"),
            ("router", "loopback"),
            ("router", "two hosts (veth), plain TCP"),
            ("router", "two hosts (veth), TLS + access control"),
        ],
        "{report}"
    );
    for (run, folder) in runs
        .iter()
        .zip(["mesh", "router", "hosts-tcp", "hosts-tls"])
    {
        for (what, count) in [("hop_there_and_back", 200), ("round", 300)] {
            let waits = &run[what];
            assert_eq!(waits["count"], count, "{what}: {run}");
            let (p50, p99) = (
                waits["p50_us"].as_f64().unwrap(),
                waits["p99_us"].as_f64().unwrap(),
            );
            assert!(p50 > 0.0 && p99 >= p50, "{what}: {run}");
        }
        // Each answering process wrote its log in the run's folder.
        for node in ["controller", "zone-0", "zone-1"] {
            assert!(
                out.join(folder).join(format!("{node}.log")).is_file(),
                "{folder} {node}"
            );
        }
    }
    assert!(out.join("bench-bus.json").is_file());

    let refused = vavswarm()
        .args(["bench", "bus", "--zones", "0", "--out"])
        .arg(dir.path().join("none"))
        .output()
        .unwrap();
    assert!(!refused.status.success());
    let text = String::from_utf8_lossy(&refused.stderr);
    assert!(text.contains("--zones must be at least 1"), "{text}");
}

/// An MPC model for six zones, written into `dir` as a checkpoint: each zone drifts towards
/// the outdoors and ON pulls it into the comfort band. Not identified from anything: a shadow
/// needs some model to decide with, and this test asks only what the shadows send, not how well.
fn mpc_checkpoint(dir: &Path) -> PathBuf {
    let zone = serde_json::json!({
        "intercept": 1.4, "outdoor": 0.03, "working": 0.2, "on": 0.0,
        "heat": 0.5, "cool": 0.5, "heat_cap_f": 2.0, "cool_cap_f": 2.0,
    });
    let zones: Vec<serde_json::Value> = (0..6)
        .map(|i| {
            let mut z = zone.clone();
            z["zones"] = (0..6).map(|j| if i == j { 0.95 } else { 0.0 }).collect();
            z
        })
        .collect();
    let model = serde_json::json!({
        "features": "thermostat",
        "zones": zones,
        "energy": {
            "intercept": 1e5, "outdoor": -500.0, "working": 1e4,
            "on": vec![2e4; 6], "heat": vec![5e4; 6], "cool": vec![5e4; 6],
        },
    });
    let checkpoint = dir.join("mpc-checkpoint");
    std::fs::create_dir_all(&checkpoint).unwrap();
    std::fs::write(
        checkpoint.join(vavswarm_agents::MPC_MODEL_FILE),
        model.to_string(),
    )
    .unwrap();
    checkpoint
}

/// A CSV file's rows as maps from column name to field (no quoting in the files read here).
fn csv_maps(text: &str) -> Vec<std::collections::HashMap<String, String>> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    lines
        .map(|line| {
            header
                .iter()
                .map(|h| h.to_string())
                .zip(line.split(',').map(String::from))
                .collect()
        })
        .collect()
}

#[test]
fn shadow_controllers_log_their_commands_and_never_change_a_zone() {
    let dir = tempfile::tempdir().unwrap();
    let checkpoint = mpc_checkpoint(dir.path());
    let shadows = format!(
        "[[shadow]]\nname = \"pid\"\nkind = \"pid\"\n\
         [[shadow]]\nname = \"mpc\"\nkind = \"mpc\"\ncheckpoint = {:?}\n",
        checkpoint.display().to_string()
    );
    let commanding = "[controller]\nkind = \"schedule\"\n";
    let with = swarm_file(
        dir.path(),
        "shadowed",
        "",
        &format!("{commanding}{shadows}"),
    );
    let without = swarm_file(dir.path(), "unshadowed", "", commanding);
    let out = dir.path().join("run");
    let started = Instant::now();
    let (output, report) = finished(launch(&with, &out).spawn().unwrap());
    eprintln!(
        "the shadowed swarm took {:.1} s",
        started.elapsed().as_secs_f64()
    );
    assert!(
        output.status.success(),
        "{report}\n{}",
        vavswarm_tests::log_tails(&out)
    );
    assert_eq!(report["completed"], true, "{report}");
    assert_eq!(report["plant"]["missed_zone_steps"], 0, "{report}");

    // The zones did what the schedule said, as if no shadow were there: the same records.
    let steps_csv = std::fs::read_to_string(out.join("steps.csv")).unwrap();
    let (alone_csv, _) = undisturbed(dir.path(), &without);
    if let Some(difference) = vavswarm_tests::csv_difference(&steps_csv, &alone_csv) {
        panic!("the shadows changed what the zones did: {difference}");
    }
    // No zone ran under a comfort policy: the schedule sends set points, the shadows policies.
    let records = csv_maps(&steps_csv);
    assert_eq!(records.len() as u64, STEPS);
    for record in &records {
        for zone in 0..6 {
            assert_eq!(record[&format!("zone{zone}_policy")], "0", "{record:?}");
        }
    }

    // One row per recorded step, zone and shadow.
    let rows = csv_maps(&std::fs::read_to_string(out.join("shadows.csv")).unwrap());
    let mut expected = std::collections::BTreeSet::new();
    for record in &records {
        for zone in 0..6 {
            for shadow in ["pid", "mpc"] {
                expected.insert((record["step"].clone(), zone.to_string(), shadow.to_string()));
            }
        }
    }
    let got: std::collections::BTreeSet<(String, String, String)> = rows
        .iter()
        .map(|r| (r["step"].clone(), r["zone"].clone(), r["shadow"].clone()))
        .collect();
    assert_eq!(
        got.len(),
        rows.len(),
        "a (step, zone, shadow) written twice"
    );
    assert_eq!(
        got, expected,
        "shadows.csv's rows against steps.csv's steps"
    );

    // Both shadows send policies; the schedule set points; summary.json counts what the rows say.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for shadow in ["pid", "mpc"] {
        let mine: Vec<_> = rows.iter().filter(|r| r["shadow"] == shadow).collect();
        assert!(
            mine.iter()
                .all(|r| (r["policy"] == "ON" || r["policy"] == "OFF") && r["heating_c"].is_empty()),
            "{shadow} sends ON/OFF"
        );
        assert!(mine.iter().all(|r| r["commanding_policy"].is_empty()
            && !r["commanding_heating_c"].is_empty()
            && (r["agrees"] == "true" || r["agrees"] == "false")));
        let agreeing = mine.iter().filter(|r| r["agrees"] == "true").count() as u64;
        let figures = &summary["shadows"]["agreement"][shadow];
        assert_eq!(figures["steps"], STEPS, "{figures}");
        assert_eq!(figures["commands"], mine.len() as u64, "{figures}");
        assert_eq!(figures["compared"], mine.len() as u64, "{figures}");
        assert_eq!(figures["agreeing"], agreeing, "{figures}");
        let pct = figures["agreement_pct"].as_f64().unwrap();
        assert!(
            (pct - agreeing as f64 / mine.len() as f64 * 100.0).abs() < 1e-9,
            "{figures}"
        );
    }
    // The PID does not follow the schedule everywhere (ON is the schedule's occupied band, OFF
    // not its setback), nor nowhere.
    let pid = &summary["shadows"]["agreement"]["pid"];
    let pid_pct = pid["agreement_pct"].as_f64().unwrap();
    assert!(0.0 < pid_pct && pid_pct < 100.0, "{pid}");
    let shadows_json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("shadows.json")).unwrap()).unwrap();
    assert_eq!(shadows_json["mpc"]["kind"], "mpc", "{shadows_json}");
    assert_eq!(
        shadows_json["pid"]["decide_us"]["steps"], STEPS,
        "{shadows_json}"
    );
}

/// A free TCP port on `address`, below the ephemeral range (as the launcher picks its own).
fn free_port(address: &str) -> u16 {
    vavswarm_node::bus::free_listen_ports(address, 1).unwrap()[0]
}

#[test]
fn a_swarm_across_two_hosts_records_what_one_host_does() {
    let dir = tempfile::tempdir().unwrap();
    // Two hosts on loopback addresses of their own: the coordinator with the plant, the
    // recorder and half the zones; the other with the controller and zones 3-5, each host's
    // nodes on its own router, the routers linked.
    let (pa, pb) = (free_port("127.0.0.1"), free_port("127.0.0.2"));
    let hosts = format!(
        "[[hosts]]\nname = \"a\"\naddress = \"127.0.0.1\"\nport = {pa}\n\
         [[hosts]]\nname = \"b\"\naddress = \"127.0.0.2\"\nport = {pb}\n\
         [placement]\ncontroller = \"b\"\nzones = {{ \"3-5\" = \"b\" }}\n"
    );
    let swarm = swarm_file(dir.path(), "two-hosts", "run_id = \"two-hosts-1\"", &hosts);
    let one_host = swarm_file(dir.path(), "one-host", "", "");
    let (expected, _) = undisturbed(dir.path(), &one_host);
    let joined = vavswarm()
        .args(["join", "--quiet", "--host", "b", "--out"])
        .arg(dir.path().join("b"))
        .arg(&swarm)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let out = dir.path().join("a");
    let (output, report) = finished(launch(&swarm, &out).spawn().unwrap());
    let joined = joined.wait_with_output().unwrap();
    assert!(
        output.status.success() && report["completed"] == true,
        "{report}\n{}",
        vavswarm_tests::log_tails(&out)
    );
    assert!(
        joined.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&joined.stderr),
        vavswarm_tests::log_tails(&dir.path().join("b"))
    );
    // Each host ran its own nodes.
    vavswarm_tests::assert_ran_on(dir.path(), &vavswarm_tests::SPLIT_SAMPLE);
    assert!(!dir.path().join("a/logs/controller.log").exists());
    let got = std::fs::read_to_string(out.join("steps.csv")).unwrap();
    if let Some(diff) = vavswarm_tests::csv_difference(&got, &expected) {
        panic!("two hosts' records differ from one process's: {diff}");
    }
}

#[test]
fn a_host_that_never_joins_is_named_with_its_nodes() {
    let dir = tempfile::tempdir().unwrap();
    let (pa, pb) = (free_port("127.0.0.1"), free_port("127.0.0.2"));
    let hosts = format!(
        "[[hosts]]\nname = \"a\"\naddress = \"127.0.0.1\"\nport = {pa}\n\
         [[hosts]]\nname = \"floor-2\"\naddress = \"127.0.0.2\"\nport = {pb}\n\
         [placement]\nzones = {{ \"4-5\" = \"floor-2\" }}\n[timeouts]\nstartup_s = 3\n"
    );
    let swarm = swarm_file(dir.path(), "absent", "run_id = \"absent-1\"", &hosts);
    let out = dir.path().join("a");
    let (output, report) = finished(launch(&swarm, &out).spawn().unwrap());
    assert!(!output.status.success());
    assert_eq!(report["completed"], false);
    let log = std::fs::read_to_string(out.join("logs/plant.log")).unwrap();
    assert!(
        log.contains("zone-4 (on host floor-2, 127.0.0.2)")
            && log.contains("zone-5 (on host floor-2, 127.0.0.2)")
            && !log.contains("zone-3 ("),
        "{log}"
    );
}
