//! Times the MPC's per-step decision (run it in release mode):
//!
//! `cargo run --release -p vavswarm-agents --example mpc_decision_time`
//!
//! A six-zone model with coefficients of the size an identification gives, the default
//! configuration (12 steps in blocks 1+2+3+6, at most 3 sweeps), and a simulated week of
//! inputs (temperatures swept through and around the band, day and night).

use std::time::Instant;

use vavswarm_agents::band::{f_to_c, working_hours_ahead};
use vavswarm_agents::controller::{Controller, StepInputs};
use vavswarm_agents::mpc::model::{EnergyModel, ZoneModel};
use vavswarm_agents::mpc::{Features, MpcConfig, MpcController, ThermalModel};
use vavswarm_proto::v1::{ComfortPolicy, SimTime, SiteObservation, ZoneState};

fn main() {
    let n = 6;
    let zone = |i: usize| ZoneModel {
        intercept: 0.07,
        zones: (0..n)
            .map(|j| match i.abs_diff(j) {
                0 => 0.947,
                1 => 0.025,
                _ => 0.0,
            })
            .collect(),
        outdoor: 0.028,
        working: 0.125,
        on: 0.0,
        heat: 1.0,
        cool: 1.0,
        heat_cap_f: 1.2,
        cool_cap_f: 1.2,
    };
    let model = ThermalModel {
        features: Features::Thermostat,
        zones: (0..n).map(zone).collect(),
        energy: EnergyModel {
            intercept: 3e5,
            outdoor: 0.0,
            working: 0.0,
            on: vec![1e5; n],
            heat: vec![5e5; n],
            cool: vec![7e5; n],
        },
    };
    let mut mpc = MpcController::with_model(MpcConfig::default(), model).expect("valid model");
    let steps = 7 * 288;
    let mut total = std::time::Duration::ZERO;
    let mut evaluations = 0u64;
    let mut on_decisions = 0usize;
    for step in 0..steps {
        let time = SimTime {
            day_of_week: (step / 288 % 7 + 1) as u32 % 7 + 1,
            hour_of_day: (step % 288) as f64 / 12.0,
            step_hours: 1.0 / 12.0,
            ..Default::default()
        };
        let site = SiteObservation {
            time: Some(time),
            outdoor_drybulb_c: f_to_c(
                50.0 + 15.0 * (step as f64 / 288.0 * std::f64::consts::TAU).sin(),
            ),
            working_hours: working_hours_ahead(&time, 0.0),
            zone_count: n as u32,
            ..Default::default()
        };
        let zones: Vec<ZoneState> = (0..n)
            .map(|i| ZoneState {
                zone: i as u32,
                temperature_c: f_to_c(66.0 + 10.0 * ((step + 37 * i) as f64 / 97.0).sin()),
                policy: ComfortPolicy::Off.into(),
                ..Default::default()
            })
            .collect();
        let start = Instant::now();
        let d = mpc.decide(&StepInputs {
            site: &site,
            zones: &zones,
        });
        total += start.elapsed();
        evaluations += u64::from(mpc.stats().last_evaluations);
        on_decisions += d
            .iter()
            .filter(|x| **x == vavswarm_agents::controller::ZoneDecision::Policy(ComfortPolicy::On))
            .count();
    }
    let per = total.as_secs_f64() / steps as f64;
    println!(
        "{steps} decisions: {:.1} µs each on average ({:.0} plans rolled out per decision, {:.1} s for a 105,120-step year); {on_decisions} zone-steps ON",
        per * 1e6,
        evaluations as f64 / steps as f64,
        per * 105_120.0
    );
}
