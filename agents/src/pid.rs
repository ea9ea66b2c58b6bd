//! [`PidController`]: the paper's PID row. One PID loop per zone on the zone temperature
//! against the comfort band, in working hours and a pre-conditioning lead before them; every
//! other hour the zone is left to the safe band (comfort policy OFF).
//!
//! **Output: time-proportioned comfort policy.** Each loop runs once per PWM window of
//! `window_steps` steps and outputs a duty u ∈ [0, 1]; the zone is ON for the first
//! round(u·window_steps) steps of the window and OFF for the rest. Why a policy and not set
//! points: the DQN and the MPC act through the same ON/OFF policy, so the PID row is compared
//! in the same action space (and its signal changes count the same way), and under ON the
//! zone's own thermostat already holds 71–74 °F: a PID writing set points inside the band
//! would only move a thermostat inside a thermostat. What the PID adds is *when not to run
//! ON*: a zone floating inside the band is let off, and ON is given back as the zone drifts
//! towards the band's nearer edge.
//!
//! **The loop.** The measurement is the comfort margin m(T) = min(T − T_min, T_max − T), °F
//! inside the band's nearer edge (negative outside), so one loop serves a zone drifting cold
//! (heating edge) and one drifting warm (cooling edge). The set point is m* = `margin_f`
//! (0.25 °F inside). Error e = m* − m (positive: not far enough inside, more ON);
//!
//! u = clamp(kp·e + I − kd·dm/dt, 0, 1),  I ← I + ki·e·Δt,
//!
//! - **Derivative on the measurement** (dm/dt, not de/dt): a change of the set point moves
//!   P and I only, so it gives no derivative kick.
//! - **Anti-windup by clamping** (conditional integration): while the output is saturated
//!   and the error pushes it further out, I is frozen. Without it a zone that cannot be held
//!   (a cold snap beyond the VAV's capacity) winds I up and overshoots for hours after.
//! - Each active period starts with I = `initial_duty` (default 1: fully ON, so the zone's
//!   thermostat does the morning recovery) and backs off as the zone shows margin. This
//!   assumes ON pulls the zone towards the band from either side, as the zone's thermostat
//!   does; a heater-only plant must stay below the band middle for the loop's sign to hold.
//!
//! **Tuning.** The plant assumed is first order, T' = (T_out − T)/τ + K·u, with τ ≈ 3–5 h
//! (a light office zone drifting with the HVAC off) and K ≈ 8–20 °F/h (VAV capacity), sampled
//! every window (Δt = 15 min). SIMC (Skogestad) for a lag-dominant first-order plant with
//! effective delay θ ≈ Δt gives kp = 1/(K·2θ) ≈ 0.17 /°F and Ti = min(τ, 8θ) = 2 h as a
//! start; a grid over kp ∈ 0.2–0.8, ki ∈ 0.1–0.8, kd ∈ 0–0.05 on four such plants (τ 3–5 h,
//! K 8–20 °F/h, T_out 30–55 °F, from 62–68 °F) gave the fastest settling into the band without
//! a limit cycle at kp = 0.2 /°F, ki = 0.4 /(°F·h) (Ti = 0.5 h): in the band within about 2 h
//! from 62 °F, overshoot under 0.5 °F. The derivative gain is kept small, kd = 0.005 h/°F:
//! the sampled derivative limit-cycles once kd·K/Δt approaches 1 (kd = 0.02 did with K = 20),
//! and a first-order lag gains little from it. The tests below run the same plant.
//!
//! A step whose zone count is wrong repeats the last decision; a zone whose reading is not a
//! number at a window start is run ON for that window (the zone's thermostat needs no
//! reading of ours to hold the band). Both are counted.

use serde::{Deserialize, Serialize};
use vavswarm_proto::paper::{DEFAULT_ZONES, c_to_f};
use vavswarm_proto::v1::ComfortPolicy;

use crate::band::working_hours_ahead;
use crate::controller::{Controller, StepInputs, ZoneDecision};

/// Proportional gain, duty per °F.
pub(crate) const DEFAULT_KP: f64 = 0.2;
/// Integral gain, duty per °F·h.
pub(crate) const DEFAULT_KI: f64 = 0.4;
/// Derivative gain (on the measurement), duty·h per °F.
pub(crate) const DEFAULT_KD: f64 = 0.005;
/// The target: this far inside the comfort band's nearer edge, °F.
pub(crate) const DEFAULT_MARGIN_F: f64 = 0.25;
/// Steps per PWM window (3 × 5 min = 15 min).
pub(crate) const DEFAULT_WINDOW_STEPS: u32 = 3;
/// Pre-conditioning: the loops start this long before working hours, min.
pub(crate) const DEFAULT_LEAD_MINUTES: f64 = 60.0;
/// The integral (duty) each active period starts from.
pub(crate) const DEFAULT_INITIAL_DUTY: f64 = 1.0;
/// Step length used when the site's calendar does not carry one, h.
pub(crate) const DEFAULT_STEP_HOURS: f64 = 5.0 / 60.0;

/// The PID controller's configuration (a section of the swarm file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidConfig {
    /// Zones controlled.
    pub zones: usize,
    /// Proportional gain, duty per °F.
    pub kp: f64,
    /// Integral gain, duty per °F·h.
    pub ki: f64,
    /// Derivative gain on the measurement, duty·h per °F.
    pub kd: f64,
    /// Anti-windup by clamping (conditional integration); off only to show why it is there.
    pub anti_windup: bool,
    /// The set point: this far inside the band's nearer edge, °F.
    pub margin_f: f64,
    /// Lower edge of the comfort band, °F.
    pub t_min_f: f64,
    /// Upper edge of the comfort band, °F.
    pub t_max_f: f64,
    /// Steps per PWM window (the loop's sampling period).
    pub window_steps: u32,
    /// Pre-conditioning lead before working hours, min (0: working hours only).
    pub lead_minutes: f64,
    /// The integral each active period starts from, duty in [0, 1].
    pub initial_duty: f64,
    /// Step length when the site's calendar has none, h.
    pub step_hours: f64,
}

impl Default for PidConfig {
    fn default() -> Self {
        PidConfig {
            zones: DEFAULT_ZONES,
            kp: DEFAULT_KP,
            ki: DEFAULT_KI,
            kd: DEFAULT_KD,
            anti_windup: true,
            margin_f: DEFAULT_MARGIN_F,
            t_min_f: vavswarm_proto::paper::COMFORT_BAND_F.0,
            t_max_f: vavswarm_proto::paper::COMFORT_BAND_F.1,
            window_steps: DEFAULT_WINDOW_STEPS,
            lead_minutes: DEFAULT_LEAD_MINUTES,
            initial_duty: DEFAULT_INITIAL_DUTY,
            step_hours: DEFAULT_STEP_HOURS,
        }
    }
}

impl PidConfig {
    /// Checks the values; the error names the bad field.
    pub fn validate(&self) -> Result<(), String> {
        let finite_non_negative = [
            ("kp", self.kp),
            ("ki", self.ki),
            ("kd", self.kd),
            ("lead_minutes", self.lead_minutes),
        ];
        for (name, value) in finite_non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(format!("{name} must be finite and ≥ 0, not {value}"));
            }
        }
        if self.zones == 0 {
            return Err("zones must be > 0".into());
        }
        if self.window_steps == 0 {
            return Err("window_steps must be > 0".into());
        }
        if !(self.t_min_f.is_finite() && self.t_max_f.is_finite() && self.t_min_f < self.t_max_f) {
            return Err("t_min_f and t_max_f must be finite with t_min_f < t_max_f".into());
        }
        let half_band = 0.5 * (self.t_max_f - self.t_min_f);
        if !(self.margin_f.is_finite() && self.margin_f.abs() < half_band) {
            return Err(format!(
                "margin_f must be finite and within ±{half_band} °F"
            ));
        }
        if !(0.0..=1.0).contains(&self.initial_duty) {
            return Err("initial_duty must be in [0, 1]".into());
        }
        if !(self.step_hours.is_finite() && self.step_hours > 0.0) {
            return Err("step_hours must be finite and > 0".into());
        }
        Ok(())
    }
}

/// The comfort margin of a zone at `t_f`: °F inside the nearer edge of [`t_min_f`,
/// `t_max_f`], negative outside.
pub(crate) fn comfort_margin_f(t_f: f64, t_min_f: f64, t_max_f: f64) -> f64 {
    (t_f - t_min_f).min(t_max_f - t_f)
}

/// One PID loop with output in [0, 1], derivative on the measurement and optional clamping
/// anti-windup (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PidLoop {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain, per hour.
    pub ki: f64,
    /// Derivative gain, hours.
    pub kd: f64,
    /// Clamping anti-windup on.
    pub anti_windup: bool,
    integral: f64,
    last_measurement: Option<f64>,
}

impl PidLoop {
    /// A loop with the gains of `config`, its integral at `initial_duty`.
    pub(crate) fn new(config: &PidConfig) -> Self {
        PidLoop {
            kp: config.kp,
            ki: config.ki,
            kd: config.kd,
            anti_windup: config.anti_windup,
            integral: config.initial_duty,
            last_measurement: None,
        }
    }

    /// Starts afresh: the integral at `integral`, no previous measurement (no derivative on
    /// the first update).
    pub(crate) fn reset(&mut self, integral: f64) {
        self.integral = integral;
        self.last_measurement = None;
    }

    /// The integral term now.
    #[cfg(test)]
    pub(crate) fn integral(&self) -> f64 {
        self.integral
    }

    /// One update `dt_h` hours after the previous one: the output in [0, 1].
    pub(crate) fn update(&mut self, setpoint: f64, measurement: f64, dt_h: f64) -> f64 {
        let error = setpoint - measurement;
        // On the measurement, so a set-point change reaches P and I only.
        let slope = match self.last_measurement {
            Some(previous) if dt_h > 0.0 => (measurement - previous) / dt_h,
            _ => 0.0,
        };
        self.last_measurement = Some(measurement);
        let p = self.kp * error;
        let d = -self.kd * slope;
        let integral = self.integral + self.ki * error * dt_h;
        let unclamped = p + integral + d;
        let winding = (unclamped > 1.0 && error > 0.0) || (unclamped < 0.0 && error < 0.0);
        if !(self.anti_windup && winding) {
            self.integral = integral;
        }
        (p + self.integral + d).clamp(0.0, 1.0)
    }
}

/// Counters, for logs and the recorder.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct PidStats {
    /// Steps decided.
    pub steps: u64,
    /// Steps whose zone count was wrong (the last decision repeated).
    pub bad_steps: u64,
    /// Zone readings that were not a number at a window start (that zone ON for the window).
    pub bad_readings: u64,
    /// PWM windows begun, summed over zones.
    pub windows: u64,
    /// Of those, windows at full duty.
    pub saturated_windows: u64,
}

/// The PID controller.
#[derive(Debug, Clone)]
pub struct PidController {
    config: PidConfig,
    loops: Vec<PidLoop>,
    /// ON steps of the current window, per zone.
    on_steps: Vec<u32>,
    /// Step within the current window.
    phase: u32,
    last_decision: Option<Vec<ZoneDecision>>,
    stats: PidStats,
}

impl PidController {
    /// A controller, if `config` is valid.
    pub fn new(config: PidConfig) -> Result<Self, String> {
        config.validate()?;
        Ok(PidController {
            loops: vec![PidLoop::new(&config); config.zones],
            on_steps: vec![0; config.zones],
            phase: 0,
            last_decision: None,
            stats: PidStats::default(),
            config,
        })
    }

    /// Its configuration.
    pub fn config(&self) -> &PidConfig {
        &self.config
    }

    /// Counters.
    pub fn stats(&self) -> PidStats {
        self.stats
    }

    /// Forgets the loops' state and the window: the next active step starts afresh.
    fn rest(&mut self) {
        for l in &mut self.loops {
            l.reset(self.config.initial_duty);
        }
        self.phase = 0;
    }

    /// Starts a window: one loop update per zone.
    fn start_window(&mut self, inputs: &StepInputs, step_hours: f64) {
        let c = &self.config;
        let window_h = f64::from(c.window_steps) * step_hours;
        for (i, zone) in inputs.zones.iter().enumerate() {
            let t_f = c_to_f(zone.temperature_c);
            let duty = if t_f.is_finite() {
                let margin = comfort_margin_f(t_f, c.t_min_f, c.t_max_f);
                self.loops[i].update(c.margin_f, margin, window_h)
            } else {
                self.stats.bad_readings += 1;
                1.0
            };
            self.stats.windows += 1;
            if duty >= 1.0 {
                self.stats.saturated_windows += 1;
            }
            self.on_steps[i] = (duty * f64::from(c.window_steps)).round() as u32;
        }
    }
}

impl Controller for PidController {
    fn name(&self) -> &str {
        "pid"
    }

    fn report(&self) -> serde_json::Value {
        serde_json::json!({ "config": self.config, "stats": self.stats })
    }

    fn start_episode(&mut self, _episode: u32) {
        self.rest();
        self.last_decision = None;
    }

    fn decide(&mut self, inputs: &StepInputs) -> Vec<ZoneDecision> {
        self.stats.steps += 1;
        let n = inputs.zones.len();
        if n != self.config.zones {
            self.stats.bad_steps += 1;
            return match &self.last_decision {
                Some(last) if last.len() == n => last.clone(),
                _ => vec![ZoneDecision::Policy(ComfortPolicy::Off); n],
            };
        }
        let time = inputs.site.time.unwrap_or_default();
        let step_hours = if time.step_hours.is_finite() && time.step_hours > 0.0 {
            time.step_hours
        } else {
            self.config.step_hours
        };
        let lead_h = self.config.lead_minutes / 60.0;
        let active =
            inputs.site.working_hours || (lead_h > 0.0 && working_hours_ahead(&time, lead_h));
        let decisions = if active {
            if self.phase == 0 {
                self.start_window(inputs, step_hours);
            }
            let phase = self.phase;
            self.phase = (self.phase + 1) % self.config.window_steps;
            self.on_steps
                .iter()
                .map(|on| {
                    let policy = if phase < *on {
                        ComfortPolicy::On
                    } else {
                        ComfortPolicy::Off
                    };
                    ZoneDecision::Policy(policy)
                })
                .collect()
        } else {
            self.rest();
            vec![ZoneDecision::Policy(ComfortPolicy::Off); n]
        };
        self.last_decision = Some(decisions.clone());
        decisions
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vavswarm_proto::paper::f_to_c;
    use vavswarm_proto::v1::{SimTime, SiteObservation, ZoneState};

    const STEP_H: f64 = 5.0 / 60.0;

    /// The first-order plant of the tuning: one Euler step of T' = (T_out − T)/τ + K·u.
    fn plant_step(t_f: f64, t_out_f: f64, tau_h: f64, k_f_per_h: f64, u: f64) -> f64 {
        t_f + STEP_H * ((t_out_f - t_f) / tau_h + k_f_per_h * u)
    }

    /// The loop alone (continuous duty) on a first-order plant, sampled every window; the
    /// temperature after every step.
    fn run_loop(
        pid: &mut PidLoop,
        t0_f: f64,
        hours: f64,
        t_out: impl Fn(f64) -> f64,
        setpoint: impl Fn(f64) -> f64,
    ) -> Vec<f64> {
        let c = PidConfig::default();
        let window = c.window_steps as usize;
        let (tau, k) = (4.0, 12.0);
        let mut t = t0_f;
        let mut u = 0.0;
        let mut out = Vec::new();
        for s in 0..(hours / STEP_H).round() as usize {
            let now_h = s as f64 * STEP_H;
            if s % window == 0 {
                let m = comfort_margin_f(t, c.t_min_f, c.t_max_f);
                u = pid.update(setpoint(now_h), m, window as f64 * STEP_H);
            }
            t = plant_step(t, t_out(now_h), tau, k, u);
            out.push(t);
        }
        out
    }

    fn fresh_loop(config: &PidConfig) -> PidLoop {
        let mut l = PidLoop::new(config);
        l.reset(0.0);
        l
    }

    #[test]
    fn the_loop_settles_into_the_band_without_sustained_oscillation() {
        let c = PidConfig::default();
        let mut pid = fresh_loop(&c);
        // From 65 °F on a 45 °F day (τ = 4 h, K = 12 °F/h): duty ≈ 0.55 holds 71.25 °F.
        let t = run_loop(&mut pid, 65.0, 10.0, |_| 45.0, |_| c.margin_f);
        let settled_from = (3.0 / STEP_H) as usize;
        assert!(
            t[settled_from..].iter().all(|x| (71.0..=74.0).contains(x)),
            "in the band from 3 h on"
        );
        assert!(t.iter().all(|x| *x < 72.0), "overshoot under 0.75 °F");
        let last_4h = &t[t.len() - (4.0 / STEP_H) as usize..];
        let (lo, hi) = last_4h
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), x| (lo.min(*x), hi.max(*x)));
        assert!(hi - lo < 0.05, "no sustained oscillation: {lo}..{hi}");
        assert!((t[t.len() - 1] - 71.25).abs() < 0.02, "on target");
    }

    #[test]
    fn anti_windup_limits_the_overshoot_after_saturation() {
        // 6 h of a 10 °F cold snap the plant cannot hold (it needs duty 1.27), then 50 °F.
        let overshoot = |anti_windup: bool| {
            let c = PidConfig {
                anti_windup,
                ..PidConfig::default()
            };
            let mut pid = fresh_loop(&c);
            let t_out = |h: f64| if h < 6.0 { 10.0 } else { 50.0 };
            let t = run_loop(&mut pid, 71.25, 14.0, t_out, |_| c.margin_f);
            let after = &t[(6.0 / STEP_H) as usize..];
            after.iter().fold(f64::MIN, |a, x| a.max(*x)) - 71.25
        };
        let clamped = overshoot(true);
        let wound = overshoot(false);
        assert!(clamped < 0.75, "clamped overshoot {clamped} °F");
        assert!(wound > 5.0, "without anti-windup {wound} °F");
    }

    #[test]
    fn a_set_point_change_gives_no_derivative_kick() {
        let c = PidConfig {
            kd: 0.1,
            ..PidConfig::default()
        };
        let mut pid = PidLoop::new(&c);
        pid.reset(0.2);
        let dt = 0.25;
        let u0 = pid.update(0.25, 0.25, dt);
        // Same measurement, set point 1 °F further inside: P and I move, D does not (on the
        // error it would add kd·1/Δt = 0.4).
        let u1 = pid.update(1.25, 0.25, dt);
        let expected = (c.kp + c.ki * dt) * 1.0;
        assert!(
            (u1 - u0 - expected).abs() < 1e-12,
            "jump {} vs {expected}",
            u1 - u0
        );
        // A change of the measurement does reach D: 0.1 °F down in Δt adds kd·0.1/Δt.
        let u2 = pid.update(1.25, 0.15, dt);
        let expected = c.kp * 1.1 + pid.integral() + c.kd * 0.1 / dt;
        assert!((u2 - expected).abs() < 1e-12, "{u2} vs {expected}");
    }

    /// A zone as the plant runs it: it drifts first order; under ON its thermostat (capacity
    /// `k` °F/h) pulls it back into 71–74 °F.
    fn zone_step(t_f: f64, t_out_f: f64, on: bool) -> f64 {
        let (tau, k) = (4.0, 20.0);
        let free = plant_step(t_f, t_out_f, tau, 0.0, 0.0);
        if !on {
            free
        } else if free < 71.0 {
            (free + k * STEP_H).min(71.0)
        } else if free > 74.0 {
            (free - k * STEP_H).max(74.0)
        } else {
            free
        }
    }

    fn monday(hour: f64) -> SimTime {
        SimTime {
            day_of_week: 2,
            hour_of_day: hour,
            step_hours: STEP_H,
            ..Default::default()
        }
    }

    #[test]
    fn the_controller_preconditions_holds_the_band_and_lets_a_floating_zone_off() {
        let mut c = PidController::new(PidConfig {
            zones: 2,
            ..PidConfig::default()
        })
        .unwrap();
        // Zone 0 drifts towards a 45 °F outdoors; zone 1 floats at 72.5 °F (inside).
        let drive = [45.0, 72.5];
        let mut t = [66.0, 72.5];
        let mut on_steps = [0u32; 2];
        let mut switches = 0;
        let mut last = [false; 2];
        for s in 0..(13.0 / STEP_H) as usize {
            let hour = 6.0 + s as f64 * STEP_H;
            let time = monday(hour);
            let site = SiteObservation {
                time: Some(time),
                working_hours: working_hours_ahead(&time, 0.0),
                ..Default::default()
            };
            let zones: Vec<ZoneState> = (0..2)
                .map(|i| ZoneState {
                    zone: i as u32,
                    temperature_c: f_to_c(t[i]),
                    ..Default::default()
                })
                .collect();
            let d = c.decide(&StepInputs {
                site: &site,
                zones: &zones,
            });
            assert_eq!(d.len(), 2);
            let on: Vec<bool> = d
                .iter()
                .map(|x| *x == ZoneDecision::Policy(ComfortPolicy::On))
                .collect();
            if !(7.0 - 1e-9..17.0 - 1e-9).contains(&hour) {
                assert_eq!(on, [false, false], "OFF outside working hours and lead");
            }
            if site.working_hours {
                assert!(t[0] >= 70.9, "zone 0 at {:.2} °F at {hour:.2} h", t[0]);
            }
            for i in 0..2 {
                on_steps[i] += u32::from(on[i]);
                switches += u32::from(on[i] != last[i]);
                last[i] = on[i];
                t[i] = zone_step(t[i], drive[i], on[i]);
            }
        }
        // Zone 0 needs ON throughout the 10 h (120 steps) from 07:00; zone 1 is let off once
        // the integral has backed off from its initial full duty (about half an hour).
        assert!(on_steps[0] >= 115, "zone 0 ON {} steps", on_steps[0]);
        assert!(on_steps[1] <= 12, "zone 1 ON {} steps", on_steps[1]);
        assert!(switches <= 12, "{switches} switches");
        assert_eq!(c.stats().bad_readings, 0);
    }

    #[test]
    fn bad_inputs_do_not_panic_and_are_counted() {
        let mut c = PidController::new(PidConfig::default()).unwrap();
        let site = SiteObservation {
            time: Some(monday(10.0)),
            working_hours: true,
            ..Default::default()
        };
        let mut zones: Vec<ZoneState> = (0..6)
            .map(|i| ZoneState {
                zone: i,
                temperature_c: f_to_c(75.0),
                ..Default::default()
            })
            .collect();
        zones[3].temperature_c = f64::NAN;
        let d = c.decide(&StepInputs {
            site: &site,
            zones: &zones,
        });
        assert_eq!(d[3], ZoneDecision::Policy(ComfortPolicy::On));
        assert_eq!(c.stats().bad_readings, 1);
        let d2 = c.decide(&StepInputs {
            site: &site,
            zones: &zones[..4],
        });
        assert_eq!(d2, vec![ZoneDecision::Policy(ComfortPolicy::Off); 4]);
        assert_eq!(c.stats().bad_steps, 1);
        assert!(PidController::new(PidConfig::default()).is_ok());
        let err = PidController::new(PidConfig {
            ki: -1.0,
            ..PidConfig::default()
        })
        .unwrap_err();
        assert!(err.contains("ki"), "{err}");
        assert!(serde_json::from_str::<PidConfig>(r#"{"kp": 0.3, "lead_minutes": 30}"#).is_ok());
        assert!(serde_json::from_str::<PidConfig>(r#"{"k_p": 0.3}"#).is_err());
    }
}
