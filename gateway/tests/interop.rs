//! Other implementations against the emulated devices: Python's pymodbus and bacpypes3
//! (installed into a virtualenv the tests create or reuse), and Debian's mbpoll; and our
//! clients against pymodbus's and bacpypes3's servers.

mod common;

use std::process::Command;

use common::*;
use serde_json::Value;
use vavswarm_gateway::band::f_to_c;
use vavswarm_gateway::codec::{BacnetValue, RawValue};
use vavswarm_gateway::device::FieldDevice;
use vavswarm_gateway::gateway::{GatewayConfig, PollReport, Setpoints, WriteOutcome};
use vavswarm_gateway::points::Role;

fn sp(h_f: f64, c_f: f64) -> Setpoints {
    Setpoints {
        heating_c: f_to_c(h_f),
        cooling_c: f_to_c(c_f),
    }
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is no number in {v}"))
}

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free UDP port")
        .port()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pymodbus_reads_and_writes_the_emulated_zone() {
    let zone = zone();
    let server = modbus_zone(&zone, 0).await;
    let at = server.address();
    let out = python::script(
        "modbus_client.py",
        &[at.ip().to_string(), at.port().to_string()],
    )
    .await;
    let v: Value = serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"));
    assert_eq!(num(&v, "temperature_f32"), 22.5);
    assert_eq!(num(&v, "humidity_f32"), 45.0);
    assert_eq!(num(&v, "power_f32"), 1200.0);
    assert!((num(&v, "temperature_i16") - 22.5).abs() < 1e-9);
    assert!(
        (num(&v, "heating_before") - f_to_c(65.0)).abs() < 0.006,
        "the schedule in force"
    );
    assert!((num(&v, "cooling_before") - f_to_c(80.0)).abs() < 0.006);
    assert!((num(&v, "heating_written") - 21.5).abs() < 1e-9);
    assert_eq!(num(&v, "cooling_written"), 24.5);
    assert_eq!(v["heartbeat"], Value::Bool(true));
    assert!(
        (num(&v, "heating_released") - f_to_c(65.0)).abs() < 0.006,
        "released to the schedule"
    );
    assert_eq!(v["unmapped_is_exception"], Value::Bool(true));
    // The device's own view: the cooling write holds Modbus's slot, the heating one is gone.
    let cool = zone
        .commandable(Role::CoolingSetpoint)
        .expect("commandable");
    assert_eq!(cool.slots[15], Some(24.5));
    let heat = zone
        .commandable(Role::HeatingSetpoint)
        .expect("commandable");
    assert!(heat.slots.iter().all(Option::is_none), "{:?}", heat.slots);
    assert_eq!(zone.device().writes(Role::HeatingSetpoint), 2);
    assert_eq!(zone.heartbeat().changes, 1);
    server.stop().await;
}

/// pymodbus as an integrator writes: both set points in one FC16, releases with NaNs
/// other than 0x7FC00000.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pymodbus_writes_both_set_points_at_once_and_releases_with_any_nan() {
    let zone = zone();
    let server = modbus_zone(&zone, 0).await;
    let at = server.address();
    let out = python::script(
        "modbus_integrator.py",
        &[at.ip().to_string(), at.port().to_string()],
    )
    .await;
    let v: Value = serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"));
    assert!((num(&v, "heating_pair") - 21.0).abs() < 1e-9, "{v}");
    assert!((num(&v, "cooling_pair") - 24.0).abs() < 1e-9, "{v}");
    assert_eq!(v["half_point_refused"], Value::Bool(true));
    assert!(
        (num(&v, "heating_released") - f_to_c(65.0)).abs() < 1e-4,
        "released to the schedule: {v}"
    );
    assert!(
        (num(&v, "cooling_released") - f_to_c(80.0)).abs() < 1e-4,
        "{v}"
    );
    for role in [Role::HeatingSetpoint, Role::CoolingSetpoint] {
        let slots = zone.commandable(role).expect("commandable").slots;
        assert!(slots.iter().all(Option::is_none), "{role}: {slots:?}");
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bacpypes3_reads_and_writes_the_emulated_zone() {
    let zone = zone();
    let server = bacnet_zone(&zone, 0).await;
    let local = format!("127.0.0.1/8:{}", free_udp_port());
    let out = python::script(
        "bacnet_client.py",
        &["--address".into(), local, server.address().to_string()],
    )
    .await;
    let v: Value = serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"));
    assert_eq!(num(&v, "temperature"), 22.5);
    assert_eq!(num(&v, "humidity"), 45.0);
    assert_eq!(num(&v, "power"), 1200.0);
    assert_eq!(v["units"], "degrees-celsius");
    let objects: Vec<&str> = v["object_list"]
        .as_array()
        .expect("a list")
        .iter()
        .filter_map(Value::as_str)
        .collect();
    for o in [
        "device,1001",
        "analog-input,1",
        "analog-input,2",
        "analog-input,3",
        "analog-value,1",
        "analog-value,2",
        "binary-value,1",
    ] {
        assert!(objects.contains(&o), "{o} in {objects:?}");
    }
    assert_eq!(v["name"], "heating-setpoint");
    assert!((num(&v, "relinquish_default") - f_to_c(65.0)).abs() < 1e-5);
    assert_eq!(num(&v, "heating_written"), 21.5);
    let written = v["slots_written"].as_array().expect("16 slots");
    assert_eq!(written.len(), 16);
    for (i, s) in written.iter().enumerate() {
        assert_eq!(s.as_f64(), (i == 8).then_some(21.5), "slot {}", i + 1);
    }
    assert_eq!(v["heartbeat"], "active");
    let released = v["slots_released"].as_array().expect("16 slots");
    assert!(released.iter().all(Value::is_null), "{released:?}");
    assert!((num(&v, "heating_released") - f_to_c(65.0)).abs() < 1e-5);
    let refusal = v["input_write"].as_str().expect("text");
    assert!(refusal.contains("write-access-denied"), "{refusal}");
    // The device's own view.
    let cool = zone
        .commandable(Role::CoolingSetpoint)
        .expect("commandable");
    assert_eq!(cool.slots[8], Some(24.5));
    assert!(
        zone.commandable(Role::HeatingSetpoint)
            .expect("commandable")
            .slots
            .iter()
            .all(Option::is_none)
    );
    assert_eq!(zone.heartbeat().changes, 1);
    server.stop().await;
}

/// Runs Debian's mbpoll once; fails with how to install it when it is missing.
fn mbpoll(args: &[String]) -> String {
    let out = Command::new("mbpoll")
        .args(args)
        .output()
        .unwrap_or_else(|e| {
            panic!("cannot run mbpoll ({e}); install it: apt-get install -y mbpoll")
        });
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "mbpoll {args:?} failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// The values of mbpoll's `[ref]: value` lines.
fn mbpoll_values(out: &str) -> Vec<f64> {
    out.lines()
        .filter_map(|l| l.trim().strip_prefix('[')?.split_once("]:"))
        .filter_map(|(_, v)| v.trim().parse().ok())
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mbpoll_reads_and_writes_the_emulated_zone() {
    let zone = zone();
    let server = modbus_zone(&zone, 0).await;
    let port = server.address().port().to_string();
    // PDU addresses (-0), big-endian words (-B), one poll (-1), a 2 s time-out.
    let base = |table: &str, reference: &str| -> Vec<String> {
        [
            "-m",
            "tcp",
            "-a",
            "1",
            "-0",
            "-1",
            "-B",
            "-o",
            "2",
            "-p",
            &port,
            "-t",
            table,
            "-r",
            reference,
            "127.0.0.1",
        ]
        .map(String::from)
        .to_vec()
    };
    let read = tokio::task::spawn_blocking({
        let mut args = base("3:float", "100");
        args.extend(["-c".into(), "3".into()]);
        move || mbpoll(&args)
    })
    .await
    .expect("no panic");
    assert_eq!(mbpoll_values(&read), vec![22.5, 45.0, 1200.0], "{read}");
    let mut write = base("4", "1");
    write.push("2350".into());
    tokio::task::spawn_blocking(move || mbpoll(&write))
        .await
        .expect("no panic");
    let cool = zone
        .commandable(Role::CoolingSetpoint)
        .expect("commandable");
    assert_eq!(cool.slots[15], Some(23.5));
    assert_eq!(zone.effective_setpoints().1, 23.5);
    server.stop().await;
}

fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free TCP port")
        .port()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn our_bacnet_client_drives_a_bacpypes3_device() {
    let port = free_udp_port();
    let args = [
        "--address".to_string(),
        format!("127.0.0.1/8:{port}"),
        "--instance".into(),
        "3001".into(),
    ];
    let _device =
        tokio::task::spawn_blocking(move || python::Served::start("bacnet_device.py", &args))
            .await
            .expect("started");
    let mut gw = bacnet_gateway(loopback(port), GatewayConfig::default());
    let PollReport::Polled { rejected, .. } = gw.poll().await else {
        panic!("bacpypes3 answers");
    };
    assert!(rejected.is_empty(), "{rejected:?}");
    assert_eq!(
        gw.reading(Role::ZoneTemperature).map(|r| r.value),
        Some(22.5)
    );
    assert_eq!(gw.reading(Role::Power).map(|r| r.value), Some(1200.0));
    let out = gw.command(sp(70.0, 75.0)).await.expect("written");
    assert_eq!(
        out,
        [WriteOutcome::Verified; 2],
        "our priority is above the device's own"
    );
    let map = gw.map().clone();
    let heat = map.get(Role::HeatingSetpoint).expect("mapped");
    let pa = gw
        .device_mut()
        .priority_array(heat)
        .await
        .expect("read")
        .expect("16 slots");
    assert_eq!(
        pa[usize::from(PRIORITY) - 1],
        RawValue::Bacnet(BacnetValue::Real(f_to_c(70.0) as f32))
    );
    gw.heartbeat().await.expect("heartbeat written");
    gw.heartbeat().await.expect("heartbeat written");
    gw.relinquish_all().await.expect("relinquished");
    let pa = gw
        .device_mut()
        .priority_array(heat)
        .await
        .expect("read")
        .expect("16 slots");
    assert_eq!(
        pa[usize::from(PRIORITY) - 1],
        RawValue::Bacnet(BacnetValue::Null),
        "{pa:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn our_modbus_client_drives_a_pymodbus_device() {
    let port = free_tcp_port();
    let args = [port.to_string()];
    let _device =
        tokio::task::spawn_blocking(move || python::Served::start("modbus_device.py", &args))
            .await
            .expect("started");
    let mut gw = modbus_gateway(
        std::net::SocketAddr::V4(loopback(port)),
        GatewayConfig::default(),
    );
    let PollReport::Polled { rejected, .. } = gw.poll().await else {
        panic!("pymodbus answers");
    };
    assert!(rejected.is_empty(), "{rejected:?}");
    assert_eq!(gw.reading(Role::ZoneHumidity).map(|r| r.value), Some(45.0));
    assert!(
        (gw.reading(Role::CoolingSetpoint)
            .map(|r| r.value)
            .unwrap_or(0.0)
            - 26.67)
            .abs()
            < 1e-9
    );
    let out = gw.command(sp(70.0, 75.0)).await.expect("written");
    assert_eq!(out, [WriteOutcome::Verified; 2]);
    gw.heartbeat().await.expect("heartbeat written");
    gw.relinquish_all().await.expect("released");
    let map = gw.map().clone();
    let heat = map.get(Role::HeatingSetpoint).expect("mapped");
    assert_eq!(
        gw.device_mut().read(heat).await,
        Ok(RawValue::Words(vec![0x8000])),
        "the release value"
    );
}
