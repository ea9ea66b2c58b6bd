//! Writing and printing what commands report.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Serialize;
use vavswarm_plant::scenario::Scenario;

use crate::simulate::BaselineReport;

/// `runs/<kind>-<plan>-<variant>-<location>-<unix time>`.
pub fn default_run_dir(kind: &str, scenario: &Scenario) -> PathBuf {
    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let plan = match &scenario.model {
        Some(model) => model
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        None => Path::new(&scenario.plan)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
    };
    let variant = scenario
        .variant
        .map(|v| format!("-{v}"))
        .unwrap_or_default();
    let location = Path::new(&scenario.location)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    PathBuf::from("runs").join(format!("{kind}-{plan}{variant}-{location}-{stamp}"))
}

/// The `q` quantile (0..=1, nearest rank) of ascending `sorted` samples; `None` if empty.
pub fn percentile(sorted: &[f64], q: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    sorted.get((last as f64 * q).round() as usize).copied()
}

/// Writes `value` as pretty JSON to `path`.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text + "\n").with_context(|| format!("cannot write {}", path.display()))
}

/// Prints `value` as pretty JSON on stdout.
pub fn print_json(value: &impl Serialize) -> Result<()> {
    println!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}

/// `summary.json` and `summary.csv` (one row per zone, then the whole office) of a baseline.
pub fn write_baseline(out: &Path, report: &BaselineReport) -> Result<()> {
    write_json(&out.join("summary.json"), report)?;
    let mut csv = String::from("zone,floor_area_m2,mean_temperature_f\n");
    for z in &report.zones {
        csv.push_str(&format!(
            "{},{:.2},{:.3}\n",
            z.name, z.floor_area_m2, z.mean_temperature_f
        ));
    }
    csv.push_str("\nfigure,value,unit\n");
    for (name, value, unit) in baseline_figures(report) {
        csv.push_str(&format!("{name},{value:.4},{unit}\n"));
    }
    let path = out.join("summary.csv");
    std::fs::write(&path, csv).with_context(|| format!("cannot write {}", path.display()))
}

/// The headline figures of a baseline as (name, value, unit).
pub fn baseline_figures(r: &BaselineReport) -> Vec<(&'static str, f64, &'static str)> {
    vec![
        ("hvac_electricity", r.energy_mj.hvac, "MJ"),
        ("heating_electricity", r.energy_mj.heating, "MJ"),
        ("cooling_electricity", r.energy_mj.cooling, "MJ"),
        ("fan_electricity", r.energy_mj.fans, "MJ"),
        ("other_hvac_electricity", r.energy_mj.other, "MJ"),
        ("hvac_electricity_per_area", r.energy_kwh_per_m2, "kWh/m2"),
        ("mean_zone_temperature", r.mean_temperature_f, "F"),
        ("mean_zone_spread_delta_t", r.delta_t_f, "F"),
        ("mean_zone_variance", r.variance_f2, "F2"),
    ]
}

/// Thousands separators for MJ figures.
pub fn thousands(value: f64) -> String {
    let digits = format!("{:.0}", value.abs());
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    if value < 0.0 { format!("-{out}") } else { out }
}

/// The human-readable report of `vavswarm simulate`.
pub fn print_baseline(r: &BaselineReport, out: &Path) {
    let e = &r.energy_mj;
    let share = |part: f64| {
        if e.hvac > 0.0 {
            100.0 * part / e.hvac
        } else {
            0.0
        }
    };
    println!(
        "{} {} in {}, {} days at {} steps/h ({} steps), control: {:?}, EnergyPlus {} ({:.1} s)",
        r.scenario
            .model
            .as_ref()
            .map(|m| m.display().to_string())
            .unwrap_or_else(|| r.scenario.plan.clone()),
        r.scenario
            .variant
            .map(|v| v.to_string())
            .unwrap_or_default(),
        r.location,
        r.days,
        r.steps_per_hour,
        r.steps,
        r.control,
        r.energyplus_version,
        r.seconds
    );
    println!();
    println!(
        "HVAC electricity   {:>12} MJ   ({:.1} kWh/m2)",
        thousands(e.hvac),
        r.energy_kwh_per_m2
    );
    println!(
        "  heating          {:>12} MJ   {:5.1} %",
        thousands(e.heating),
        share(e.heating)
    );
    println!(
        "  cooling          {:>12} MJ   {:5.1} %",
        thousands(e.cooling),
        share(e.cooling)
    );
    println!(
        "  fans             {:>12} MJ   {:5.1} %",
        thousands(e.fans),
        share(e.fans)
    );
    if e.other.abs() > 0.5 {
        println!(
            "  other            {:>12} MJ   {:5.1} %",
            thousands(e.other),
            share(e.other)
        );
    }
    println!();
    println!("{:<16} {:>10} {:>12}", "zone", "area m2", "mean T (F)");
    for z in &r.zones {
        println!(
            "{:<16} {:>10.2} {:>12.2}",
            z.name, z.floor_area_m2, z.mean_temperature_f
        );
    }
    println!();
    println!(
        "mean zone temperature                   {:>7.2} F",
        r.mean_temperature_f
    );
    println!(
        "mean spread warmest - coldest zone (dT) {:>7.3} F",
        r.delta_t_f
    );
    println!(
        "mean variance across zones (s2T)        {:>7.3} F2",
        r.variance_f2
    );
    println!();
    println!("written to {}", out.display());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thousands_groups_digits() {
        assert_eq!(thousands(212233.4), "212,233");
        assert_eq!(thousands(999.0), "999");
        assert_eq!(thousands(-1234567.0), "-1,234,567");
    }
}
