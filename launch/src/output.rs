//! Writing and printing what commands report.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Serialize;
use vavswarm_plant::files;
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

/// Writes `value` as pretty JSON to `path`, whole or not at all ([`write_whole`]).
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    write_whole(path, (text + "\n").as_bytes())
}

/// Writes `bytes` to `path` whole or not at all ([`files::write_whole`]). A run folder's
/// files say whether the run finished and what it measured, so a crash or a full disk must
/// never leave half of one that reads as done.
pub fn write_whole(path: &Path, bytes: &[u8]) -> Result<()> {
    files::write_whole(path, bytes).with_context(|| format!("cannot write {}", path.display()))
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
    write_whole(&out.join("summary.csv"), csv.as_bytes())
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
    use std::sync::atomic::{AtomicBool, Ordering};

    use super::*;

    #[test]
    fn thousands_groups_digits() {
        assert_eq!(thousands(212233.4), "212,233");
        assert_eq!(thousands(999.0), "999");
        assert_eq!(thousands(-1234567.0), "-1,234,567");
    }

    #[test]
    fn a_whole_write_replaces_the_file_and_leaves_nothing_beside_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("summary.json");
        write_json(&path, &serde_json::json!({"hvac_mj": 1})).unwrap();
        write_json(&path, &serde_json::json!({"hvac_mj": 2})).unwrap();
        let back: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(back["hvac_mj"], 2);
        let names = |dir: &Path| -> Vec<String> {
            let mut names: Vec<String> = std::fs::read_dir(dir)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            names.sort();
            names
        };
        assert_eq!(names(dir.path()), ["summary.json"]);
        // A write that cannot be put in place (a folder holds the name) says which file,
        // leaves the folder as it was and no partial file beside it.
        let taken = dir.path().join("epochs.csv");
        std::fs::create_dir(&taken).unwrap();
        std::fs::write(taken.join("inside"), "kept").unwrap();
        let e = write_whole(&taken, b"a,b\n").unwrap_err();
        assert!(format!("{e:#}").contains("cannot write"), "{e:#}");
        assert!(format!("{e:#}").contains("epochs.csv"), "{e:#}");
        assert_eq!(names(dir.path()), ["epochs.csv", "summary.json"]);
        assert_eq!(
            std::fs::read_to_string(taken.join("inside")).unwrap(),
            "kept"
        );
    }

    /// A reader (the study's collect beside a running task, a user's editor) sees the old
    /// file or the new one while it is rewritten, never an empty or half-written one.
    #[test]
    fn a_reader_never_sees_half_a_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("epochs.json");
        let (a, b) = (vec![b'a'; 1 << 20], vec![b'b'; 1 << 20]);
        write_whole(&path, &a).unwrap();
        let done = AtomicBool::new(false);
        std::thread::scope(|s| {
            s.spawn(|| {
                for k in 0..200 {
                    write_whole(&path, if k % 2 == 0 { &b } else { &a }).unwrap();
                }
                done.store(true, Ordering::Relaxed);
            });
            let mut reads = 0;
            while !done.load(Ordering::Relaxed) {
                let seen = std::fs::read(&path).unwrap();
                assert!(seen == a || seen == b, "read {} bytes", seen.len());
                reads += 1;
            }
            assert!(reads > 0);
        });
    }
}
