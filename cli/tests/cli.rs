//! The `vavswarm` command as a user runs it: real EnergyPlus, short periods.

use std::process::{Command, Output};

fn vavswarm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vavswarm"))
        .args(args)
        .output()
        .expect("vavswarm runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A failure a user can act on: exit status 1, a message, no panic.
fn refused(args: &[&str]) -> String {
    let out = vavswarm(args);
    let text = stderr(&out);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{args:?} should fail cleanly: {text}"
    );
    assert!(!text.contains("panicked"), "{text}");
    text
}

#[test]
fn simulate_reports_energy_and_zone_figures_as_json_and_files() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("run");
    let out = vavswarm(&[
        "simulate",
        "--begin",
        "01-04",
        "--end",
        "01-05",
        "--json",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    assert_eq!(report["steps"], 2 * 24 * 12);
    assert_eq!(report["zones"].as_array().unwrap().len(), 6);
    let e = &report["energy_mj"];
    let parts = e["heating"].as_f64().unwrap()
        + e["cooling"].as_f64().unwrap()
        + e["fans"].as_f64().unwrap();
    assert!(e["hvac"].as_f64().unwrap() > 100.0);
    assert!(
        (parts - e["hvac"].as_f64().unwrap()).abs() < 1e-6 * parts,
        "the split adds up: {e}"
    );
    assert!(report["delta_t_f"].as_f64().unwrap() > 0.0);
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(written, report);
    assert_eq!(
        (&report["version"], &report["run"]),
        (&1.into(), &"simulate".into())
    );
    let steps = std::fs::read_to_string(out_dir.join("steps.csv")).unwrap();
    assert_eq!(
        steps.lines().count(),
        1 + 2 * 24 * 12,
        "a header and one row per step"
    );
    // Each table is one header and its rows, for one `read_csv`.
    let zones = std::fs::read_to_string(out_dir.join("zones.csv")).unwrap();
    assert_eq!(
        zones.lines().collect::<Vec<_>>()[0],
        "zone,floor_area_m2,mean_temperature_f"
    );
    assert_eq!(zones.lines().count(), 1 + 6);
    let figures = std::fs::read_to_string(out_dir.join("figures.csv")).unwrap();
    let hvac = figures
        .lines()
        .find_map(|l| l.strip_prefix("hvac_electricity,"))
        .expect("an hvac_electricity row");
    let (value, unit) = hvac.split_once(',').unwrap();
    assert_eq!(unit, "MJ");
    assert!((value.parse::<f64>().unwrap() - e["hvac"].as_f64().unwrap()).abs() < 1e-3);
    assert!(
        figures.lines().all(|l| l.split(',').count() == 3),
        "{figures}"
    );
    assert!(!out_dir.join("summary.csv").exists());
}

#[test]
fn heat_transfer_puts_closed_and_open_side_by_side() {
    let dir = tempfile::tempdir().unwrap();
    let out = vavswarm(&[
        "heat-transfer",
        "--begin",
        "07-10",
        "--end",
        "07-11",
        "--json",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let table: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let (closed, open) = (&table["closed"], &table["open"]);
    assert_eq!(closed["scenario"]["variant"], "closed");
    assert_eq!(open["scenario"]["variant"], "open");
    assert!(table["closed_more_pct"].as_f64().unwrap().is_finite());
    assert!(
        open["delta_t_f"].as_f64().unwrap() < closed["delta_t_f"].as_f64().unwrap(),
        "air boundaries even out the zones: {table}"
    );
    assert!((table["paper_closed_more_pct"].as_f64().unwrap() - 5.14).abs() < 0.01);
    assert!(dir.path().join("heat-transfer.json").is_file());
}

#[test]
fn a_broken_floor_plan_is_refused_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("broken.toml");
    let good = include_str!("../../plant/data/plans/plan-a.toml");
    // Zone 2 ends before it starts.
    std::fs::write(&plan, good.replacen("x1 = 27.13", "x1 = 1.0", 1)).unwrap();
    let text = refused(&[
        "simulate",
        "--plan",
        plan.to_str().unwrap(),
        "--out",
        dir.path().join("o").to_str().unwrap(),
    ]);
    assert!(text.contains("x1"), "{text}");
    std::fs::write(&plan, good.replacen("ceiling_height", "ceiling_heigth", 1)).unwrap();
    let text = refused(&[
        "simulate",
        "--plan",
        plan.to_str().unwrap(),
        "--out",
        dir.path().join("o").to_str().unwrap(),
    ]);
    assert!(text.contains("ceiling_heigth"), "{text}");
}

#[test]
fn bad_scenarios_are_refused_with_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let out = out.to_str().unwrap();
    let text = refused(&[
        "simulate",
        "--location",
        "/nowhere/weather.epw",
        "--out",
        out,
    ]);
    assert!(
        text.contains("greenville") && text.contains("/nowhere/weather.epw"),
        "{text}"
    );
    let text = refused(&["simulate", "--steps-per-hour", "7", "--out", out]);
    assert!(text.contains("steps_per_hour"), "{text}");
    let text = refused(&["simulate", "--plan", "plan-z", "--out", out]);
    assert!(text.contains("plan-a, plan-b"), "{text}");
    let scenario = dir.path().join("scenario.toml");
    std::fs::write(&scenario, "plan = \"plan-a\"\nlocaton = \"boston\"\n").unwrap();
    let text = refused(&[
        "simulate",
        "--scenario",
        scenario.to_str().unwrap(),
        "--out",
        out,
    ]);
    assert!(text.contains("locaton"), "{text}");
    let text = refused(&["simulate", "--model", "/nowhere/model.idf", "--out", out]);
    assert!(text.contains("/nowhere/model.idf"), "{text}");
}
