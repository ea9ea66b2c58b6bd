//! The MPC's multi-zone thermal model, identified by ridge least squares from the
//! transitions that crossed the bus, and the small solver it is fitted with.
//!
//! Units: temperatures in °F (the bands are °F), energy in J. For zone i, with T all zones'
//! temperatures at the start of a step, O the outdoor dry-bulb, W working hours, a_i the
//! comfort policy (1 = ON) in force during the step:
//!
//! - free response: F_i = c_i + Σ_j A_ij·T_j + b_i·O + w_i·W (what the zone does OFF);
//! - the thermostat's work under ON: the gap below the ON band g_i = min((71 − F_i)⁺, Ḡ_i)
//!   and the excess above it x_i = min((F_i − 74)⁺, X̄_i), each capped at what the VAV can
//!   do in one step (Ḡ, X̄ in °F per step: a zone recovering from a night OFF needs several);
//! - next temperature: T_i' = F_i + a_i·(p_i + h_i·g_i − k_i·x_i), so h = k = 1 when the
//!   thermostat closes the (capped) gap within the step;
//! - step energy: E = e_0 + e_O·O + e_W·W + Σ_i a_i·(q_i + r_i·g_i + s_i·x_i).
//!
//! Two feature sets fill it ([`Features`]): `Thermostat` fits F on the samples where zone i
//! was OFF, then (p, h, k) on its ON samples against the fitted F, the caps (Ḡ, X̄) by a
//! grid search around that least-squares fit (the best of [`CAP_GRID_F`] each), then the
//! energy with the capped terms; `Linear` fits T_i' linear in [T, O, W, a_i] on all samples (h = k = 0) and
//! the energy linear in [O, W, a] (r = s = 0). On a zone that behaves like the plant's (ON =
//! a thermostat holding 71–74 °F) `Thermostat` fits much better; the tests measure it.
//! Humidity is not modelled.

use serde::{Deserialize, Serialize};

use super::MpcError;
use vavswarm_proto::paper::COMFORT_BAND_F;

/// Most zones a model covers (joint actions are bit masks).
pub(crate) const MAX_ZONES: usize = 16;
/// The caps the identification tries, °F per step (the last one: no cap to speak of).
pub(crate) const CAP_GRID_F: [f64; 10] = [0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 1e3];

/// Which features the identification uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Features {
    /// Free response fitted on OFF samples, hinge terms of the ON set points on ON samples.
    #[default]
    Thermostat,
    /// Everything linear in the policy (the plain ARX model).
    Linear,
}

/// How the step-energy model's zone terms (q, r, s) are fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EnergyTerms {
    /// One value of each shared by every zone (fitted on the sums over zones): the one
    /// building meter cannot tell apart zones that switch together. Per-zone values fitted
    /// on a closed-loop year came out negative for two of the six zones, and the year
    /// controlled with them saved less energy than with shared ones (docs/experiments/mpc.md).
    #[default]
    Shared,
    /// Each zone its own (identifiable only while the zones switch independently).
    PerZone,
}

/// One zone's temperature model (see the module doc for the symbols).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZoneModel {
    /// c_i, °F.
    pub intercept: f64,
    /// A_ij, one per zone.
    pub zones: Vec<f64>,
    /// b_i, per °F outdoors.
    pub outdoor: f64,
    /// w_i, °F in working hours.
    pub working: f64,
    /// p_i, °F under ON.
    pub on: f64,
    /// h_i, share of the gap below 71 °F that ON closes.
    pub heat: f64,
    /// k_i, share of the excess above 74 °F that ON removes.
    pub cool: f64,
    /// Ḡ_i, most of the gap below 71 °F ON closes in a step, °F.
    pub heat_cap_f: f64,
    /// X̄_i, most of the excess above 74 °F ON removes in a step, °F.
    pub cool_cap_f: f64,
}

/// The step-energy model (see the module doc for the symbols).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnergyModel {
    /// e_0, J.
    pub intercept: f64,
    /// e_O, J per °F outdoors.
    pub outdoor: f64,
    /// e_W, J in working hours.
    pub working: f64,
    /// q_i, J per zone ON.
    pub on: Vec<f64>,
    /// r_i, J per °F of (capped) gap below 71 °F, zone ON.
    pub heat: Vec<f64>,
    /// s_i, J per °F of (capped) excess above 74 °F, zone ON.
    pub cool: Vec<f64>,
}

/// The identified model of every zone and of the step's HVAC energy. Serialisable (JSON) so
/// a model identified in one run can be loaded for another.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThermalModel {
    /// How it was fitted.
    pub features: Features,
    /// One per zone, in zone order.
    pub zones: Vec<ZoneModel>,
    /// The step energy.
    pub energy: EnergyModel,
}

/// One observed step: the state at its start, what was in force during it, where it led.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Zone temperatures at the start of the step, °F.
    pub temperatures_f: Vec<f64>,
    /// Outdoor dry-bulb during the step, °F.
    pub outdoor_f: f64,
    /// Working hours during the step.
    pub working: bool,
    /// Comfort policies in force during the step, bit i = zone i ON.
    pub action: usize,
    /// Zone temperatures at the end of the step, °F.
    pub next_temperatures_f: Vec<f64>,
    /// HVAC electricity of the step, J.
    pub energy_j: f64,
}

/// How far below 71 °F and above 74 °F a free response is (both ≥ 0), capped.
fn hinges(free_f: f64, heat_cap_f: f64, cool_cap_f: f64) -> (f64, f64) {
    (
        (COMFORT_BAND_F.0 - free_f).clamp(0.0, heat_cap_f),
        (free_f - COMFORT_BAND_F.1).clamp(0.0, cool_cap_f),
    )
}

fn on(action: usize, zone: usize) -> bool {
    action & (1 << zone) != 0
}

impl ThermalModel {
    /// Zones it covers.
    pub fn zone_count(&self) -> usize {
        self.zones.len()
    }

    /// Checks its shape (every vector one entry per zone) and that every number is finite.
    pub fn validate(&self) -> Result<(), MpcError> {
        let n = self.zones.len();
        let bad = |m: String| Err(MpcError::Model(m));
        if n == 0 || n > MAX_ZONES {
            return bad(format!("{n} zones; a model covers 1 to {MAX_ZONES}"));
        }
        for (i, z) in self.zones.iter().enumerate() {
            if z.zones.len() != n {
                return bad(format!(
                    "zones[{i}].zones has {} entries, not {n}",
                    z.zones.len()
                ));
            }
            let scalars = [z.intercept, z.outdoor, z.working, z.on, z.heat, z.cool];
            if !scalars.iter().chain(&z.zones).all(|x| x.is_finite()) {
                return bad(format!("zones[{i}] has a coefficient that is not finite"));
            }
            if !(z.heat_cap_f >= 0.0 && z.cool_cap_f >= 0.0) {
                return bad(format!("zones[{i}] caps must be ≥ 0"));
            }
        }
        let e = &self.energy;
        if e.on.len() != n || e.heat.len() != n || e.cool.len() != n {
            return bad(format!("energy.on, heat and cool need {n} entries each"));
        }
        let scalars = [e.intercept, e.outdoor, e.working];
        let all = scalars.iter().chain(&e.on).chain(&e.heat).chain(&e.cool);
        if !all.into_iter().all(|x| x.is_finite()) {
            return bad("energy has a coefficient that is not finite".into());
        }
        Ok(())
    }

    /// The model as JSON.
    pub fn to_json(&self) -> Result<String, MpcError> {
        Ok(serde_json::to_string_pretty(self)?)
    }

    /// A model from JSON, checked.
    pub fn from_json(json: &str) -> Result<ThermalModel, MpcError> {
        let model: ThermalModel = serde_json::from_str(json)?;
        model.validate()?;
        Ok(model)
    }

    /// Zone `i`'s free response F_i, °F.
    fn free(&self, i: usize, temperatures_f: &[f64], outdoor_f: f64, working: bool) -> f64 {
        let z = &self.zones[i];
        let coupled: f64 = z.zones.iter().zip(temperatures_f).map(|(a, t)| a * t).sum();
        z.intercept + coupled + z.outdoor * outdoor_f + z.working * f64::from(u8::from(working))
    }

    /// One step: writes the zones' next temperatures (°F) into `next` and returns the
    /// step's energy (J). `temperatures_f` and `next` have one entry per zone.
    pub fn step(
        &self,
        temperatures_f: &[f64],
        outdoor_f: f64,
        working: bool,
        action: usize,
        next: &mut [f64],
    ) -> f64 {
        let e = &self.energy;
        let w = f64::from(u8::from(working));
        let mut energy = e.intercept + e.outdoor * outdoor_f + e.working * w;
        for (i, z) in self.zones.iter().enumerate() {
            let free = self.free(i, temperatures_f, outdoor_f, working);
            next[i] = free;
            if on(action, i) {
                let (below, above) = hinges(free, z.heat_cap_f, z.cool_cap_f);
                next[i] += z.on + z.heat * below - z.cool * above;
                energy += e.on[i] + e.heat[i] * below + e.cool[i] * above;
            }
        }
        energy
    }

    /// Fits a model to `samples` (all of one zone count) with ridge factor `ridge`, each
    /// zone's energy terms its own.
    pub fn fit(samples: &[Sample], features: Features, ridge: f64) -> Result<Self, MpcError> {
        Self::fit_with(samples, features, EnergyTerms::PerZone, ridge)
    }

    /// [`ThermalModel::fit`] with the energy's zone terms fitted as `terms` says.
    pub fn fit_with(
        samples: &[Sample],
        features: Features,
        terms: EnergyTerms,
        ridge: f64,
    ) -> Result<Self, MpcError> {
        let n = samples.first().map_or(0, |s| s.temperatures_f.len());
        if n == 0 || n > MAX_ZONES {
            return Err(MpcError::NotEnoughData(format!(
                "no samples, or {n} zones (1 to {MAX_ZONES})"
            )));
        }
        let w = |s: &Sample| f64::from(u8::from(s.working));
        let a = |s: &Sample, i: usize| f64::from(u8::from(on(s.action, i)));
        let mut zones = Vec::with_capacity(n);
        for i in 0..n {
            // [T_0 … T_n−1, O, W] (+ a_i when linear).
            let row = |s: &Sample| {
                let mut r = s.temperatures_f.clone();
                r.extend([s.outdoor_f, w(s)]);
                if features == Features::Linear {
                    r.push(a(s, i));
                }
                r
            };
            let chosen: Vec<&Sample> = samples
                .iter()
                .filter(|s| features == Features::Linear || !on(s.action, i))
                .collect();
            let fit = ridge_fit(
                &chosen.iter().map(|s| row(s)).collect::<Vec<_>>(),
                &chosen
                    .iter()
                    .map(|s| s.next_temperatures_f[i])
                    .collect::<Vec<_>>(),
                ridge,
            )
            .map_err(|e| e.context(format!("zone {i} free response")))?;
            zones.push(ZoneModel {
                intercept: fit.intercept,
                zones: fit.coefficients[..n].to_vec(),
                outdoor: fit.coefficients[n],
                working: fit.coefficients[n + 1],
                on: fit.coefficients.get(n + 2).copied().unwrap_or(0.0),
                heat: 0.0,
                cool: 0.0,
                heat_cap_f: CAP_GRID_F[CAP_GRID_F.len() - 1],
                cool_cap_f: CAP_GRID_F[CAP_GRID_F.len() - 1],
            });
        }
        let mut model = ThermalModel {
            features,
            zones,
            energy: EnergyModel {
                intercept: 0.0,
                outdoor: 0.0,
                working: 0.0,
                on: vec![0.0; n],
                heat: vec![0.0; n],
                cool: vec![0.0; n],
            },
        };
        let free = |m: &ThermalModel, s: &Sample, i: usize| {
            m.free(i, &s.temperatures_f, s.outdoor_f, s.working)
        };
        if features == Features::Thermostat {
            for i in 0..n {
                let ons: Vec<&Sample> = samples.iter().filter(|s| on(s.action, i)).collect();
                let frees: Vec<f64> = ons.iter().map(|s| free(&model, s, i)).collect();
                let gaps: Vec<f64> = ons
                    .iter()
                    .zip(&frees)
                    .map(|(s, f)| s.next_temperatures_f[i] - f)
                    .collect();
                // Every pair of caps; the one with the least squared error wins.
                let mut best: Option<(f64, Fit, f64, f64)> = None;
                for heat_cap in CAP_GRID_F {
                    for cool_cap in CAP_GRID_F {
                        let rows: Vec<Vec<f64>> = frees
                            .iter()
                            .map(|f| {
                                let (below, above) = hinges(*f, heat_cap, cool_cap);
                                vec![below, -above]
                            })
                            .collect();
                        let fit = ridge_fit(&rows, &gaps, ridge)
                            .map_err(|e| e.context(format!("zone {i} under ON")))?;
                        let sse: f64 = rows
                            .iter()
                            .zip(&gaps)
                            .map(|(r, g)| {
                                let p = fit.intercept
                                    + fit.coefficients[0] * r[0]
                                    + fit.coefficients[1] * r[1];
                                (p - g).powi(2)
                            })
                            .sum();
                        if best.as_ref().is_none_or(|b| sse < b.0 - 1e-12) {
                            best = Some((sse, fit, heat_cap, cool_cap));
                        }
                    }
                }
                let Some((_, fit, heat_cap, cool_cap)) = best else {
                    return Err(MpcError::NotEnoughData("no caps to try".into()));
                };
                let z = &mut model.zones[i];
                (z.on, z.heat, z.cool) = (fit.intercept, fit.coefficients[0], fit.coefficients[1]);
                (z.heat_cap_f, z.cool_cap_f) = (heat_cap, cool_cap);
            }
        }
        // [O, W, then per zone a_i (and a_i·below_i, a_i·above_i)].
        let per_zone = if features == Features::Thermostat {
            3
        } else {
            1
        };
        let groups = if terms == EnergyTerms::Shared { 1 } else { n };
        let rows: Vec<Vec<f64>> = samples
            .iter()
            .map(|s| {
                let mut r = vec![s.outdoor_f, w(s)];
                r.resize(2 + per_zone * groups, 0.0);
                for i in 0..n {
                    let ai = a(s, i);
                    let at = 2 + per_zone * (i % groups);
                    r[at] += ai;
                    if per_zone == 3 {
                        let z = &model.zones[i];
                        let (below, above) = hinges(free(&model, s, i), z.heat_cap_f, z.cool_cap_f);
                        r[at + 1] += ai * below;
                        r[at + 2] += ai * above;
                    }
                }
                r
            })
            .collect();
        let energies: Vec<f64> = samples.iter().map(|s| s.energy_j).collect();
        // A zone's ON never lowers the building's energy by itself; with the zones switching
        // together an unconstrained fit can say it does, and the search would believe it.
        let fit = nonnegative_ridge_fit(rows, &energies, ridge, 2..2 + per_zone * groups)
            .map_err(|e| e.context("step energy".into()))?;
        let e = &mut model.energy;
        (e.intercept, e.outdoor, e.working) =
            (fit.intercept, fit.coefficients[0], fit.coefficients[1]);
        for i in 0..n {
            let g = i % groups;
            let c = &fit.coefficients[2 + per_zone * g..2 + per_zone * (g + 1)];
            e.on[i] = c[0];
            if per_zone == 3 {
                (e.heat[i], e.cool[i]) = (c[1], c[2]);
            }
        }
        model.validate()?;
        Ok(model)
    }
}

/// One-step prediction errors of a model on some samples.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PredictionErrors {
    /// Samples evaluated.
    pub samples: usize,
    /// RMSE of the next temperature over all zones and samples, °F.
    pub temperature_rmse_f: f64,
    /// The same per zone, °F.
    pub temperature_rmse_by_zone_f: Vec<f64>,
    /// RMSE of persistence (next = current), for scale, °F.
    pub persistence_rmse_f: f64,
    /// RMSE of the step energy, J.
    pub energy_rmse_j: f64,
    /// Energy RMSE over the mean step energy.
    pub energy_relative_error: f64,
}

/// The one-step errors of `model` on `samples`.
pub(crate) fn prediction_errors(model: &ThermalModel, samples: &[Sample]) -> PredictionErrors {
    let n = model.zone_count();
    let mut by_zone = vec![0.0; n];
    let (mut persistence, mut energy_se, mut energy_sum) = (0.0, 0.0, 0.0);
    let mut next = vec![0.0; n];
    for s in samples {
        let energy = model.step(
            &s.temperatures_f,
            s.outdoor_f,
            s.working,
            s.action,
            &mut next,
        );
        for i in 0..n {
            by_zone[i] += (next[i] - s.next_temperatures_f[i]).powi(2);
            persistence += (s.temperatures_f[i] - s.next_temperatures_f[i]).powi(2);
        }
        energy_se += (energy - s.energy_j).powi(2);
        energy_sum += s.energy_j;
    }
    let m = samples.len().max(1) as f64;
    let energy_rmse_j = (energy_se / m).sqrt();
    PredictionErrors {
        samples: samples.len(),
        temperature_rmse_f: (by_zone.iter().sum::<f64>() / (m * n as f64)).sqrt(),
        temperature_rmse_by_zone_f: by_zone.iter().map(|se| (se / m).sqrt()).collect(),
        persistence_rmse_f: (persistence / (m * n as f64)).sqrt(),
        energy_rmse_j,
        energy_relative_error: energy_rmse_j / (energy_sum / m).abs().max(f64::MIN_POSITIVE),
    }
}

/// A least-squares fit: y ≈ intercept + Σ coefficients·x.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Fit {
    /// The unpenalised intercept.
    pub intercept: f64,
    /// One per column, on the columns' own scale.
    pub coefficients: Vec<f64>,
}

/// Ridge least squares with an intercept: minimises ‖y − b − Zγ‖² + λ·m·‖γ‖² over the
/// standardised columns Z (each column centred and scaled to unit variance, so one λ suits
/// °F, J and 0/1 alike and near-collinear zone temperatures stay well conditioned), by the
/// normal equations and a Cholesky factorisation, then maps γ back to the columns' scale.
/// A constant column gets coefficient 0. Needs more rows than columns.
pub(crate) fn ridge_fit(rows: &[Vec<f64>], y: &[f64], lambda: f64) -> Result<Fit, MpcError> {
    let m = rows.len();
    let p = rows.first().map_or(0, Vec::len);
    if m != y.len() || rows.iter().any(|r| r.len() != p) {
        return Err(MpcError::NotEnoughData("ragged rows".into()));
    }
    if m <= p {
        return Err(MpcError::NotEnoughData(format!(
            "{m} samples for {p} coefficients"
        )));
    }
    if !(lambda.is_finite() && lambda >= 0.0) {
        return Err(MpcError::Config(format!("ridge must be ≥ 0, not {lambda}")));
    }
    let mf = m as f64;
    let mean = |j: usize| rows.iter().map(|r| r[j]).sum::<f64>() / mf;
    let means: Vec<f64> = (0..p).map(mean).collect();
    let scales: Vec<f64> = (0..p)
        .map(|j| (rows.iter().map(|r| (r[j] - means[j]).powi(2)).sum::<f64>() / mf).sqrt())
        .collect();
    let y_mean = y.iter().sum::<f64>() / mf;
    // Constant columns carry nothing the intercept does not: left out.
    let used: Vec<usize> = (0..p).filter(|&j| scales[j] > 1e-12).collect();
    let q = used.len();
    let mut a = vec![0.0; q * q];
    let mut b = vec![0.0; q];
    let mut z = vec![0.0; q];
    for (r, yk) in rows.iter().zip(y) {
        for (k, &j) in used.iter().enumerate() {
            z[k] = (r[j] - means[j]) / scales[j];
        }
        for k in 0..q {
            b[k] += z[k] * (yk - y_mean);
            for l in 0..=k {
                a[k * q + l] += z[k] * z[l];
            }
        }
    }
    for k in 0..q {
        a[k * q + k] += lambda * mf;
        for l in 0..k {
            a[l * q + k] = a[k * q + l];
        }
    }
    cholesky_solve(&mut a, q, &mut b)?;
    let mut coefficients = vec![0.0; p];
    for (k, &j) in used.iter().enumerate() {
        coefficients[j] = b[k] / scales[j];
    }
    let intercept = y_mean
        - coefficients
            .iter()
            .zip(&means)
            .map(|(c, x)| c * x)
            .sum::<f64>();
    if !intercept.is_finite() || !coefficients.iter().all(|c| c.is_finite()) {
        return Err(MpcError::NotEnoughData("the fit is not finite".into()));
    }
    Ok(Fit {
        intercept,
        coefficients,
    })
}

/// [`ridge_fit`] with the coefficients of `columns` held ≥ 0 (an active set: the most
/// negative one is dropped, fixed at 0, and the rest refitted, until none is negative).
pub(crate) fn nonnegative_ridge_fit(
    mut rows: Vec<Vec<f64>>,
    y: &[f64],
    lambda: f64,
    columns: std::ops::Range<usize>,
) -> Result<Fit, MpcError> {
    loop {
        let fit = ridge_fit(&rows, y, lambda)?;
        let worst = columns
            .clone()
            .filter(|&j| fit.coefficients.get(j).is_some_and(|c| *c < 0.0))
            .min_by(|&a, &b| fit.coefficients[a].total_cmp(&fit.coefficients[b]));
        let Some(j) = worst else { return Ok(fit) };
        // A constant column is left out of the fit: its coefficient is 0.
        for r in &mut rows {
            r[j] = 0.0;
        }
    }
}

/// Solves A·x = b in place for a symmetric positive-definite `q × q` matrix `a` (row-major):
/// `a` becomes its Cholesky factor L (lower triangle), `b` becomes x.
pub(crate) fn cholesky_solve(a: &mut [f64], q: usize, b: &mut [f64]) -> Result<(), MpcError> {
    for k in 0..q {
        for l in 0..=k {
            let mut sum = a[k * q + l];
            for j in 0..l {
                sum -= a[k * q + j] * a[l * q + j];
            }
            if k == l {
                if !(sum > 0.0 && sum.is_finite()) {
                    return Err(MpcError::NotEnoughData(format!(
                        "normal equations not positive definite at column {k}"
                    )));
                }
                a[k * q + k] = sum.sqrt();
            } else {
                a[k * q + l] = sum / a[l * q + l];
            }
        }
    }
    // L·y = b, then Lᵀ·x = y.
    for k in 0..q {
        let s: f64 = (0..k).map(|j| a[k * q + j] * b[j]).sum();
        b[k] = (b[k] - s) / a[k * q + k];
    }
    for k in (0..q).rev() {
        let s: f64 = (k + 1..q).map(|j| a[j * q + k] * b[j]).sum();
        b[k] = (b[k] - s) / a[k * q + k];
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn cholesky_solves_a_known_system() {
        // A = [[4, 2, 0.4], [2, 5, 1], [0.4, 1, 3]], x = [1, −2, 0.5].
        let a0 = [4.0, 2.0, 0.4, 2.0, 5.0, 1.0, 0.4, 1.0, 3.0];
        let x = [1.0, -2.0, 0.5];
        let mut b: Vec<f64> = (0..3)
            .map(|k| (0..3).map(|l| a0[k * 3 + l] * x[l]).sum())
            .collect();
        let mut a = a0.to_vec();
        cholesky_solve(&mut a, 3, &mut b).unwrap();
        for k in 0..3 {
            assert!((b[k] - x[k]).abs() < 1e-12, "{b:?}");
        }
        let mut singular = vec![1.0, 1.0, 1.0, 1.0];
        assert!(cholesky_solve(&mut singular, 2, &mut [1.0, 1.0]).is_err());
    }

    #[test]
    fn the_nonnegative_fit_drops_negative_columns_only() {
        // y = 5 − x0 + 2·x1 + 3·x2 on a grid; x0 and x1 constrained, x2 free.
        let rows: Vec<Vec<f64>> = (0..60)
            .map(|k| vec![(k % 5) as f64, (k % 7) as f64, -((k % 3) as f64)])
            .collect();
        let y: Vec<f64> = rows
            .iter()
            .map(|r| 5.0 - r[0] + 2.0 * r[1] + 3.0 * r[2])
            .collect();
        let free = ridge_fit(&rows, &y, 0.0).unwrap();
        assert!((free.coefficients[0] + 1.0).abs() < 1e-9, "{free:?}");
        let held = nonnegative_ridge_fit(rows.clone(), &y, 0.0, 0..2).unwrap();
        assert_eq!(held.coefficients[0], 0.0, "{held:?}");
        assert!((held.coefficients[1] - 2.0).abs() < 0.05, "{held:?}");
        assert!((held.coefficients[2] - 3.0).abs() < 0.05, "{held:?}");
        // Nothing negative: the same as the plain fit.
        let y2: Vec<f64> = rows.iter().map(|r| 1.0 + r[0] + r[1] - r[2]).collect();
        assert_eq!(
            nonnegative_ridge_fit(rows.clone(), &y2, 0.0, 0..2).unwrap(),
            ridge_fit(&rows, &y2, 0.0).unwrap()
        );
    }

    #[test]
    fn ridge_recovers_a_line_and_survives_collinear_and_constant_columns() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let rows: Vec<Vec<f64>> = (0..500)
            .map(|_| {
                let x: f64 = rng.random_range(60.0..80.0);
                // A copy of x (collinear) and a constant.
                vec![x, rng.random_range(-1.0..1.0), x, 7.0]
            })
            .collect();
        let y: Vec<f64> = rows.iter().map(|r| 3.0 + 0.5 * r[0] - 2.0 * r[1]).collect();
        let fit = ridge_fit(&rows, &y, 1e-9).unwrap();
        // The collinear pair shares 0.5; the constant column gets nothing.
        assert!((fit.coefficients[0] + fit.coefficients[2] - 0.5).abs() < 1e-6);
        assert!((fit.coefficients[1] + 2.0).abs() < 1e-6);
        assert_eq!(fit.coefficients[3], 0.0);
        assert!((fit.intercept - 3.0).abs() < 1e-4, "{fit:?}");
        assert!(ridge_fit(&rows[..3], &y[..3], 0.0).is_err(), "too few rows");
    }

    /// Transitions of a known plant from random states under random policies, with noise
    /// (states drawn afresh each sample so that both sides of the band are seen).
    fn synthetic(
        n: usize,
        count: usize,
        seed: u64,
        plant: impl Fn(&[f64], f64, bool, usize, &mut [f64]) -> f64,
    ) -> Vec<Sample> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut samples = Vec::new();
        for k in 0..count {
            let t: Vec<f64> = (0..n).map(|_| rng.random_range(62.0..84.0)).collect();
            let outdoor_f = 55.0 + 20.0 * ((k as f64) / 288.0 * std::f64::consts::TAU).sin();
            let working = (k % 288) >= 96 && (k % 288) < 204;
            let action = rng.random_range(0..1usize << n);
            let mut next = vec![0.0; n];
            let energy_j = plant(&t, outdoor_f, working, action, &mut next)
                + 1e3 * rng.random_range(-1.0..1.0);
            for x in &mut next {
                *x += 0.01 * rng.random_range(-1.0..1.0);
            }
            samples.push(Sample {
                temperatures_f: t.clone(),
                outdoor_f,
                working,
                action,
                next_temperatures_f: next,
                energy_j,
            });
        }
        samples
    }

    /// A known model of three coupled zones, written in the model's own terms.
    fn known(features: Features) -> ThermalModel {
        let thermostat = features == Features::Thermostat;
        let zone = |i: usize| ZoneModel {
            intercept: 1.0 + 0.2 * i as f64,
            zones: (0..3)
                .map(|j| match (i == j, (i as i32 - j as i32).abs()) {
                    (true, _) => 0.9,
                    (false, 1) => 0.03,
                    _ => 0.0,
                })
                .collect(),
            outdoor: 0.02 + 0.01 * i as f64,
            working: 0.15,
            on: if thermostat {
                0.05
            } else {
                0.4 + 0.1 * i as f64
            },
            heat: if thermostat { 0.8 } else { 0.0 },
            cool: if thermostat {
                0.6 + 0.1 * i as f64
            } else {
                0.0
            },
            heat_cap_f: if thermostat { 2.0 } else { 1e3 },
            cool_cap_f: if thermostat { 3.0 } else { 1e3 },
        };
        ThermalModel {
            features,
            zones: (0..3).map(zone).collect(),
            energy: EnergyModel {
                intercept: 2e5,
                outdoor: 1e3,
                working: 5e4,
                on: vec![1e5, 2e5, 3e5],
                heat: if thermostat {
                    vec![4e5, 3e5, 2e5]
                } else {
                    vec![0.0; 3]
                },
                cool: if thermostat {
                    vec![2e5, 2.5e5, 3e5]
                } else {
                    vec![0.0; 3]
                },
            },
        }
    }

    fn assert_close(name: &str, got: f64, want: f64, tolerance: f64) {
        assert!(
            (got - want).abs() <= tolerance,
            "{name}: {got} vs {want} (±{tolerance})"
        );
    }

    fn assert_recovers(truth: &ThermalModel, fitted: &ThermalModel) {
        for (i, (t, f)) in truth.zones.iter().zip(&fitted.zones).enumerate() {
            for j in 0..3 {
                assert_close(&format!("A[{i}][{j}]"), f.zones[j], t.zones[j], 0.01);
            }
            assert_close(&format!("b[{i}]"), f.outdoor, t.outdoor, 0.002);
            assert_close(&format!("w[{i}]"), f.working, t.working, 0.01);
            assert_close(&format!("p[{i}]"), f.on, t.on, 0.02);
            assert_close(&format!("h[{i}]"), f.heat, t.heat, 0.02);
            assert_close(&format!("k[{i}]"), f.cool, t.cool, 0.02);
            if truth.features == Features::Thermostat {
                assert_eq!((f.heat_cap_f, f.cool_cap_f), (t.heat_cap_f, t.cool_cap_f));
            }
        }
        let (t, f) = (&truth.energy, &fitted.energy);
        assert_close("e_O", f.outdoor, t.outdoor, 100.0);
        assert_close("e_W", f.working, t.working, 1e3);
        for i in 0..3 {
            assert_close(&format!("q[{i}]"), f.on[i], t.on[i], 2e3);
            assert_close(&format!("r[{i}]"), f.heat[i], t.heat[i], 2e3);
            assert_close(&format!("s[{i}]"), f.cool[i], t.cool[i], 2e3);
        }
    }

    #[test]
    fn identification_recovers_a_linear_plant() {
        let truth = known(Features::Linear);
        let samples = synthetic(3, 4000, 2, |t, o, w, a, next| truth.step(t, o, w, a, next));
        let fitted = ThermalModel::fit(&samples, Features::Linear, 1e-9).unwrap();
        assert_recovers(&truth, &fitted);
        let errors = prediction_errors(&fitted, &samples);
        assert!(errors.temperature_rmse_f < 0.007, "{errors:?}");
        assert!(errors.energy_relative_error < 0.002, "{errors:?}");
    }

    #[test]
    fn shared_energy_terms_recover_zones_that_cost_the_same() {
        let mut truth = known(Features::Thermostat);
        truth.energy.on = vec![2e5; 3];
        truth.energy.heat = vec![3e5; 3];
        truth.energy.cool = vec![2.5e5; 3];
        let samples = synthetic(3, 4000, 4, |t, o, w, a, next| truth.step(t, o, w, a, next));
        let shared =
            ThermalModel::fit_with(&samples, Features::Thermostat, EnergyTerms::Shared, 1e-9)
                .unwrap();
        assert_recovers(&truth, &shared);
        // Zones that differ: one shared value each, between the zones' own.
        let truth = known(Features::Thermostat);
        let samples = synthetic(3, 4000, 5, |t, o, w, a, next| truth.step(t, o, w, a, next));
        let shared =
            ThermalModel::fit_with(&samples, Features::Thermostat, EnergyTerms::Shared, 1e-9)
                .unwrap();
        let q = &shared.energy.on;
        assert!(
            q.iter().all(|x| *x == q[0]) && (1e5..3e5).contains(&q[0]),
            "{q:?}"
        );
    }

    #[test]
    fn identification_recovers_a_thermostat_plant_and_the_json_round_trips() {
        let truth = known(Features::Thermostat);
        let samples = synthetic(3, 4000, 3, |t, o, w, a, next| truth.step(t, o, w, a, next));
        let fitted = ThermalModel::fit(&samples, Features::Thermostat, 1e-9).unwrap();
        assert_recovers(&truth, &fitted);
        // serde_json may round the last bit of a float: compare predictions.
        let loaded = ThermalModel::from_json(&fitted.to_json().unwrap()).unwrap();
        let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
        let s = &samples[7];
        let ea = fitted.step(&s.temperatures_f, s.outdoor_f, s.working, 0b101, &mut a);
        let eb = loaded.step(&s.temperatures_f, s.outdoor_f, s.working, 0b101, &mut b);
        assert!((ea - eb).abs() < 1e-6 && (0..3).all(|i| (a[i] - b[i]).abs() < 1e-12));
        let mut bad = fitted.clone();
        bad.energy.on.pop();
        assert!(ThermalModel::from_json(&bad.to_json().unwrap()).is_err());
        assert!(ThermalModel::from_json(r#"{"features": "linear"}"#).is_err());
    }
}
