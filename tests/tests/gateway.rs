//! Zones on field devices: the swarm through BACnet/IP and Modbus TCP gateways, a site node
//! following the emulator's clock, against `vavswarm emulate` (EnergyPlus behind emulated
//! devices) on loopback sockets. The runs are paced in accelerated real time, so they run one
//! at a time (a shared lock), not beside each other on two cores.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use vavswarm_gateway::device::{AnyDevice, FieldDevice};
use vavswarm_gateway::emulator::PointFault;
use vavswarm_gateway::points::{DeviceKind, PointMap, Protocol, Role};
use vavswarm_launcher::emulate::{Emulator, EmulatorOptions};
use vavswarm_swarm::SwarmFile;
use vavswarm_tests::vavswarm;

/// One paced run at a time.
static PACED: Mutex<()> = Mutex::new(());

const STEPS: u64 = 288;

/// A file of the shipped point maps (`examples/swarms/points/`; `""`: the folder).
fn points(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/swarms/points")
        .join(name)
}

/// A one-day swarm file of six gateway zones (`protocol`) and a BACnet site device with the
/// clock, on free loopback ports, with the shipped point maps of the emulated devices.
fn hil_file(dir: &Path, name: &str, protocol: &str, controller: &str, extra: &str) -> PathBuf {
    let text =
        vavswarm_launcher::emulate::loopback_swarm(name, protocol, &points(""), controller, extra)
            .unwrap();
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// `vavswarm emulate FILE` at `speed`, once it serves its devices.
fn emulate(swarm: &Path, out: &Path, speed: f64) -> Child {
    let mut child = vavswarm()
        .args([
            "emulate",
            "--linger-s",
            "60",
            "--speed",
            &speed.to_string(),
            "--out",
        ])
        .arg(out)
        .arg(swarm)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let mut lines = BufReader::new(stderr).lines();
    loop {
        match lines.next() {
            Some(Ok(line)) if line.contains("vavswarm emulate: serving") => break,
            Some(Ok(_)) => {}
            _ => panic!("the emulator ended before serving: {:?}", child.wait()),
        }
    }
    // Keep draining its output so it never blocks on a full pipe.
    std::thread::spawn(move || for _ in lines {});
    child
}

/// `vavswarm launch FILE`, to the end; its JSON report.
fn launch(swarm: &Path, out: &Path) -> serde_json::Value {
    let output = vavswarm()
        .args(["launch", "--quiet", "--json", "--out"])
        .arg(out)
        .arg(swarm)
        .output()
        .unwrap();
    serde_json::from_slice(&output.stdout).unwrap_or_else(|e| {
        panic!(
            "no JSON report ({e}): {}\n{}",
            String::from_utf8_lossy(&output.stderr),
            vavswarm_tests::log_tails(out)
        )
    })
}

fn energy_mj(report: &serde_json::Value) -> f64 {
    report["summary"]["kpis"]["episodes"][0]["energy"]["hvac_mj"]
        .as_f64()
        .unwrap_or_else(|| panic!("no energy in {report}"))
}

/// steps.csv as rows of named columns.
fn steps(run: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let mut reader = csv::Reader::from_path(run.join("steps.csv")).unwrap();
    reader.deserialize().map(Result::unwrap).collect()
}

fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// Every command slot of the zone devices' set points, read back over BACnet.
fn held_slots(swarm: &SwarmFile) -> Vec<String> {
    held_slots_of(swarm, 0..swarm.zones.count)
}

/// [`held_slots`] of the devices of `zones`.
fn held_slots_of(swarm: &SwarmFile, zones: impl IntoIterator<Item = u32>) -> Vec<String> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let map = PointMap::from_registry_file(
        DeviceKind::Zone,
        Protocol::Bacnet,
        &points("emulated-zone-bacnet.csv"),
    )
    .unwrap();
    let mut held = Vec::new();
    for i in zones {
        let device = &swarm.zones.devices[i as usize];
        let mut client: AnyDevice = device.config().device();
        for role in [Role::HeatingSetpoint, Role::CoolingSetpoint] {
            let point = map.get(role).unwrap();
            let array = rt
                .block_on(client.priority_array(point))
                .unwrap_or_else(|e| panic!("zone {i}: cannot read the priority array: {e}"))
                .expect("a BACnet priority array");
            for (slot, value) in array.iter().enumerate() {
                if !matches!(
                    value,
                    vavswarm_gateway::codec::RawValue::Bacnet(
                        vavswarm_gateway::codec::BacnetValue::Null
                    )
                ) {
                    held.push(format!("zone {i} {role} slot {}: {value:?}", slot + 1));
                }
            }
        }
    }
    held
}

#[test]
fn a_day_through_bacnet_gateways_uses_the_energy_of_the_simulated_swarm() {
    let _one = PACED.lock().unwrap_or_else(|p| p.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let swarm = hil_file(
        dir.path(),
        "hil-bacnet",
        "bacnet",
        "kind = \"schedule\"",
        "",
    );
    let mut emulator = emulate(&swarm, &dir.path().join("emulator"), 1200.0);
    let run = dir.path().join("run");
    let report = launch(&swarm, &run);
    assert_eq!(
        report["completed"],
        true,
        "{report}\n{}",
        vavswarm_tests::log_tails(&run)
    );
    let rows = steps(&run);
    assert_eq!(
        rows.len() as u64,
        STEPS,
        "a record of every step of the day"
    );
    let offline: usize = rows
        .iter()
        .map(|r| {
            (0..6)
                .filter(|i| r[&format!("zone{i}_offline")] == "1")
                .count()
        })
        .sum();
    assert_eq!(offline, 0, "no device was away");
    // The emulator's day is over: its own figure, and the plant alone's, against the records.
    let deadline = Instant::now() + Duration::from_secs(30);
    while !dir.path().join("emulator/emulator.json").exists() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    let emulated = read_json(&dir.path().join("emulator/emulator.json"));
    let emulated_mj = emulated["hvac_energy_j"].as_f64().unwrap() / 1e6;
    let recorded_mj = energy_mj(&report);
    assert!(
        (recorded_mj - emulated_mj).abs() <= 1e-9 * emulated_mj,
        "the meter's steps sum to {recorded_mj} MJ, the emulator used {emulated_mj} MJ"
    );
    let simulated = vavswarm_tests::schedule_alone_mj("01-04", "01-04");
    eprintln!(
        "through the gateways {recorded_mj} MJ, the simulated swarm {simulated} MJ ({:+.4} %)",
        100.0 * (recorded_mj - simulated) / simulated
    );
    assert!(
        (recorded_mj - simulated).abs() <= 0.005 * simulated,
        "through the gateways {recorded_mj} MJ, the simulated swarm {simulated} MJ"
    );
    let site = read_json(&run.join("site.json"));
    assert_eq!(site["outdoor_from_device"], STEPS, "{site}");
    assert_eq!(site["skipped_steps"], 0, "{site}");
    // The swarm stopped: every slot it wrote is given back.
    let loaded = SwarmFile::load(&swarm).unwrap();
    let held = held_slots(&loaded);
    assert!(held.is_empty(), "still held after the run: {held:?}");
    for i in 0..6 {
        let gw = read_json(&run.join(format!("zone-{i}/gateway.json")));
        let c = &gw["counters"];
        assert!(c["writes"].as_u64().unwrap() >= 2, "zone {i}: {gw}");
        assert_eq!(c["verify_failures"], 0, "zone {i}: {gw}");
        // At its interval (500 ms in these files), not after every 25 ms poll.
        let seconds = read_json(&run.join("plant.json"))["seconds"]
            .as_f64()
            .unwrap();
        let beats = c["heartbeats"].as_u64().unwrap();
        assert!(
            beats >= 2 && beats as f64 <= seconds / 0.5 + 2.0,
            "zone {i}: {beats} heartbeats in {seconds:.1} s: {gw}"
        );
        assert_eq!(gw["writes_by_point"]["heartbeat"], beats, "zone {i}: {gw}");
        assert!(c["relinquishes"].as_u64().unwrap() >= 2, "zone {i}: {gw}");
    }
    emulator.kill().unwrap();
    emulator.wait().unwrap();
}

/// Waits up to `within` for `done`; how long it took, or `None`.
fn within(within: Duration, mut done: impl FnMut() -> bool) -> Option<Duration> {
    let started = Instant::now();
    while started.elapsed() < within {
        if done() {
            return Some(started.elapsed());
        }
        std::thread::sleep(Duration::from_millis(25));
    }
    None
}

/// Nothing a swarm wrote stays on a device when its processes die outright. A zone agent
/// killed with SIGKILL (restarts off) cannot give its slots back: its launcher does, from the
/// point map, while the run goes on. A launcher killed with SIGKILL cannot: its zones see it
/// gone and hand their devices back before they end. The slots are read over BACnet from
/// the devices themselves.
#[test]
fn a_zone_and_then_its_launcher_killed_outright_leave_no_command_slot_held() {
    let _one = PACED.lock().unwrap_or_else(|p| p.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let swarm = hil_file(
        dir.path(),
        "hil-hand-back",
        "bacnet",
        "kind = \"schedule\"",
        "[zones.restart]\npolicy = \"never\"\n",
    );
    let loaded = SwarmFile::load(&swarm).unwrap();
    let mut emulator = emulate(&swarm, &dir.path().join("emulator"), 1200.0);
    let run = dir.path().join("run");
    let mut launcher = vavswarm()
        .args(["launch", "--quiet", "--json", "--out"])
        .arg(&run)
        .arg(&swarm)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    vavswarm_tests::wait_for_steps(&run, 30);
    assert!(
        !held_slots_of(&loaded, [2]).is_empty(),
        "zone 2's device holds the swarm's set points while it runs"
    );
    let resolved = run.join("swarm.toml").display().to_string();
    let zone_2 = vavswarm_tests::pids_with(&[&resolved, "node zone", "--zone 2"]);
    assert_eq!(zone_2.len(), 1, "one zone-2 process: {zone_2:?}");
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(zone_2[0] as i32),
        nix::sys::signal::Signal::SIGKILL,
    )
    .unwrap();
    let took = within(Duration::from_secs(5), || {
        held_slots_of(&loaded, [2]).is_empty()
    })
    .unwrap_or_else(|| {
        panic!(
            "zone 2's slots still held 5 s after its agent was killed: {:?}",
            held_slots_of(&loaded, [2])
        )
    });
    eprintln!(
        "zone 2 handed back by its launcher {} ms after the kill",
        took.as_millis()
    );
    assert!(
        !held_slots_of(&loaded, [0, 1, 3, 4, 5]).is_empty(),
        "the other zones still run"
    );

    let steps = std::fs::read_to_string(run.join("steps.csv"))
        .unwrap()
        .lines()
        .count() as u64;
    vavswarm_tests::wait_for_steps(&run, steps + 20);
    launcher.kill().unwrap();
    launcher.wait().unwrap();
    let took =
        within(Duration::from_secs(10), || held_slots(&loaded).is_empty()).unwrap_or_else(|| {
            panic!(
                "still held 10 s after the launcher was killed: {:?}\n{}",
                held_slots(&loaded),
                vavswarm_tests::log_tails(&run)
            )
        });
    eprintln!(
        "every zone handed back {} ms after its launcher was killed",
        took.as_millis()
    );
    assert!(
        within(Duration::from_secs(10), || {
            vavswarm_tests::pids_with(&[&resolved, "node"]).is_empty()
        })
        .is_some(),
        "no node outlives its launcher by more than its grace"
    );
    for zone in [0, 1, 3, 4, 5] {
        let gw = read_json(&run.join(format!("zone-{zone}/gateway.json")));
        assert_eq!(gw["still_held"], serde_json::json!([]), "zone {zone}: {gw}");
    }
    // An operator's check after a crash of the machine: every zone's slots free.
    let out = vavswarm()
        .args(["relinquish", "--json"])
        .arg(&swarm)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let done: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(done.as_array().map(Vec::len), Some(6), "{done}");
    assert!(
        done.as_array()
            .unwrap()
            .iter()
            .all(|z| z["still_held"] == serde_json::json!([])),
        "{done}"
    );
    emulator.kill().unwrap();
    emulator.wait().unwrap();
}

#[test]
fn a_frozen_dqn_runs_a_day_through_modbus_gateways_and_every_step_is_recorded() {
    // The training below would take a core from a paced run beside it.
    let _one = PACED.lock().unwrap_or_else(|p| p.into_inner());
    let dir = tempfile::tempdir().unwrap();
    // A checkpoint: one simulated day of learning, in process.
    let train = dir.path().join("train.toml");
    std::fs::write(
        &train,
        "name = \"dqn-day\"\n[scenario]\nplan = \"plan-a\"\nvariant = \"open\"\nlocation = \"greenville\"\n\
         run_period = { begin = \"01-04\", end = \"01-04\" }\n[controller]\nkind = \"dqn\"\n",
    )
    .unwrap();
    let trained = dir.path().join("trained");
    vavswarm_tests::succeeded(
        vavswarm()
            .args(["launch", "--in-process", "--quiet", "--json", "--out"])
            .arg(&trained)
            .arg(&train),
    );
    let checkpoint = trained.join("checkpoint");
    let controller = format!(
        "kind = \"dqn\"\ntraining = false\ncheckpoint = \"{}\"",
        checkpoint.display()
    );
    let swarm = hil_file(dir.path(), "hil-dqn", "modbus", &controller, "");
    let mut emulator = emulate(&swarm, &dir.path().join("emulator"), 2400.0);
    let run = dir.path().join("run");
    let report = launch(&swarm, &run);
    assert_eq!(
        report["completed"],
        true,
        "{report}\n{}",
        vavswarm_tests::log_tails(&run)
    );
    let rows = steps(&run);
    assert_eq!(rows.len() as u64, STEPS, "a record of every step");
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(
            row["step"],
            k.to_string(),
            "the steps in order, none missing"
        );
    }
    let commanded: usize = rows
        .iter()
        .map(|r| {
            (0..6)
                .filter(|i| r[&format!("zone{i}_mode")] == "1")
                .count()
        })
        .sum();
    assert!(
        commanded as u64 > 6 * STEPS * 9 / 10,
        "the DQN commanded {commanded} of {} zone-steps",
        6 * STEPS
    );
    let controller = read_json(&run.join("controller.json"));
    assert_eq!(controller["kind"], "dqn", "{controller}");
    assert!(controller["started_from"].is_string(), "{controller}");
    emulator.kill().unwrap();
    emulator.wait().unwrap();
}

#[test]
fn a_device_killed_mid_run_goes_offline_and_rejoins_and_garbage_never_reaches_the_records() {
    let _one = PACED.lock().unwrap_or_else(|p| p.into_inner());
    let dir = tempfile::tempdir().unwrap();
    // A schedule whose setback lies outside the safe band: the zone agents clamp it, and no
    // device is ever written a value outside 60-90 F.
    let controller = "kind = \"schedule\"\nsetback = { heating_f = 50.0, cooling_f = 95.0 }";
    let swarm_path = hil_file(dir.path(), "hil-faults", "bacnet", controller, "");
    let swarm = SwarmFile::load(&swarm_path).unwrap();
    let mut emulator = Emulator::start(
        &swarm,
        EmulatorOptions {
            speed: 3000.0,
            wait_for_clients: Some(Duration::from_secs(120)),
            out_dir: dir.path().join("emulator"),
        },
    )
    .unwrap();
    let run = dir.path().join("run");
    let launcher = {
        let swarm_path = swarm_path.clone();
        let run = run.clone();
        std::thread::spawn(move || launch(&swarm_path, &run))
    };
    let site = emulator.site().unwrap().clone();
    let hours = |site: &vavswarm_gateway::emulator::EmulatedSite| {
        site.device().reading(Role::Clock).unwrap_or(0.0)
    };
    let start_h = 3.0 * 24.0; // 4 January 00:00
    let wait_for_step = |step: f64| {
        let deadline = Instant::now() + Duration::from_secs(120);
        while hours(&site) < start_h + step / 12.0 {
            assert!(
                Instant::now() < deadline,
                "the emulator did not reach step {step}"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    };
    // Steps 24-29 (02:00-02:30, setback): zone 0's slot holds the clamped 60 F, not 50 F.
    wait_for_step(24.0);
    let heat = emulator
        .zone(0)
        .unwrap()
        .commandable(Role::HeatingSetpoint)
        .unwrap();
    let written = heat.slots[7].expect("zone 0's heating set point written at priority 8");
    assert!(
        (written - (60.0 - 32.0) / 1.8).abs() < 1e-3,
        "zone 0 holds {written} C at 02:00, not the safe band's 60 F"
    );
    // Zone 3 garbage for an hour (steps 36-47): a reading of 1e9 C, then no value.
    wait_for_step(36.0);
    emulator
        .zone(3)
        .unwrap()
        .inject(Role::ZoneTemperature, PointFault::Value(1e9));
    wait_for_step(42.0);
    emulator
        .zone(3)
        .unwrap()
        .inject(Role::ZoneTemperature, PointFault::NoValue);
    wait_for_step(48.0);
    emulator.zone(3).unwrap().device().clear_all();
    // Zone 2's device disappears for two hours (steps 60-84), then comes back.
    wait_for_step(60.0);
    emulator.stop_zone(2);
    wait_for_step(84.0);
    emulator.start_zone(2).unwrap();

    let report = launcher.join().unwrap();
    emulator.wait().unwrap();
    assert_eq!(
        report["completed"],
        true,
        "{report}\n{}",
        vavswarm_tests::log_tails(&run)
    );
    let rows = steps(&run);
    assert_eq!(rows.len() as u64, STEPS);
    let offline = |zone: usize| -> Vec<usize> {
        rows.iter()
            .enumerate()
            .filter(|(_, r)| r[&format!("zone{zone}_offline")] == "1")
            .map(|(k, _)| k)
            .collect()
    };
    let away = offline(2);
    assert!(
        away.len() >= 20 && away.iter().all(|k| (60..=95).contains(k)),
        "zone 2 offline at steps {away:?}"
    );
    assert!(
        rows[100..].iter().all(|r| r["zone2_offline"] == "0"),
        "zone 2 rejoined"
    );
    for k in &away {
        assert_eq!(
            rows[*k]["zone2_missed"], "1",
            "an offline zone sits the step out"
        );
    }
    let controller_log = std::fs::read_to_string(run.join("logs/controller.log")).unwrap();
    assert!(
        controller_log
            .lines()
            .any(|l| l.contains("deciding without every zone's state") && l.contains("[2]")),
        "the controller saw zone 2 missing"
    );
    let garbage = offline(3);
    assert!(
        !garbage.is_empty() && garbage.iter().all(|k| (36..=50).contains(k)),
        "zone 3 offline at steps {garbage:?}"
    );
    for row in &rows {
        for zone in 0..6 {
            let t: f64 = row[&format!("zone{zone}_t_c")].parse().unwrap();
            assert!(
                t.is_nan() || (5.0..40.0).contains(&t),
                "a zone temperature of {t} C recorded"
            );
            let heat: f64 = row[&format!("zone{zone}_heat_sp_c")].parse().unwrap();
            assert!(heat >= 15.5, "a heating set point of {heat} C applied");
        }
    }
    let gw3 = read_json(&run.join("zone-3/gateway.json"));
    let rejected: u64 = gw3["counters"]["rejected"]
        .as_object()
        .unwrap()
        .values()
        .filter_map(serde_json::Value::as_u64)
        .sum();
    assert!(
        rejected > 0,
        "zone 3's garbage was rejected and counted: {gw3}"
    );
    let gw2 = read_json(&run.join("zone-2/gateway.json"));
    assert!(
        gw2["counters"]["went_offline"].as_u64().unwrap() >= 1,
        "{gw2}"
    );
    assert!(
        gw2["counters"]["came_online"].as_u64().unwrap() >= 2,
        "{gw2}"
    );
    // When the swarm stopped it gave back every slot it wrote.
    for zone in 0..6 {
        for role in [Role::HeatingSetpoint, Role::CoolingSetpoint] {
            let slots = emulator
                .zone(zone)
                .unwrap()
                .commandable(role)
                .unwrap()
                .slots;
            assert!(
                slots.iter().all(Option::is_none),
                "zone {zone} {role}: {slots:?}"
            );
        }
    }
    emulator.shutdown();
}

#[test]
fn a_wall_clock_site_without_a_device_takes_the_weather_file_and_leaves_the_energy_unknown() {
    let _one = PACED.lock().unwrap_or_else(|p| p.into_inner());
    let dir = tempfile::tempdir().unwrap();
    // No site device: the wall clock paces 24 steps at 3,000x, in New York's time zone.
    let text = vavswarm_launcher::emulate::loopback_swarm(
        "hil-wall",
        "modbus",
        &points(""),
        "kind = \"schedule\"",
        "",
    )
    .unwrap();
    let site = text.find("[site]").unwrap();
    let zones = text.find("[zones]").unwrap();
    let text = format!(
        "{}[site]\nclock = \"wall\"\nspeed = 3000.0\nsteps = 24\ntime_zone = \"America/New_York\"\n{}",
        &text[..site],
        &text[zones..]
    );
    let swarm_path = dir.path().join("hil-wall.toml");
    std::fs::write(&swarm_path, text).unwrap();
    let swarm = SwarmFile::load(&swarm_path).unwrap();
    let emulator = Emulator::start(
        &swarm,
        EmulatorOptions {
            speed: 3000.0,
            wait_for_clients: None,
            out_dir: dir.path().join("emulator"),
        },
    )
    .unwrap();
    let run = dir.path().join("run");
    let report = launch(&swarm_path, &run);
    assert_eq!(
        report["completed"],
        true,
        "{report}\n{}",
        vavswarm_tests::log_tails(&run)
    );
    let rows = steps(&run);
    assert_eq!(rows.len(), 24, "the wall clock's 24 steps");
    for row in &rows {
        assert_eq!(
            row["hvac_j"], "NaN",
            "no meter: a step's energy is unknown, not zero"
        );
        let outdoor: f64 = row["outdoor_c"].parse().unwrap();
        assert!(
            (-30.0..45.0).contains(&outdoor),
            "outdoor {outdoor} C from the weather file"
        );
    }
    let energy = &report["summary"]["kpis"]["episodes"][0]["energy"];
    assert!(
        energy["hvac_mj"].is_null(),
        "the KPIs say unknown: {energy}"
    );
    let site = read_json(&run.join("site.json"));
    assert_eq!(site["outdoor_from_weather_file"], 24, "{site}");
    assert_eq!(site["energy_unknown_steps"], 24, "{site}");
    // Consecutive steps are 5 simulated minutes apart, whatever the wall clock did.
    let hours: Vec<f64> = rows
        .iter()
        .map(|r| r["sim_hours"].parse().unwrap())
        .collect();
    for pair in hours.windows(2) {
        let d = pair[1] - pair[0];
        assert!(
            (d - 1.0 / 12.0).abs() < 1e-3 || d < -8000.0,
            "steps {pair:?} apart"
        );
    }
    emulator.shutdown();
}
