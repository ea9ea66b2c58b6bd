use super::*;

#[test]
fn the_highest_priority_slot_wins_over_the_relinquish_default() {
    let mut c = Commandable::new(24.0);
    assert_eq!((c.effective(), c.active_priority()), (24.0, None));
    c.command(16, Some(26.0));
    c.command(8, Some(23.0));
    assert_eq!((c.effective(), c.active_priority()), (23.0, Some(8)));
    c.command(8, None);
    assert_eq!(c.effective(), 26.0);
    c.command(16, None);
    assert_eq!(c.effective(), 24.0);
    // Outside 1–16: nothing happens.
    c.command(0, Some(1.0));
    c.command(17, Some(1.0));
    assert_eq!(c.slots, [None; 16]);
}

#[test]
fn the_schedule_is_the_relinquish_default() {
    let zone = EmulatedZone::new(ZoneInit::default());
    zone.set_schedule(20.0, 25.0);
    assert_eq!(zone.effective_setpoints(), (20.0, 25.0));
    zone.device()
        .lock()
        .write(Role::CoolingSetpoint, 12, Some(23.0))
        .expect("accepted");
    zone.set_schedule(19.0, 26.0);
    assert_eq!(zone.effective_setpoints(), (19.0, 23.0));
    assert_eq!(zone.device().writes(Role::CoolingSetpoint), 1);
    let pa = zone
        .device()
        .priority_array(Role::CoolingSetpoint)
        .expect("commandable");
    assert_eq!(pa[11], Some(23.0));
}

#[test]
fn the_device_refuses_what_a_real_one_would() {
    let zone = EmulatedZone::new(ZoneInit::default());
    let mut s = zone.device().lock();
    assert_eq!(
        s.write(Role::ZoneTemperature, 16, Some(20.0)),
        Err(Refusal::ReadOnly)
    );
    assert_eq!(
        s.write(Role::HeatingSetpoint, 16, Some(500.0)),
        Err(Refusal::OutOfRange)
    );
    drop(s);
    zone.inject(Role::HeatingSetpoint, PointFault::ErrorReply);
    assert_eq!(
        zone.device()
            .lock()
            .write(Role::HeatingSetpoint, 16, Some(20.0)),
        Err(Refusal::Failing)
    );
    assert_eq!(zone.device().writes(Role::HeatingSetpoint), 0);
}

#[test]
fn faults_change_what_a_point_serves_until_cleared() {
    let zone = EmulatedZone::new(ZoneInit::default());
    zone.set_readings(23.0, 40.0, 500.0);
    assert_eq!(
        zone.device().lock().serve(Role::ZoneTemperature),
        Served::Value(23.0)
    );
    zone.inject(Role::ZoneTemperature, PointFault::Value(72.0));
    assert_eq!(
        zone.device().lock().serve(Role::ZoneTemperature),
        Served::Raw(72.0)
    );
    zone.inject(Role::ZoneTemperature, PointFault::NoValue);
    assert_eq!(
        zone.device().lock().serve(Role::ZoneTemperature),
        Served::NoValue
    );
    zone.device().clear(Role::ZoneTemperature);
    assert_eq!(
        zone.device().lock().serve(Role::ZoneTemperature),
        Served::Value(23.0)
    );
}

#[test]
fn heartbeat_changes_are_counted() {
    let zone = EmulatedZone::new(ZoneInit::default());
    for v in [1.0, 1.0, 0.0, 1.0] {
        zone.device()
            .lock()
            .write(Role::Heartbeat, 16, Some(v))
            .expect("accepted");
    }
    let hb = zone.heartbeat();
    assert_eq!((hb.value, hb.changes), (true, 3));
    assert!(hb.last_change.is_some());
}

#[test]
fn the_site_device_serves_its_readings() {
    let site = EmulatedSite::new(SiteInit {
        outdoor_c: 5.0,
        outdoor_rh_pct: 80.0,
        energy_j: 1.0e9,
        sim_hours: 4380.25,
    });
    let s = site.device().lock();
    assert_eq!(s.serve(Role::Clock), Served::Value(4380.25));
    assert_eq!(s.serve(Role::EnergyMeter), Served::Value(1.0e9));
}

#[test]
fn every_layout_point_checks() {
    for p in zone_modbus_layout().iter().chain(&site_modbus_points()) {
        crate::points::modbus_point_unchecked(p).expect("valid");
    }
    for p in zone_bacnet_points(12).iter().chain(&site_bacnet_points()) {
        crate::points::bacnet_point_unchecked(p).expect("valid");
    }
}
