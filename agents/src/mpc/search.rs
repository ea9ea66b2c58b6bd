//! The MPC's optimiser: the predicted loss of a plan over the horizon, and a move-blocked
//! search over the joint ON/OFF action.
//!
//! **Cost.** A plan holds one joint action per block of steps. Rolled out through the model
//! from the current temperatures, step k (action a_k) costs, with the DQN reward's own
//! functions and weights:
//!
//! L_E(Ê_k) + Σ_i L_T(T̂_i,k+1, W_k+1) + L_S(a_k−1, a_k),
//!
//! i.e. the energy of the step, the comfort of the step it leads to (in working hours) and
//! the policies it switches, a_−1 being the policies in force now. Humidity is not predicted
//! and left out (L_H = 0 in the plan).
//!
//! **Search (move blocking + coordinate descent).** The horizon is split into blocks (default
//! 1 + 2 + 3 + 6 = 12 steps), each holding one joint action. Starting from the best plan that
//! holds one joint action over the whole horizon (all 2^n tried), each sweep (1) enumerates
//! all 2^n joint actions of the first block, the later blocks fixed, and keeps the best;
//! (2) tries flipping each zone's policy in each later block in turn, keeping a flip when it
//! lowers the cost. Sweeps repeat until one changes nothing (at most `max_sweeps`). With one
//! block the search is exhaustive over plans that hold one action; with more it is a local
//! search in the later blocks, exhaustive in the first. Only the first block's action is applied (receding horizon).

use super::model::{MAX_ZONES, ThermalModel};
use crate::reward::{RewardConfig, energy_loss, smoothness_loss, temperature_loss};

/// What one decision's optimisation sees.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Problem<'a> {
    /// The model rolled out.
    pub model: &'a ThermalModel,
    /// The reward whose loss is minimised.
    pub reward: &'a RewardConfig,
    /// Zone temperatures now, °F.
    pub temperatures_f: &'a [f64],
    /// The joint action in force now (bit i = zone i ON).
    pub previous: usize,
    /// Outdoor dry-bulb forecast for each step of the horizon, °F.
    pub outdoor_f: &'a [f64],
    /// Working hours of each step of the horizon and of the step after it (one more entry
    /// than `outdoor_f`).
    pub working: &'a [bool],
}

/// What the search found.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Plan {
    /// One joint action per block; the first is the one to apply.
    pub actions: Vec<usize>,
    /// Its predicted loss.
    pub cost: f64,
    /// Plans rolled out to find it.
    pub evaluations: u32,
}

fn policies(action: usize, n: usize) -> [bool; MAX_ZONES] {
    let mut p = [false; MAX_ZONES];
    for (i, on) in p.iter_mut().enumerate().take(n) {
        *on = action & (1 << i) != 0;
    }
    p
}

/// The predicted loss of holding `actions[b]` for `blocks[b]` steps, block after block.
pub(crate) fn plan_cost(problem: &Problem, blocks: &[usize], actions: &[usize]) -> f64 {
    let n = problem.temperatures_f.len();
    let mut t = [0.0; MAX_ZONES];
    let mut next = [0.0; MAX_ZONES];
    t[..n].copy_from_slice(problem.temperatures_f);
    let mut before = policies(problem.previous, n);
    let mut cost = 0.0;
    let mut k = 0;
    for (&length, &action) in blocks.iter().zip(actions) {
        let now = policies(action, n);
        cost += smoothness_loss(problem.reward, &before[..n], &now[..n]);
        before = now;
        for _ in 0..length {
            let (outdoor, working) = (problem.outdoor_f[k], problem.working[k]);
            let energy = problem
                .model
                .step(&t[..n], outdoor, working, action, &mut next[..n]);
            cost += energy_loss(problem.reward, energy);
            let working_after = problem.working[k + 1];
            cost += next[..n]
                .iter()
                .map(|x| temperature_loss(problem.reward, working_after, *x))
                .sum::<f64>();
            t = next;
            k += 1;
        }
    }
    cost
}

/// The move-blocked search of the module doc. `blocks` must sum to the forecast's length.
pub(crate) fn search(problem: &Problem, blocks: &[usize], max_sweeps: u32) -> Plan {
    let n = problem.temperatures_f.len();
    // Ties keep what is held: only a real improvement moves the plan.
    let better = |c: f64, best: f64| c < best - 1e-9 * (1.0 + best.abs());
    // Start from the best plan that holds one action over the whole horizon (all 2^n of
    // them, "hold the current policies" first). Started from holding alone, the sweeps move
    // a switch one block earlier each, and a switch worth making now never reached the
    // first block within max_sweeps: the MPC kept every zone ON through summer weekends.
    let mut actions = vec![problem.previous; blocks.len()];
    let mut cost = plan_cost(problem, blocks, &actions);
    let mut evaluations = 1;
    for a in (0..1usize << n).filter(|a| *a != problem.previous) {
        let held = vec![a; blocks.len()];
        let c = plan_cost(problem, blocks, &held);
        evaluations += 1;
        if better(c, cost) {
            (cost, actions) = (c, held);
        }
    }
    for _ in 0..max_sweeps {
        let mut changed = false;
        let held = actions[0];
        for a in (0..1usize << n).filter(|a| *a != held) {
            let mut trial = actions.clone();
            trial[0] = a;
            let c = plan_cost(problem, blocks, &trial);
            evaluations += 1;
            if better(c, cost) {
                (cost, actions[0], changed) = (c, a, true);
            }
        }
        for b in 1..blocks.len() {
            for i in 0..n {
                actions[b] ^= 1 << i;
                let c = plan_cost(problem, blocks, &actions);
                evaluations += 1;
                if better(c, cost) {
                    (cost, changed) = (c, true);
                } else {
                    actions[b] ^= 1 << i;
                }
            }
        }
        if !changed {
            break;
        }
    }
    Plan {
        actions,
        cost,
        evaluations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpc::model::{EnergyModel, Features, ZoneModel};

    /// Two uncoupled zones drifting 0.5 °F per step towards `drift` °F (+: warmer); ON holds
    /// them in the band (h = k = 1) at `on_j` each plus `per_f_j` per °F of work.
    fn two_zones(on_j: f64, per_f_j: f64) -> ThermalModel {
        let zone = |i: usize, drift: f64| ZoneModel {
            intercept: drift,
            zones: (0..2).map(|j| if i == j { 1.0 } else { 0.0 }).collect(),
            outdoor: 0.0,
            working: 0.0,
            on: 0.0,
            heat: 1.0,
            cool: 1.0,
            heat_cap_f: 1e3,
            cool_cap_f: 1e3,
        };
        ThermalModel {
            features: Features::Thermostat,
            zones: vec![zone(0, -0.5), zone(1, 0.5)],
            energy: EnergyModel {
                intercept: 0.0,
                outdoor: 0.0,
                working: 0.0,
                on: vec![on_j; 2],
                heat: vec![per_f_j; 2],
                cool: vec![per_f_j; 2],
            },
        }
    }

    /// One zone of [`two_zones`] that does not drift, ON costing `on_j` a step.
    fn one_zone(on_j: f64) -> ThermalModel {
        let mut model = two_zones(on_j, 0.0);
        model.zones.truncate(1);
        model.zones[0].zones.truncate(1);
        model.zones[0].intercept = 0.0;
        for v in [
            &mut model.energy.on,
            &mut model.energy.heat,
            &mut model.energy.cool,
        ] {
            v.truncate(1);
        }
        model
    }

    /// The best per-step plan by brute force over all (2^n)^H sequences.
    fn brute_force(problem: &Problem, horizon: usize) -> (Vec<usize>, f64) {
        let n = problem.temperatures_f.len();
        let per_step = 1usize << n;
        let ones = vec![1; horizon];
        let mut best = (vec![], f64::INFINITY);
        for code in 0..per_step.pow(horizon as u32) {
            let plan: Vec<usize> = (0..horizon)
                .map(|k| (code / per_step.pow(k as u32)) % per_step)
                .collect();
            let c = plan_cost(problem, &ones, &plan);
            if c < best.1 - 1e-12 {
                best = (plan, c);
            }
        }
        best
    }

    #[test]
    fn the_search_finds_the_brute_force_optimum() {
        let reward = RewardConfig::default();
        let model = two_zones(
            0.1 * reward.energy_reference_j,
            0.2 * reward.energy_reference_j,
        );
        let horizon = 6;
        let outdoor = vec![50.0; horizon];
        // Work begins at step 3: zone 0 (drifting cold, at 72 °F) can coast for a while,
        // zone 1 (drifting warm, at 73.5 °F) has to be held from about then.
        let working: Vec<bool> = (0..=horizon).map(|k| k >= 3).collect();
        let problem = Problem {
            model: &model,
            reward: &reward,
            temperatures_f: &[72.0, 73.5],
            previous: 0,
            outdoor_f: &outdoor,
            working: &working,
        };
        let (best, best_cost) = brute_force(&problem, horizon);
        assert!(
            best.windows(2).any(|w| w[0] != w[1]),
            "the optimum switches: {best:?}"
        );
        let found = search(&problem, &[1; 6], 10);
        assert!(
            (found.cost - best_cost).abs() < 1e-9,
            "{found:?} vs {best:?} ({best_cost})"
        );
        assert_eq!(found.actions[0], best[0]);

        // One block: exhaustive over plans holding one action, checked against them all.
        let held = search(&problem, &[horizon], 10);
        let best_held = (0..4)
            .map(|a| plan_cost(&problem, &[horizon], &[a]))
            .fold(f64::INFINITY, f64::min);
        assert!((held.cost - best_held).abs() < 1e-12);
        assert!(held.cost >= best_cost - 1e-12);
    }

    #[test]
    fn a_held_optimum_is_found_with_one_block() {
        // Both zones well inside the band in working hours and ON cheap: holding the current
        // ON is the brute-force optimum, and the one-block search finds it.
        let reward = RewardConfig::default();
        let model = two_zones(
            0.05 * reward.energy_reference_j,
            0.5 * reward.energy_reference_j,
        );
        let horizon = 6;
        let outdoor = vec![50.0; horizon];
        let working = vec![true; horizon + 1];
        let problem = Problem {
            model: &model,
            reward: &reward,
            temperatures_f: &[72.5, 72.5],
            previous: 0b11,
            outdoor_f: &outdoor,
            working: &working,
        };
        let (best, best_cost) = brute_force(&problem, horizon);
        assert_eq!(best, vec![0b11; horizon], "holding ON is optimal");
        let found = search(&problem, &[horizon], 5);
        assert_eq!(found.actions, vec![0b11]);
        assert!((found.cost - best_cost).abs() < 1e-12);
    }

    #[test]
    fn a_switch_worth_making_now_is_made_now() {
        // One zone ON, nobody at work, ON costing 0.4 of loss a step: switching OFF now
        // (η_S = 1) beats every later switch. The default blocks and sweeps must find it; a
        // search from "hold" alone moved the switch one block earlier a sweep and applied ON.
        let reward = RewardConfig::default();
        let model = one_zone(0.08 * reward.energy_reference_j);
        let (outdoor, working) = (vec![50.0; 12], vec![false; 13]);
        let problem = Problem {
            model: &model,
            reward: &reward,
            temperatures_f: &[72.5],
            previous: 1,
            outdoor_f: &outdoor,
            working: &working,
        };
        let (best, best_cost) = brute_force(&problem, 12);
        assert_eq!(best, vec![0; 12]);
        let found = search(&problem, &[1, 2, 3, 6], 3);
        assert_eq!(found.actions, vec![0; 4], "{found:?}");
        assert!((found.cost - best_cost).abs() < 1e-9);
    }

    #[test]
    fn switching_cost_makes_holding_optimal() {
        // One zone in the band, nobody at work, ON costing a little: OFF saves 6 × 0.05 of
        // loss in energy, less than η_S = 1 for the switch, so the zone is held ON; with no
        // switching cost it is switched off.
        let reward = RewardConfig::default();
        let model = one_zone(0.01 * reward.energy_reference_j);
        let outdoor = vec![50.0; 6];
        let working = vec![false; 7];
        let problem = Problem {
            model: &model,
            reward: &reward,
            temperatures_f: &[72.5],
            previous: 1,
            outdoor_f: &outdoor,
            working: &working,
        };
        assert_eq!(search(&problem, &[1, 2, 3], 5).actions[0], 1, "held ON");
        let free_switching = RewardConfig {
            eta_s: 0.0,
            ..reward.clone()
        };
        let problem = Problem {
            reward: &free_switching,
            ..problem
        };
        assert_eq!(
            search(&problem, &[1, 2, 3], 5).actions[0],
            0,
            "switched OFF"
        );
    }
}
