//! The gateway's logic against a device in memory (the socket tests are in tests/).

use super::*;
use crate::codec::{BacnetValue, RejectReason};
use crate::emulator::zone_bacnet_points;

/// A device in memory: values per role, an on/off switch, error replies per role.
#[derive(Debug, Default)]
struct Fake {
    values: BTreeMap<Role, RawValue>,
    /// What a priority-slot read returns (when set).
    slots: BTreeMap<Role, RawValue>,
    unreachable: bool,
    error_replies: BTreeSet<Role>,
    /// Writes the device accepted, in order (role, value); relinquishes are NULL.
    log: Vec<(Role, RawValue)>,
    /// Ignore writes (the read-back then shows the old value).
    ignore_writes: bool,
    /// Hold REAL set points rounded to this step, °F (a device that shows 0.5 °F).
    round_f: Option<f64>,
    connects: u32,
}

impl Fake {
    fn zone() -> Fake {
        let mut f = Fake::default();
        for (role, v) in [
            (Role::ZoneTemperature, 22.5),
            (Role::ZoneHumidity, 45.0),
            (Role::Power, 1200.0),
            (Role::HeatingSetpoint, 20.0),
            (Role::CoolingSetpoint, 24.0),
        ] {
            f.values.insert(role, BacnetValue::Real(v).into());
        }
        f
    }

    fn gone(&self) -> DeviceError {
        DeviceError::Timeout {
            device: "fake".into(),
            timeout: Duration::from_millis(1),
        }
    }

    fn check(&self, role: Role) -> Result<(), DeviceError> {
        if self.unreachable {
            return Err(self.gone());
        }
        if self.error_replies.contains(&role) {
            return Err(DeviceError::BacnetError {
                device: "fake".into(),
                class: "device".into(),
                code: "operational-problem".into(),
            });
        }
        Ok(())
    }

    fn writes_of(&self, role: Role) -> Vec<RawValue> {
        self.log
            .iter()
            .filter(|(r, _)| *r == role)
            .map(|(_, v)| v.clone())
            .collect()
    }
}

impl FieldDevice for Fake {
    async fn connect(&mut self) -> Result<(), DeviceError> {
        self.connects += 1;
        if self.unreachable {
            Err(self.gone())
        } else {
            Ok(())
        }
    }

    async fn disconnect(&mut self) {}

    async fn read(&mut self, point: &Point) -> Result<RawValue, DeviceError> {
        self.check(point.role)?;
        Ok(self
            .values
            .get(&point.role)
            .cloned()
            .unwrap_or(BacnetValue::Null.into()))
    }

    async fn write(&mut self, point: &Point, value: &RawValue) -> Result<(), DeviceError> {
        self.check(point.role)?;
        self.log.push((point.role, value.clone()));
        let value = match (self.round_f, value) {
            (Some(step), RawValue::Bacnet(BacnetValue::Real(c))) => {
                let f = f64::from(*c) * 9.0 / 5.0 + 32.0;
                let held = ((f / step).round() * step - 32.0) * 5.0 / 9.0;
                BacnetValue::Real(held as f32).into()
            }
            _ => value.clone(),
        };
        let value = &value;
        if !self.ignore_writes {
            self.values.insert(point.role, value.clone());
            self.slots.insert(point.role, value.clone());
        }
        Ok(())
    }

    async fn relinquish(&mut self, point: &Point) -> Result<(), DeviceError> {
        self.check(point.role)?;
        self.log.push((point.role, BacnetValue::Null.into()));
        self.slots.remove(&point.role);
        Ok(())
    }

    async fn read_command_slot(&mut self, point: &Point) -> Result<Option<RawValue>, DeviceError> {
        self.check(point.role)?;
        Ok(Some(
            self.slots
                .get(&point.role)
                .cloned()
                .unwrap_or(BacnetValue::Null.into()),
        ))
    }

    async fn priority_array(
        &mut self,
        _point: &Point,
    ) -> Result<Option<Vec<RawValue>>, DeviceError> {
        Ok(None)
    }
}

fn map() -> PointMap {
    PointMap::bacnet(DeviceKind::Zone, &zone_bacnet_points(12)).expect("the emulator's map")
}

fn gateway(config: GatewayConfig) -> Gateway<Fake> {
    Gateway::new(Fake::zone(), map(), config)
}

async fn online(config: GatewayConfig) -> Gateway<Fake> {
    let mut gw = gateway(config);
    assert!(matches!(gw.poll().await, PollReport::Polled { .. }));
    assert!(gw.is_online());
    gw
}

fn sp(h_f: f64, c_f: f64) -> Setpoints {
    Setpoints {
        heating_c: band::f_to_c(h_f),
        cooling_c: band::f_to_c(c_f),
    }
}

fn real(v: f64) -> RawValue {
    BacnetValue::Real(v as f32).into()
}

#[tokio::test]
async fn a_poll_keeps_valid_readings_and_counts_the_rest_by_reason() {
    let mut gw = gateway(GatewayConfig::default());
    assert!(!gw.is_online(), "offline until the first poll");
    let dev = gw.device_mut();
    dev.values
        .insert(Role::ZoneHumidity, BacnetValue::Real(f32::NAN).into());
    dev.values.insert(Role::Power, BacnetValue::Null.into());
    dev.error_replies.insert(Role::HeatingSetpoint);
    let PollReport::Polled { accepted, rejected } = gw.poll().await else {
        panic!("the device answered");
    };
    assert!(gw.is_online());
    assert_eq!(accepted, vec![Role::ZoneTemperature, Role::CoolingSetpoint]);
    let reasons: Vec<(Role, RejectReason)> =
        rejected.iter().map(|(r, e)| (*r, e.reason())).collect();
    assert_eq!(
        reasons,
        vec![
            (Role::ZoneHumidity, RejectReason::NotANumber),
            (Role::Power, RejectReason::Sentinel),
            (Role::HeatingSetpoint, RejectReason::DeviceError),
        ]
    );
    let c = gw.counters();
    assert_eq!(
        (c.polls, c.readings_accepted, c.rejected.total()),
        (1, 2, 3)
    );
    assert_eq!(
        gw.reading(Role::ZoneTemperature).map(|r| r.value),
        Some(22.5)
    );
    assert_eq!(gw.reading(Role::ZoneHumidity), None, "never passed on");
    assert_eq!(
        gw.fresh(Role::ZoneTemperature, Duration::from_secs(3600)),
        Some(22.5)
    );
}

#[tokio::test]
async fn a_rejected_reading_leaves_the_last_good_one_with_its_age() {
    let mut gw = online(GatewayConfig::default()).await;
    let first = gw.reading(Role::ZoneTemperature).expect("read");
    gw.device_mut()
        .values
        .insert(Role::ZoneTemperature, real(72.0));
    gw.poll().await;
    let kept = gw.reading(Role::ZoneTemperature).expect("kept");
    assert_eq!(kept, first, "72 on a °C point is not passed on");
    assert_eq!(gw.counters().rejected.wrong_units, 1);
}

#[tokio::test]
async fn an_unreachable_device_goes_offline_backs_off_and_comes_back() {
    let config = GatewayConfig {
        backoff_initial_ms: 1,
        backoff_max_ms: 4,
        ..GatewayConfig::default()
    };
    let mut gw = online(config).await;
    gw.device_mut().unreachable = true;
    assert!(matches!(gw.poll().await, PollReport::Unreachable(_)));
    assert!(!gw.is_online());
    let mut waits = vec![gw.backoff()];
    for _ in 0..3 {
        tokio::time::sleep(Duration::from_millis(6)).await;
        assert!(matches!(gw.poll().await, PollReport::Unreachable(_)));
        waits.push(gw.backoff());
    }
    let ms = |n| Some(Duration::from_millis(n));
    assert_eq!(
        waits,
        vec![ms(1), ms(2), ms(4), ms(4)],
        "doubling up to the maximum"
    );
    let c = *gw.counters();
    assert_eq!(
        (c.went_offline, c.reconnect_attempts, c.came_online),
        (1, 3, 1)
    );
    gw.device_mut().unreachable = false;
    tokio::time::sleep(Duration::from_millis(6)).await;
    assert!(matches!(gw.poll().await, PollReport::Polled { .. }));
    assert!(gw.is_online());
    assert_eq!(gw.backoff(), None);
    assert_eq!(gw.counters().came_online, 2);
}

#[tokio::test]
async fn while_backing_off_a_poll_does_not_touch_the_device() {
    let config = GatewayConfig {
        backoff_initial_ms: 3_600_000,
        backoff_max_ms: 3_600_000,
        ..GatewayConfig::default()
    };
    let mut gw = online(config).await;
    gw.device_mut().unreachable = true;
    gw.poll().await;
    let connects = gw.device_mut().connects;
    let PollReport::Waiting { retry_in } = gw.poll().await else {
        panic!("waiting");
    };
    assert!(retry_in > Duration::from_secs(3000));
    assert_eq!(gw.device_mut().connects, connects);
    assert_eq!(gw.counters().polls_waiting, 1);
    // Commands are not written while offline.
    assert_eq!(gw.command(sp(70.0, 75.0)).await, Err(CommandError::Offline));
    assert_eq!(gw.counters().commands_while_offline, 1);
}

#[tokio::test]
async fn a_command_outside_the_safe_band_never_reaches_the_device() {
    let mut gw = online(GatewayConfig::default()).await;
    for bad in [
        sp(59.0, 75.0),
        sp(70.0, 91.0),
        sp(76.0, 74.0),
        Setpoints {
            heating_c: f64::NAN,
            cooling_c: 24.0,
        },
        Setpoints {
            heating_c: 20.0,
            cooling_c: f64::INFINITY,
        },
    ] {
        assert!(
            matches!(gw.command(bad).await, Err(CommandError::Refused { .. })),
            "{bad:?}"
        );
    }
    assert_eq!(gw.counters().refused_outside_band, 5);
    assert!(gw.device_mut().log.is_empty(), "nothing written");
    // The band's own edges are inside.
    assert!(gw.command(sp(60.0, 90.0)).await.is_ok());
}

#[tokio::test]
async fn a_set_point_is_written_when_it_changes_and_verified() {
    let mut gw = online(GatewayConfig::default()).await;
    let first = gw.command(sp(70.0, 75.0)).await.expect("written");
    assert_eq!(first, [WriteOutcome::Verified; 2]);
    let again = gw.command(sp(70.0, 75.0)).await.expect("nothing to write");
    assert_eq!(again, [WriteOutcome::Unchanged; 2]);
    let moved = gw.command(sp(70.0, 76.0)).await.expect("cooling written");
    assert_eq!(moved, [WriteOutcome::Unchanged, WriteOutcome::Verified]);
    let dev = gw.device_mut();
    assert_eq!(dev.writes_of(Role::HeatingSetpoint).len(), 1);
    assert_eq!(dev.writes_of(Role::CoolingSetpoint).len(), 2);
    let c = *gw.counters();
    assert_eq!((c.writes, c.writes_unchanged, c.writes_verified), (3, 3, 3));
    assert_eq!(
        gw.held().collect::<Vec<_>>(),
        vec![Role::HeatingSetpoint, Role::CoolingSetpoint]
    );
}

#[tokio::test]
async fn raising_heating_above_the_cooling_in_force_writes_cooling_first() {
    let mut gw = online(GatewayConfig::default()).await;
    // In force: 20 / 24 °C. Ask for 25 / 27 °C.
    gw.command(Setpoints {
        heating_c: 25.0,
        cooling_c: 27.0,
    })
    .await
    .expect("written");
    let order: Vec<Role> = gw.device_mut().log.iter().map(|(r, _)| *r).collect();
    assert_eq!(order, vec![Role::CoolingSetpoint, Role::HeatingSetpoint]);
}

#[tokio::test]
async fn a_write_the_device_does_not_show_is_not_verified_and_retried() {
    let mut gw = online(GatewayConfig::default()).await;
    gw.device_mut().ignore_writes = true;
    // Far from what the device holds (20 and 24 °C): no rounding explains it.
    let out = gw.command(sp(66.0, 80.0)).await.expect("acknowledged");
    assert_eq!(out, [WriteOutcome::NotVerified; 2]);
    assert_eq!(gw.counters().verify_failures, 2);
    gw.command(sp(66.0, 80.0)).await.expect("acknowledged");
    assert_eq!(
        gw.device_mut().writes_of(Role::HeatingSetpoint).len(),
        2,
        "written again"
    );
}

#[tokio::test]
async fn a_write_held_under_a_higher_priority_is_overridden_not_failed() {
    let mut gw = online(GatewayConfig::default()).await;
    gw.command(sp(70.0, 75.0)).await.expect("written");
    // An operator at a higher priority: the present value differs, our slot holds ours.
    let dev = gw.device_mut();
    dev.ignore_writes = true;
    dev.slots
        .insert(Role::CoolingSetpoint, real(band::f_to_c(76.0)));
    let out = gw.command(sp(70.0, 76.0)).await.expect("written");
    assert_eq!(out[1], WriteOutcome::Overridden);
    assert_eq!(gw.counters().writes_overridden, 1);
}

#[tokio::test]
async fn relinquish_all_gives_back_every_slot_written() {
    let mut gw = online(GatewayConfig::default()).await;
    gw.command(sp(70.0, 75.0)).await.expect("written");
    gw.relinquish_all().await.expect("given back");
    assert_eq!(gw.held().count(), 0);
    let dev = gw.device_mut();
    assert_eq!(dev.slots.len(), 0, "no slot of ours left");
    assert_eq!(
        dev.writes_of(Role::HeatingSetpoint).last(),
        Some(&BacnetValue::Null.into())
    );
    assert_eq!(gw.counters().relinquishes, 2);
    // The next command writes again, even with the same values.
    gw.command(sp(70.0, 75.0)).await.expect("written");
    assert_eq!(gw.device_mut().writes_of(Role::HeatingSetpoint).len(), 3);
}

#[tokio::test]
async fn a_device_that_rounds_is_not_written_again_every_step() {
    let mut gw = online(GatewayConfig::default()).await;
    gw.device_mut().round_f = Some(0.5);
    // 71.3 °F and 74.2 °F are held as 71.5 °F and 74.0 °F.
    let out = gw.command(sp(71.3, 74.2)).await.expect("written");
    assert_eq!(out, [WriteOutcome::Verified, WriteOutcome::Verified]);
    assert_eq!(gw.counters().writes_verified_within_tolerance, 2);
    for _ in 0..10 {
        let out = gw.command(sp(71.3, 74.2)).await.expect("unchanged");
        assert_eq!(out, [WriteOutcome::Unchanged, WriteOutcome::Unchanged]);
    }
    assert_eq!(gw.device_mut().writes_of(Role::HeatingSetpoint).len(), 1);
    assert_eq!(gw.counters().verify_failures, 0);
    // Beyond the tolerance it is a failed write, tried again next time.
    let mut strict = online(GatewayConfig {
        readback_tolerance_c: 0.05,
        ..GatewayConfig::default()
    })
    .await;
    strict.device_mut().round_f = Some(0.5);
    strict.command(sp(71.3, 74.2)).await.expect("written");
    strict.command(sp(71.3, 74.2)).await.expect("written again");
    assert_eq!(
        strict.device_mut().writes_of(Role::HeatingSetpoint).len(),
        2
    );
    assert_eq!(strict.counters().verify_failures, 4);
}

#[tokio::test]
async fn a_point_is_written_within_its_interval_and_its_daily_budget() {
    let mut gw = online(GatewayConfig {
        min_write_interval_ms: 60,
        max_writes_per_point_per_day: 3,
        ..GatewayConfig::default()
    })
    .await;
    let flicker = [sp(70.0, 75.0), sp(68.0, 77.0)];
    assert_ne!(
        gw.command(flicker[0]).await.expect("first"),
        [WriteOutcome::Deferred; 2]
    );
    // A policy flip right after: put off, not written.
    let out = gw.command(flicker[1]).await.expect("too soon");
    assert_eq!(out, [WriteOutcome::Deferred; 2]);
    assert_eq!(gw.counters().writes_deferred_interval, 2);
    // Flickering on at the interval: three writes of each point, then the budget holds.
    for k in 1..6 {
        tokio::time::sleep(Duration::from_millis(65)).await;
        gw.command(flicker[k % 2]).await.expect("commanded");
    }
    let heats = gw.device_mut().writes_of(Role::HeatingSetpoint).len();
    assert_eq!(heats, 3, "the day's budget of 3 writes");
    assert!(gw.counters().writes_deferred_budget >= 2);
    assert_eq!(gw.writes_by_point().values().copied().max(), Some(3));
}

#[tokio::test]
async fn a_new_gateway_gives_back_every_command_slot_of_the_map_it_never_wrote() {
    // What another process held (a node killed outright): this gateway wrote nothing.
    let mut gw = online(GatewayConfig::default()).await;
    let dev = gw.device_mut();
    dev.slots.insert(Role::HeatingSetpoint, real(20.0));
    dev.slots.insert(Role::CoolingSetpoint, real(24.0));
    assert_eq!(gw.held().count(), 0);
    gw.relinquish_every_command().await.expect("given back");
    let dev = gw.device_mut();
    assert_eq!(dev.slots.len(), 0, "no slot left: {:?}", dev.slots);
    for role in [Role::HeatingSetpoint, Role::CoolingSetpoint] {
        assert_eq!(
            dev.writes_of(role),
            vec![BacnetValue::Null.into()],
            "{role}"
        );
    }
    assert!(
        dev.writes_of(Role::ZoneTemperature).is_empty(),
        "reads are left alone"
    );
    assert_eq!(gw.held().count(), 0);
}

#[tokio::test]
async fn an_unreachable_device_keeps_the_slots_pending() {
    let mut gw = online(GatewayConfig::default()).await;
    gw.command(sp(70.0, 75.0)).await.expect("written");
    gw.device_mut().unreachable = true;
    let e = gw.relinquish_all().await.expect_err("device gone");
    assert_eq!(
        e.pending,
        vec![Role::HeatingSetpoint, Role::CoolingSetpoint]
    );
    assert!(!gw.is_online());
    gw.device_mut().unreachable = false;
    gw.relinquish_all()
        .await
        .expect("tried again, even while backing off");
    assert_eq!(gw.held().count(), 0);
}

#[tokio::test]
async fn losing_the_controller_relinquishes_by_default() {
    let mut gw = online(GatewayConfig::default()).await;
    gw.command(sp(70.0, 75.0)).await.expect("written");
    gw.controller_lost(sp(65.0, 80.0))
        .await
        .expect("relinquished");
    assert_eq!(gw.held().count(), 0);
    assert_eq!(gw.counters().controller_lost, 1);
    let dev = gw.device_mut();
    assert_eq!(
        dev.writes_of(Role::CoolingSetpoint).last(),
        Some(&BacnetValue::Null.into())
    );
}

#[tokio::test]
async fn losing_the_controller_can_follow_the_schedule() {
    let mut gw = online(GatewayConfig {
        on_controller_lost: ControllerLost::FollowSchedule,
        ..GatewayConfig::default()
    })
    .await;
    gw.command(sp(70.0, 75.0)).await.expect("written");
    gw.controller_lost(sp(65.0, 80.0))
        .await
        .expect("schedule written");
    let dev = gw.device_mut();
    assert_eq!(
        dev.writes_of(Role::CoolingSetpoint).last(),
        Some(&real(band::f_to_c(80.0)))
    );
    assert_eq!(gw.held().count(), 2);
}

#[tokio::test]
async fn the_heartbeat_toggles_at_its_interval() {
    let mut gw = online(GatewayConfig {
        heartbeat_interval_ms: 40,
        ..GatewayConfig::default()
    })
    .await;
    for _ in 0..3 {
        gw.heartbeat().await.expect("written");
        // Asked again at once (every poll does): not written.
        gw.heartbeat().await.expect("not due");
        tokio::time::sleep(Duration::from_millis(45)).await;
    }
    let beats = gw.device_mut().writes_of(Role::Heartbeat);
    let e = |v| BacnetValue::Enumerated(v).into();
    assert_eq!(beats, vec![e(1), e(0), e(1)]);
    assert_eq!(gw.counters().heartbeats, 3);
    assert_eq!(
        gw.held().count(),
        0,
        "a heartbeat without a priority holds no slot"
    );
}

#[tokio::test]
async fn a_set_point_rounded_out_of_the_band_is_refused() {
    // A device holding set points in half degrees: 60 °F = 15.56 °C rounds to 15.5 °C.
    let points = crate::emulator::zone_modbus_points()
        .into_iter()
        .map(|mut p| {
            if p.role == Role::HeatingSetpoint {
                p.scale = Some(0.5);
            }
            p
        })
        .collect::<Vec<_>>();
    let map = PointMap::modbus(DeviceKind::Zone, &points).expect("validates");
    let mut gw = Gateway::new(Fake::default(), map, GatewayConfig::default());
    gw.device_mut()
        .values
        .insert(Role::ZoneTemperature, RawValue::Words(vec![0x41B4, 0]));
    gw.poll().await;
    let e = gw
        .command(sp(60.0, 75.0))
        .await
        .expect_err("15.5 °C is below the band");
    assert!(
        matches!(
            e,
            CommandError::Unencodable {
                role: Role::HeatingSetpoint,
                ..
            }
        ),
        "{e}"
    );
    assert!(gw.device_mut().log.is_empty());
}

#[test]
fn the_config_names_its_bad_field() {
    assert_eq!(GatewayConfig::default().validate(), Ok(()));
    let bad = |c: GatewayConfig| c.validate().expect_err("refused");
    assert!(
        bad(GatewayConfig {
            poll_interval_ms: 0,
            ..GatewayConfig::default()
        })
        .starts_with("poll_interval_ms")
    );
    assert!(
        bad(GatewayConfig {
            backoff_initial_ms: 0,
            ..GatewayConfig::default()
        })
        .starts_with("backoff_initial_ms")
    );
    assert!(
        bad(GatewayConfig {
            backoff_max_ms: 10,
            ..GatewayConfig::default()
        })
        .starts_with("backoff_max_ms (10) must be at least")
    );
    assert!(
        bad(GatewayConfig {
            backoff_max_ms: u64::MAX,
            ..GatewayConfig::default()
        })
        .contains("above a day")
    );
    let c: GatewayConfig =
        toml::from_str("on_controller_lost = \"follow_schedule\"\n").expect("parses");
    assert_eq!(c.on_controller_lost, ControllerLost::FollowSchedule);
    assert!(
        toml::from_str::<GatewayConfig>("poll_ms = 5\n").is_err(),
        "unknown fields are refused"
    );
}
