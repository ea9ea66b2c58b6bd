//! The MPC's per-step decision time: a six-zone model with coefficients of the size an
//! identification gives, the default configuration (12 steps in blocks 1+2+3+6, at most 3
//! sweeps), and simulated inputs (temperatures swept through and around the band, day and
//! night).

use std::time::{Duration, Instant};

use serde::Serialize;
use vavswarm_proto::paper::f_to_c;
use vavswarm_proto::v1::{ComfortPolicy, SimTime, SiteObservation, ZoneState};

use crate::band::working_hours_ahead;
use crate::controller::{Controller, StepInputs, ZoneDecision};
use crate::mpc::model::{EnergyModel, ZoneModel};
use crate::mpc::{Features, MpcConfig, MpcController, MpcError, ThermalModel};

/// What [`measure`] found.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct MpcDecisionTimings {
    /// Decisions timed.
    pub steps: u64,
    /// Mean time of one decision, µs.
    pub decision_us: f64,
    /// Plans rolled out per decision, on average.
    pub evaluations_per_decision: f64,
    /// Zone-steps the decisions put ON.
    pub on_zone_steps: u64,
}

/// A model of six zones as an identification of the case building gives.
fn model(n: usize) -> ThermalModel {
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
    ThermalModel {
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
    }
}

/// Times `steps` decisions of the default MPC (5-minute steps, from a Monday 00:00).
pub fn measure(steps: u64) -> Result<MpcDecisionTimings, MpcError> {
    let n = 6;
    let mut mpc = MpcController::with_model(MpcConfig::default(), model(n))?;
    let mut total = Duration::ZERO;
    let mut evaluations = 0u64;
    let mut on_zone_steps = 0u64;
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
                temperature_c: f_to_c(66.0 + 10.0 * ((step + 37 * i as u64) as f64 / 97.0).sin()),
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
        on_zone_steps += d
            .iter()
            .filter(|x| **x == ZoneDecision::Policy(ComfortPolicy::On))
            .count() as u64;
    }
    let per_step = steps.max(1) as f64;
    Ok(MpcDecisionTimings {
        steps,
        decision_us: total.as_secs_f64() * 1e6 / per_step,
        evaluations_per_decision: evaluations as f64 / per_step,
        on_zone_steps,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn measures_something() {
        let t = super::measure(50).unwrap();
        assert_eq!(t.steps, 50);
        assert!(t.decision_us > 0.0 && t.evaluations_per_decision >= 1.0);
    }
}
