//! The gateway's clients against the emulated devices, over real sockets on loopback.

mod common;

use std::net::SocketAddr;
use std::time::Duration;

use common::*;
use vavswarm_gateway::band::f_to_c;
use vavswarm_gateway::codec::{BacnetValue, RawValue, RejectReason};
use vavswarm_gateway::device::{FieldDevice, ModbusDevice};
use vavswarm_gateway::emulator::{
    BacnetServer, EmulatedSite, ModbusServer, PointFault, SiteInit, site_bacnet_points,
    site_modbus_points,
};
use vavswarm_gateway::gateway::{Gateway, GatewayConfig, PollReport, Setpoints, WriteOutcome};
use vavswarm_gateway::points::{DeviceKind, PointMap, Role};

fn sp(h_f: f64, c_f: f64) -> Setpoints {
    Setpoints {
        heating_c: f_to_c(h_f),
        cooling_c: f_to_c(c_f),
    }
}

fn close(a: Option<f64>, b: f64, tol: f64) -> bool {
    a.is_some_and(|a| (a - b).abs() <= tol)
}

/// What a zone's readings must be after a poll of the office of `common::zone()`.
fn assert_zone_readings<D: FieldDevice>(gw: &Gateway<D>) {
    let r = |role| gw.reading(role).map(|r| r.value);
    assert!(
        close(r(Role::ZoneTemperature), 22.5, 1e-5),
        "{:?}",
        r(Role::ZoneTemperature)
    );
    assert!(close(r(Role::ZoneHumidity), 45.0, 1e-5));
    assert!(close(r(Role::Power), 1200.0, 1e-3));
    assert!(
        close(r(Role::HeatingSetpoint), f_to_c(65.0), 0.006),
        "the schedule in force"
    );
    assert!(close(r(Role::CoolingSetpoint), f_to_c(80.0), 0.006));
}

/// The emulated analog values refuse a present value of another datatype, as a standard
/// object does: a BOOLEAN `true` or an ENUMERATED 3 is no set point (they became 1 °C and
/// 3 °C in force). Written over the wire as they come, by our client's raw write.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_present_value_of_the_wrong_datatype_is_refused() {
    let zone = zone();
    let server = bacnet_zone(&zone, 0).await;
    let mut gw = bacnet_gateway(server.address(), GatewayConfig::default());
    assert!(matches!(gw.poll().await, PollReport::Polled { .. }));
    let heat = gw
        .map()
        .get(Role::HeatingSetpoint)
        .cloned()
        .expect("mapped");
    for wrong in [BacnetValue::Boolean(true), BacnetValue::Enumerated(3)] {
        let e = gw
            .device_mut()
            .write(&heat, &RawValue::Bacnet(wrong.clone()))
            .await
            .expect_err("refused");
        assert!(
            e.to_string().to_lowercase().contains("invalid")
                && e.to_string().to_lowercase().contains("data"),
            "{wrong:?}: {e}"
        );
    }
    assert!(
        zone.commandable(Role::HeatingSetpoint)
            .expect("commandable")
            .slots
            .iter()
            .all(Option::is_none),
        "nothing in force"
    );
    // Its own datatype is taken.
    gw.device_mut()
        .write(&heat, &RawValue::Bacnet(BacnetValue::Real(21.0)))
        .await
        .expect("a REAL");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bacnet_reads_every_role_writes_at_its_priority_and_relinquishes() {
    let zone = zone();
    let server = bacnet_zone(&zone, 0).await;
    // The heartbeat at every call (its interval is the gateway's own, tested in its unit tests).
    let every_call = GatewayConfig {
        heartbeat_interval_ms: 0,
        ..GatewayConfig::default()
    };
    let mut gw = bacnet_gateway(server.address(), every_call);
    let PollReport::Polled { rejected, .. } = gw.poll().await else {
        panic!("the device answers");
    };
    assert!(rejected.is_empty(), "{rejected:?}");
    assert_zone_readings(&gw);

    let out = gw.command(sp(70.0, 75.0)).await.expect("written");
    assert_eq!(out, [WriteOutcome::Verified; 2]);
    let (h, c) = zone.effective_setpoints();
    assert!(
        (h - f_to_c(70.0)).abs() < 1e-5 && (c - f_to_c(75.0)).abs() < 1e-5,
        "{h} {c}"
    );
    let slots = zone
        .commandable(Role::HeatingSetpoint)
        .expect("commandable")
        .slots;
    assert!(
        slots
            .iter()
            .enumerate()
            .all(|(i, s)| s.is_some() == (i + 1 == usize::from(PRIORITY))),
        "{slots:?}"
    );

    // The priority array read over BACnet shows our slot and only it.
    let map = gw.map().clone();
    let heat = map.get(Role::HeatingSetpoint).expect("mapped");
    let pa = gw
        .device_mut()
        .priority_array(heat)
        .await
        .expect("read")
        .expect("BACnet has one");
    for (i, v) in pa.iter().enumerate() {
        let ours = i + 1 == usize::from(PRIORITY);
        assert_eq!(
            !matches!(v, RawValue::Bacnet(BacnetValue::Null)),
            ours,
            "slot {}: {v:?}",
            i + 1
        );
    }

    for _ in 0..2 {
        gw.heartbeat().await.expect("toggled");
    }
    assert_eq!(zone.heartbeat().changes, 2);

    gw.relinquish_all().await.expect("given back");
    let pa = gw
        .device_mut()
        .priority_array(heat)
        .await
        .expect("read")
        .expect("BACnet has one");
    assert!(
        pa.iter().all(|v| *v == RawValue::Bacnet(BacnetValue::Null)),
        "{pa:?}"
    );
    let cool = map.get(Role::CoolingSetpoint).expect("mapped");
    let pa = gw
        .device_mut()
        .priority_array(cool)
        .await
        .expect("read")
        .expect("BACnet has one");
    assert!(
        pa.iter().all(|v| *v == RawValue::Bacnet(BacnetValue::Null)),
        "{pa:?}"
    );
    let (h, c) = zone.effective_setpoints();
    assert_eq!((h, c), (f_to_c(65.0), f_to_c(80.0)), "back to the schedule");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn modbus_reads_every_role_writes_and_releases() {
    let zone = zone();
    let server = modbus_zone(&zone, 0).await;
    let mut gw = modbus_gateway(server.address(), GatewayConfig::default());
    let PollReport::Polled { rejected, .. } = gw.poll().await else {
        panic!("the device answers");
    };
    assert!(rejected.is_empty(), "{rejected:?}");
    assert_zone_readings(&gw);

    let out = gw.command(sp(70.0, 75.0)).await.expect("written");
    assert_eq!(out, [WriteOutcome::Verified; 2]);
    let (h, c) = zone.effective_setpoints();
    // 16-bit registers in 0.01 °C.
    assert!(
        (h - f_to_c(70.0)).abs() < 0.006 && (c - f_to_c(75.0)).abs() < 0.006,
        "{h} {c}"
    );
    let slots = zone
        .commandable(Role::CoolingSetpoint)
        .expect("commandable")
        .slots;
    assert!(
        slots[15].is_some() && slots[..15].iter().all(Option::is_none),
        "Modbus writes slot 16: {slots:?}"
    );

    gw.heartbeat().await.expect("toggled");
    assert_eq!(zone.heartbeat().changes, 1);

    gw.relinquish_all().await.expect("released");
    for role in [Role::HeatingSetpoint, Role::CoolingSetpoint] {
        let slots = zone.commandable(role).expect("commandable").slots;
        assert!(slots.iter().all(Option::is_none), "{role}: {slots:?}");
    }
    assert_eq!(zone.effective_setpoints(), (f_to_c(65.0), f_to_c(80.0)));
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_site_device_serves_weather_energy_and_the_clock_on_both_protocols() {
    let site = EmulatedSite::new(SiteInit {
        outdoor_c: -3.5,
        outdoor_rh_pct: 81.0,
        energy_j: 3.6e9 + 0.5,
        sim_hours: 4380.0 + 1.0 / 12.0,
    });
    let b = BacnetServer::start(site.device(), &site_bacnet_points(), 2001, loopback(0))
        .await
        .expect("starts");
    let m = ModbusServer::start(
        site.device(),
        &site_modbus_points(),
        SocketAddr::V4(loopback(0)),
    )
    .await
    .expect("starts");
    let bmap = PointMap::bacnet(DeviceKind::Site, &site_bacnet_points()).expect("valid");
    let mmap = PointMap::modbus(DeviceKind::Site, &site_modbus_points()).expect("valid");
    let mut bgw = Gateway::new(bacnet_device(b.address()), bmap, GatewayConfig::default());
    let mut mgw = Gateway::new(modbus_device(m.address()), mmap, GatewayConfig::default());
    for report in [bgw.poll().await, mgw.poll().await] {
        assert!(
            matches!(report, PollReport::Polled { ref rejected, .. } if rejected.is_empty()),
            "{report:?}"
        );
    }
    for gw_read in [bgw.reading(Role::Clock), mgw.reading(Role::Clock)] {
        // Doubles on both protocols: the step's clock comes through exactly.
        assert_eq!(gw_read.map(|r| r.value), Some(4380.0 + 1.0 / 12.0));
    }
    for gw_read in [
        bgw.reading(Role::EnergyMeter),
        mgw.reading(Role::EnergyMeter),
    ] {
        assert_eq!(gw_read.map(|r| r.value), Some(3.6e9 + 0.5));
    }
    for gw_read in [
        bgw.reading(Role::OutdoorTemperature),
        mgw.reading(Role::OutdoorTemperature),
    ] {
        assert_eq!(gw_read.map(|r| r.value), Some(-3.5));
    }
    b.stop().await;
    m.stop().await;
}

/// Injects each fault on the zone temperature, polls, and checks the reason counted. A NaN
/// and "no value" show as the point's datatype shows them: BACnet gives a NaN REAL and NULL,
/// a float register NaN for both, a 16-bit register its 0x8000 sentinel for both.
async fn faults_are_rejected<D: FieldDevice>(
    gw: &mut Gateway<D>,
    zone: &vavswarm_gateway::emulator::EmulatedZone,
    (nan, no_value): (RejectReason, RejectReason),
) {
    assert!(matches!(gw.poll().await, PollReport::Polled { .. }));
    let good = gw.reading(Role::ZoneTemperature).expect("read");
    let cases = [
        (PointFault::Value(f64::NAN), nan),
        (PointFault::Value(72.0), RejectReason::WrongUnits),
        (PointFault::Value(1.0e9), RejectReason::OutOfRange),
        (PointFault::NoValue, no_value),
        (PointFault::ErrorReply, RejectReason::DeviceError),
    ];
    for (fault, reason) in cases {
        zone.inject(Role::ZoneTemperature, fault);
        let before = gw.counters().rejected.get(reason);
        let PollReport::Polled { rejected, .. } = gw.poll().await else {
            panic!("the device answers");
        };
        assert_eq!(
            rejected
                .iter()
                .map(|(r, e)| (*r, e.reason()))
                .collect::<Vec<_>>(),
            vec![(Role::ZoneTemperature, reason)],
            "{fault:?}"
        );
        assert_eq!(gw.counters().rejected.get(reason), before + 1, "{fault:?}");
        assert_eq!(
            gw.reading(Role::ZoneTemperature),
            Some(good),
            "{fault:?}: never passed on"
        );
        assert!(gw.is_online(), "an error reply is no outage");
    }
    zone.device().clear_all();
    gw.poll().await;
    assert_ne!(
        gw.reading(Role::ZoneTemperature),
        Some(good),
        "a fresh reading again"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bacnet_garbage_sentinels_wrong_units_and_errors_are_rejected_and_counted() {
    let zone = zone();
    let server = bacnet_zone(&zone, 0).await;
    let mut gw = bacnet_gateway(server.address(), GatewayConfig::default());
    faults_are_rejected(
        &mut gw,
        &zone,
        (RejectReason::NotANumber, RejectReason::Sentinel),
    )
    .await;
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn modbus_garbage_sentinels_wrong_units_and_exceptions_are_rejected_and_counted() {
    let zone = zone();
    let server = modbus_zone(&zone, 0).await;
    // The gateway's map reads the float registers (NaN is their "no value")...
    let mut gw = modbus_gateway(server.address(), GatewayConfig::default());
    faults_are_rejected(
        &mut gw,
        &zone,
        (RejectReason::NotANumber, RejectReason::NotANumber),
    )
    .await;
    // ...and a map of the scaled 16-bit registers sees the 0x8000 sentinel.
    let points: Vec<_> = vavswarm_gateway::emulator::zone_modbus_layout()
        .into_iter()
        .filter(|p| {
            [
                "zone-temperature",
                "zone-humidity",
                "hvac-power",
                "heating-setpoint",
                "cooling-setpoint",
            ]
            .contains(&p.name.as_str())
        })
        .collect();
    let map = PointMap::modbus(DeviceKind::Zone, &points).expect("valid");
    let mut gw16 = Gateway::new(
        modbus_device(server.address()),
        map,
        GatewayConfig::default(),
    );
    faults_are_rejected(
        &mut gw16,
        &zone,
        (RejectReason::Sentinel, RejectReason::Sentinel),
    )
    .await;
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_command_outside_the_safe_band_never_reaches_either_device() {
    let zone = zone();
    let b = bacnet_zone(&zone, 0).await;
    let m = modbus_zone(&zone, 0).await;
    let mut bgw = bacnet_gateway(b.address(), GatewayConfig::default());
    let mut mgw = modbus_gateway(m.address(), GatewayConfig::default());
    bgw.poll().await;
    mgw.poll().await;
    for bad in [sp(55.0, 75.0), sp(70.0, 95.0), sp(75.0, 70.0)] {
        assert!(bgw.command(bad).await.is_err());
        assert!(mgw.command(bad).await.is_err());
    }
    assert_eq!(
        bgw.counters().refused_outside_band + mgw.counters().refused_outside_band,
        6
    );
    for role in [Role::HeatingSetpoint, Role::CoolingSetpoint] {
        assert_eq!(zone.device().writes(role), 0, "{role} never written");
        assert!(
            zone.commandable(role)
                .expect("commandable")
                .slots
                .iter()
                .all(Option::is_none)
        );
    }
    b.stop().await;
    m.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_bacnet_device_stopped_mid_run_goes_offline_and_comes_back() {
    let zone = zone();
    let server = bacnet_zone(&zone, 0).await;
    let at = server.address();
    let mut gw = bacnet_gateway(at, fast_backoff());
    assert!(matches!(gw.poll().await, PollReport::Polled { .. }));
    server.stop().await;
    assert!(
        matches!(gw.poll().await, PollReport::Unreachable(_)),
        "stopped"
    );
    assert!(!gw.is_online());
    assert_eq!(
        gw.command(sp(70.0, 75.0)).await,
        Err(vavswarm_gateway::gateway::CommandError::Offline)
    );
    wait_backoff(Duration::from_millis(20)).await;
    assert!(
        matches!(gw.poll().await, PollReport::Unreachable(_)),
        "still stopped"
    );
    let server = bacnet_zone(&zone, at.port()).await;
    wait_backoff(Duration::from_millis(20)).await;
    assert!(matches!(gw.poll().await, PollReport::Polled { .. }), "back");
    assert!(gw.is_online());
    let c = gw.counters();
    assert_eq!((c.went_offline, c.came_online), (1, 2));
    assert!(c.reconnect_attempts >= 2);
    gw.command(sp(70.0, 75.0))
        .await
        .expect("written after the outage");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_modbus_device_stopped_or_silent_goes_offline_and_comes_back() {
    let zone = zone();
    let server = modbus_zone(&zone, 0).await;
    let at = server.address();
    let mut gw = modbus_gateway(at, fast_backoff());
    assert!(matches!(gw.poll().await, PollReport::Polled { .. }));
    server.stop().await;
    let PollReport::Unreachable(e) = gw.poll().await else {
        panic!("stopped");
    };
    assert!(e.is_unreachable(), "{e}");
    wait_backoff(Duration::from_millis(20)).await;
    let PollReport::Unreachable(e) = gw.poll().await else {
        panic!("still stopped");
    };
    assert!(
        matches!(e, vavswarm_gateway::device::DeviceError::Refused { .. }),
        "{e}"
    );
    let server = modbus_zone(&zone, at.port()).await;
    wait_backoff(Duration::from_millis(20)).await;
    assert!(matches!(gw.poll().await, PollReport::Polled { .. }), "back");
    // A device that stops answering without closing: a time-out, then offline.
    zone.device().set_silent(true);
    let PollReport::Unreachable(e) = gw.poll().await else {
        panic!("silent");
    };
    assert!(
        matches!(e, vavswarm_gateway::device::DeviceError::Timeout { .. }),
        "{e}"
    );
    zone.device().set_silent(false);
    wait_backoff(Duration::from_millis(20)).await;
    assert!(
        matches!(gw.poll().await, PollReport::Polled { .. }),
        "answering again"
    );
    assert_eq!(gw.counters().went_offline, 2);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_refused_connection_is_a_typed_error() {
    // A port nothing listens on: bind one, note it, close it.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port();
    let mut dev: ModbusDevice = modbus_device(SocketAddr::V4(loopback(port)));
    let e = dev.connect().await.expect_err("nothing there");
    assert!(
        matches!(e, vavswarm_gateway::device::DeviceError::Refused { .. }),
        "{e}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_bacnet_devices_share_a_port_on_their_own_addresses() {
    // The way a building's devices all use 47808: one address each. A free port stands in
    // for 47808, which other programs on a test machine may hold.
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a port")
        .port();
    let (a, b) = (zone(), zone());
    b.set_readings(19.0, 50.0, 0.0);
    let at = |last| std::net::SocketAddrV4::new(std::net::Ipv4Addr::new(127, 0, 0, last), port);
    let sa = BacnetServer::start(
        a.device(),
        &vavswarm_gateway::emulator::zone_bacnet_points(PRIORITY),
        1001,
        at(2),
    )
    .await
    .expect("first device");
    let sb = BacnetServer::start(
        b.device(),
        &vavswarm_gateway::emulator::zone_bacnet_points(PRIORITY),
        1002,
        at(3),
    )
    .await
    .expect("second device on the same port");
    let mut ga = bacnet_gateway(sa.address(), GatewayConfig::default());
    let mut gb = bacnet_gateway(sb.address(), GatewayConfig::default());
    ga.poll().await;
    gb.poll().await;
    assert_eq!(
        ga.reading(Role::ZoneTemperature).map(|r| r.value),
        Some(22.5)
    );
    assert_eq!(
        gb.reading(Role::ZoneTemperature).map(|r| r.value),
        Some(19.0)
    );
    sa.stop().await;
    sb.stop().await;
}
