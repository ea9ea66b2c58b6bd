//! The plant on the real EnergyPlus engine, on short episodes (three January days).

use vavswarm_agents::{BuildingSchedule, ZoneSpread};
use vavswarm_plant::energyplus::{
    self, Decision, EnergyPlusError, Observation, RunSpec, Simulation, ZoneSetpoints, meters,
};
use vavswarm_plant::model::{FloorPlan, Variant};
use vavswarm_tests::*;

fn hold(_: &Observation) -> Decision {
    Decision::Hold
}

/// The error of a run that must fail.
fn failure(spec: RunSpec) -> EnergyPlusError {
    match energyplus::run(engine(), spec, hold) {
        Ok((summary, _)) => panic!("the run should have failed, it gave {summary:?}"),
        Err(e) => e,
    }
}

/// Runs the building schedule through the actuators (our copy, not the model's).
fn schedule_controller() -> impl FnMut(&Observation) -> Decision + Send + 'static {
    let schedule = BuildingSchedule::default();
    move |obs| {
        let band = schedule.band(obs.time.is_workday(), obs.time.hour_of_day);
        Decision::Act(vec![
            Some(ZoneSetpoints::from_fahrenheit(
                band.heating_f,
                band.cooling_f
            ));
            obs.zones.len()
        ])
    }
}

#[test]
fn steps_are_twelve_an_hour_with_no_sizing_or_warmup_steps() {
    let (spec, _dir) = run_spec(&three_days(Variant::Open));
    let (summary, recorded) = energyplus::run(engine(), spec, recording(hold)).unwrap();
    assert_eq!(recorded.seen.len(), 3 * 24 * 12);
    assert_eq!(summary.steps, 3 * 24 * 12);
    assert_eq!(summary.steps_per_hour, 12);
    assert_eq!(summary.zones.len(), 6);
    // Binding the zones asks for each handle once: a second request of an actuator handle
    // is one of EnergyPlus's warnings, twelve of them in every run.
    assert_eq!(
        summary.warnings, 0,
        "EnergyPlus warned about the plant's run"
    );
}

#[test]
fn the_calendar_comes_from_energyplus() {
    let (spec, _dir) = run_spec(&three_days(Variant::Open));
    let mut sim = Simulation::start(engine(), spec).unwrap();
    let mut seen = Vec::new();
    while let Some(obs) = sim.next_observation() {
        seen.push((obs.step, obs.time));
        sim.hold().unwrap();
    }
    let summary = sim.finish().unwrap();
    assert_eq!(seen.len() as u64, summary.steps);
    assert_eq!(
        seen.len(),
        3 * 24 * 12,
        "three days, 12 steps an hour, nothing else"
    );
    let (first_step, first) = seen[0];
    assert_eq!(first_step, 0);
    // 4 January 2006 was a Wednesday: EnergyPlus numbers Sunday 1, so Wednesday is 4.
    assert_eq!((first.month, first.day, first.day_of_week), (1, 4, 4));
    assert!(
        first.hour_of_day.abs() < 1e-9,
        "the first step starts at midnight"
    );
    assert!((first.step_hours - 1.0 / 12.0).abs() < 1e-12);
    for pair in seen.windows(2) {
        let ((a_step, a), (b_step, b)) = (pair[0], pair[1]);
        assert_eq!(b_step, a_step + 1);
        let gap = (b.day_of_year as f64 * 24.0 + b.hour_of_day)
            - (a.day_of_year as f64 * 24.0 + a.hour_of_day);
        assert!(
            (gap - 1.0 / 12.0).abs() < 1e-6,
            "steps are 5 minutes apart: {a:?} -> {b:?}"
        );
    }
    let (_, last) = seen[seen.len() - 1];
    assert_eq!((last.month, last.day, last.day_of_week), (1, 6, 6));
    assert!((last.hour_of_day - (24.0 - 1.0 / 12.0)).abs() < 1e-6);
}

#[test]
fn the_meter_sum_equals_energyplus_own_run_period_report() {
    let (spec, _dir) = run_spec(&three_days(Variant::Open));
    let out = spec.output_dir.clone();
    let (summary, _) = energyplus::run(engine(), spec, hold).unwrap();
    let mtr = std::fs::read_to_string(out.join("eplusout.mtr")).unwrap();
    let totals = meters::run_period_totals(&mtr);
    let close = |ours: f64, theirs: f64| (ours - theirs).abs() <= 1e-9 * theirs.abs().max(1.0);
    let e = summary.energy;
    assert!(e.hvac_j > 1e8, "three January days use real energy: {e:?}");
    for (name, ours) in [
        ("Electricity:HVAC", e.hvac_j),
        ("Heating:Electricity", e.heating_j),
        ("Cooling:Electricity", e.cooling_j),
        ("Fans:Electricity", e.fans_j),
    ] {
        let theirs = totals
            .get(name)
            .copied()
            .unwrap_or_else(|| panic!("{name} missing from the .mtr"));
        assert!(
            close(ours, theirs),
            "{name}: our sum {ours} J, EnergyPlus {theirs} J"
        );
    }
}

#[test]
fn observations_carry_each_steps_energy_one_step_later() {
    let (spec, _dir) = run_spec(&three_days(Variant::Open));
    let mut sim = Simulation::start(engine(), spec).unwrap();
    let mut sum = 0.0;
    let mut first = None;
    while let Some(obs) = sim.next_observation() {
        first.get_or_insert(obs.last_step_energy.hvac_j);
        sum += obs.last_step_energy.hvac_j;
        sim.hold().unwrap();
    }
    let summary = sim.finish().unwrap();
    assert_eq!(first, Some(0.0), "no step precedes step 0");
    // Every step but the last is reported in the next observation.
    assert!(sum < summary.energy.hvac_j && sum > 0.99 * summary.energy.hvac_j);
}

#[test]
fn widening_the_set_points_to_the_safe_band_saves_energy() {
    let scenario = three_days(Variant::Open);
    let (spec, _d1) = run_spec(&scenario);
    let (baseline, _) = energyplus::run(engine(), spec, hold).unwrap();
    let (spec, _d2) = run_spec(&scenario);
    let safe_band = ZoneSetpoints::from_fahrenheit(60.0, 90.0);
    let (wide, _) = energyplus::run(engine(), spec, move |obs: &Observation| {
        Decision::Act(vec![Some(safe_band); obs.zones.len()])
    })
    .unwrap();
    let saving = 1.0 - wide.energy.hvac_j / baseline.energy.hvac_j;
    assert!(
        saving > 0.2,
        "60-90 °F instead of the schedule must save a lot in January, saved {:.1} %",
        100.0 * saving
    );
}

#[test]
fn set_points_written_are_the_set_points_in_force() {
    let (spec, _dir) = run_spec(&three_days(Variant::Open));
    let mut sim = Simulation::start(engine(), spec).unwrap();
    let target = ZoneSetpoints {
        heating_c: 17.5,
        cooling_c: 28.5,
    };
    let mut checked = 0;
    while let Some(obs) = sim.next_observation() {
        if obs.step > 0 {
            for z in &obs.zones {
                assert!(
                    (z.heating_setpoint_c - target.heating_c).abs() < 1e-9,
                    "{z:?}"
                );
                assert!(
                    (z.cooling_setpoint_c - target.cooling_c).abs() < 1e-9,
                    "{z:?}"
                );
            }
            checked += 1;
        }
        let n = obs.zones.len();
        sim.actuate(vec![Some(target); n]).unwrap();
        if obs.step == 50 {
            break;
        }
    }
    assert_eq!(checked, 50);
    let summary = sim.finish().unwrap();
    assert!(summary.stopped_early);
}

#[test]
fn our_copy_of_the_building_schedule_equals_the_models_own() {
    // Same energy whether the model's thermostat schedule runs or our copy is actuated every
    // step: the calendar (weekdays, hours) agrees between EnergyPlus and vavswarm.
    let scenario = three_days(Variant::Open);
    let (spec, _d1) = run_spec(&scenario);
    let (model_schedule, _) = energyplus::run(engine(), spec, hold).unwrap();
    let (spec, _d2) = run_spec(&scenario);
    let (our_schedule, _) = energyplus::run(engine(), spec, schedule_controller()).unwrap();
    let ratio = our_schedule.energy.hvac_j / model_schedule.energy.hvac_j;
    // A weekday or an hour off would move the energy by percents; the tolerance only absorbs
    // the noise of other tests' simulations running in this process at the same time.
    assert!(
        (ratio - 1.0).abs() < 1e-4,
        "ours {our_schedule:?} vs the model's {model_schedule:?}"
    );
}

#[test]
fn the_generated_zones_have_the_plans_areas() {
    let plan = FloorPlan::builtin("plan-a").unwrap();
    let (spec, _dir) = run_spec(&three_days(Variant::Open));
    let mut sim = Simulation::start(engine(), spec).unwrap();
    let zones = sim.zones().to_vec();
    let _ = sim.next_observation();
    sim.finish().unwrap();
    assert_eq!(zones.len(), plan.zones.len());
    for (zone, expected) in zones.iter().zip(plan.zone_areas()) {
        assert!(
            (zone.floor_area_m2 - expected).abs() < 1e-3 * expected,
            "{}: EnergyPlus {} m², plan {expected} m²",
            zone.name,
            zone.floor_area_m2
        );
    }
    let total: f64 = zones.iter().map(|z| z.floor_area_m2).sum();
    assert!(
        (total - 931.5).abs() < 1.5,
        "plan A is 931.5 m², EnergyPlus says {total}"
    );
}

fn spread_of(variant: Variant) -> (vavswarm_agents::SpreadFigures, String) {
    let (spec, _dir) = run_spec(&three_days(variant));
    let eio_path = spec.output_dir.join("eplusout.eio");
    let (_, recorded) = energyplus::run(engine(), spec, recording(hold)).unwrap();
    let mut spread = ZoneSpread::default();
    for obs in &recorded.seen {
        spread.add(
            &obs.zones
                .iter()
                .map(|z| z.temperature_c)
                .collect::<Vec<_>>(),
        );
    }
    (spread.figures(), std::fs::read_to_string(eio_path).unwrap())
}

#[test]
fn open_offices_exchange_air_between_zones_and_closed_ones_do_not() {
    let (open, open_eio) = spread_of(Variant::Open);
    let (closed, closed_eio) = spread_of(Variant::Closed);
    // EnergyPlus turns each air boundary into a ZoneCrossMixing pair and lists it in the .eio.
    let mixing = |eio: &str| {
        eio.lines()
            .filter(|l| {
                l.trim_start()
                    .starts_with("CrossMixing Airflow Stats Nominal, Air Boundary Mixing")
            })
            .count()
    };
    // One mixing pair for each pair of zones that share a wall (plan A: 1-2, 1-3, 2-3, 2-6,
    // 3-4, 3-5, 3-6, 4-5, 5-6).
    let plan = FloorPlan::builtin("plan-a").unwrap();
    let mut neighbours: Vec<(usize, usize)> = plan
        .adjacency()
        .shared
        .iter()
        .map(|w| (w.a.zone, w.b.zone))
        .collect();
    neighbours.sort();
    neighbours.dedup();
    assert_eq!(neighbours.len(), 9);
    assert_eq!(
        mixing(&open_eio),
        neighbours.len(),
        "every shared wall of the open office mixes air"
    );
    assert_eq!(mixing(&closed_eio), 0, "solid partitions exchange no air");
    // The physics the paper argues from: mixing air evens the zones out.
    assert!(
        open.delta_t_f < closed.delta_t_f && open.variance_f2 < closed.variance_f2,
        "open {open:?} vs closed {closed:?}"
    );
}

#[test]
fn a_model_of_the_users_own_is_discovered_not_assumed() {
    let dir = tempfile::tempdir().unwrap();
    let spec = RunSpec::new(fixture("one-room.idf"), greenville_epw(), dir.path());
    let (summary, _) = energyplus::run(engine(), spec, hold).unwrap();
    // "Storage" has no thermostat: only "Studio" can be controlled.
    let names: Vec<&str> = summary.zones.iter().map(|z| z.name.as_str()).collect();
    assert_eq!(names, ["Studio"]);
    assert!((summary.zones[0].floor_area_m2 - 48.0).abs() < 1e-6);
    assert_eq!(summary.steps_per_hour, 6, "the model's own time step");
    assert_eq!(
        summary.steps,
        3 * 24 * 6,
        "the model's own run period, 4-6 January"
    );
    assert!(summary.energy.hvac_j > 0.0);
}

#[test]
fn a_model_without_thermostats_is_refused_with_what_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let spec = RunSpec::new(fixture("no-thermostat.idf"), greenville_epw(), dir.path());
    let err = failure(spec);
    assert!(
        matches!(err, EnergyPlusError::Uncontrollable { .. }),
        "{err}"
    );
    let text = err.to_string();
    assert!(
        text.contains("dual set-point thermostat") && text.contains("ZoneControl:Thermostat"),
        "{text}"
    );
    let dir = tempfile::tempdir().unwrap();
    let mut spec = RunSpec::new(fixture("one-room.idf"), greenville_epw(), dir.path());
    spec.zones = Some(vec!["Studio".into(), "Attic".into()]);
    let text = failure(spec).to_string();
    assert!(
        text.contains("\"Attic\"") && text.contains("Storage, Studio"),
        "{text}"
    );
}

#[test]
fn a_missing_weather_file_is_an_error_before_energyplus_starts() {
    let dir = tempfile::tempdir().unwrap();
    let spec = RunSpec::new(
        fixture("one-room.idf"),
        dir.path().join("nowhere.epw"),
        dir.path(),
    );
    let text = failure(spec).to_string();
    assert!(
        text.contains("weather file") && text.contains("nowhere.epw"),
        "{text}"
    );
}

#[test]
fn a_corrupt_idf_fails_with_energyplus_own_severe_lines() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("corrupt.idf");
    let text = std::fs::read_to_string(fixture("one-room.idf")).unwrap();
    // Break one object: a zone surface that names a construction nobody defined.
    std::fs::write(
        &model,
        text.replacen(
            "Studio Roof, Roof, Roof,",
            "Studio Roof, Roof, Nonexistent Layer,",
            1,
        ),
    )
    .unwrap();
    let err = failure(RunSpec::new(
        &model,
        greenville_epw(),
        dir.path().join("out"),
    ));
    let EnergyPlusError::Failed { severe, .. } = &err else {
        panic!("expected a failed run, got {err}")
    };
    assert!(
        severe
            .iter()
            .any(|l| l.to_uppercase().contains("NONEXISTENT LAYER")),
        "{severe:?}"
    );
    let dir = tempfile::tempdir().unwrap();
    let garbage = dir.path().join("garbage.idf");
    std::fs::write(&garbage, "this is not ; an idf , file;;;").unwrap();
    let err = failure(RunSpec::new(
        &garbage,
        greenville_epw(),
        dir.path().join("out"),
    ));
    assert!(matches!(err, EnergyPlusError::Failed { .. }), "{err}");
}

#[test]
fn a_panicking_controller_is_an_error_not_a_crash() {
    let (spec, _dir) = run_spec(&three_days(Variant::Open));
    let outcome = energyplus::run(engine(), spec, |obs: &Observation| {
        if obs.step == 10 {
            panic!("controller bug");
        }
        Decision::Hold
    });
    let Err(EnergyPlusError::ControllerPanic { step, message }) = outcome else {
        panic!("expected a panic report")
    };
    assert_eq!(step, 10);
    assert!(message.contains("controller bug"));
}

#[test]
fn bad_actuations_are_refused() {
    let (spec, _dir) = run_spec(&three_days(Variant::Open));
    let mut sim = Simulation::start(engine(), spec).unwrap();
    let obs = sim.next_observation().unwrap();
    let n = obs.zones.len();
    let err = sim.actuate(vec![None; n - 1]).unwrap_err().to_string();
    assert!(err.contains("5 commands for 6 zones"), "{err}");
    let err = sim
        .actuate(vec![
            Some(ZoneSetpoints {
                heating_c: f64::NAN,
                cooling_c: 25.0
            });
            n
        ])
        .unwrap_err()
        .to_string();
    assert!(err.contains("finite"), "{err}");
    let err = sim
        .actuate(vec![
            Some(ZoneSetpoints {
                heating_c: 26.0,
                cooling_c: 25.0
            });
            n
        ])
        .unwrap_err()
        .to_string();
    assert!(err.contains("above cooling"), "{err}");
    sim.actuate(vec![None; n]).unwrap();
    assert!(sim.next_observation().is_some());
    drop(sim); // dropping mid-run stops the engine and joins its thread
}

#[test]
fn two_simulations_run_side_by_side_and_agree_with_one_alone() {
    let scenario = three_days(Variant::Closed);
    let (spec, _d0) = run_spec(&scenario);
    let (alone, _) = energyplus::run(engine(), spec, hold).unwrap();
    let handles: Vec<_> = (0..2)
        .map(|_| {
            let scenario = scenario.clone();
            std::thread::spawn(move || {
                let (spec, _dir) = run_spec(&scenario);
                energyplus::run(engine(), spec, hold).unwrap().0
            })
        })
        .collect();
    for h in handles {
        let side_by_side = h.join().unwrap();
        assert_eq!(side_by_side.steps, alone.steps);
        // Not bit for bit: EnergyPlus keeps a little process-wide state that concurrent runs
        // share (differences from 1e-8 up to 3.4e-6 relative were seen). Separate processes
        // are bit-exact. A real race would show as a crash or a gross difference.
        let relative = (side_by_side.energy.hvac_j / alone.energy.hvac_j - 1.0).abs();
        assert!(relative < 1e-4, "{side_by_side:?} vs {alone:?}");
    }
}
