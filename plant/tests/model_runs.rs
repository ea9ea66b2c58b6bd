//! Runs the written models in the plain `energyplus` command: the IDF must expand and
//! simulate without severe errors, report the four meters, and (open variant) mix air.

use std::path::{Path, PathBuf};
use std::process::Command;

use vavswarm_plant::model::{
    FloorPlan, METERS, ModelSpec, RunPeriod, Variant, Weather, expand_objects, write_idf,
};

/// The EnergyPlus 25.2 directory: `ENERGYPLUS_DIR` or the development install.
fn energyplus_dir() -> PathBuf {
    // Found or provisioned exactly as `vavswarm` does it.
    let (dir, _) = vavswarm_plant::energyplus::locate::find_or_provision()
        .unwrap_or_else(|e| panic!("these tests need EnergyPlus 25.2: {e}"));
    dir
}

/// Output of one short run; kept on disk when `KEEP_MODEL_RUNS` is set.
struct Run {
    dir: PathBuf,
    _temp: Option<tempfile::TempDir>,
}

impl Run {
    fn new() -> Run {
        let temp = tempfile::Builder::new()
            .prefix("model-run-")
            .tempdir()
            .unwrap();
        if std::env::var_os("KEEP_MODEL_RUNS").is_some() {
            let dir = temp.keep();
            eprintln!("model run kept in {}", dir.display());
            Run { dir, _temp: None }
        } else {
            Run {
                dir: temp.path().to_path_buf(),
                _temp: Some(temp),
            }
        }
    }

    fn read(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir.join("out").join(name)).unwrap_or_default()
    }
}

fn simulate(plan: &str, variant: Variant, weather: &str, period: RunPeriod) -> Run {
    let ep = energyplus_dir();
    assert!(
        ep.join("energyplus").is_file(),
        "EnergyPlus not found in {}; set ENERGYPLUS_DIR",
        ep.display()
    );
    let plan = FloorPlan::builtin(plan).unwrap();
    let weather = Weather::resolve(weather).unwrap();
    let spec = ModelSpec {
        plan: &plan,
        variant,
        timesteps_per_hour: 12,
        run_period: period,
        design_days_idf: weather.design_days_idf().unwrap(),
    };
    let idf = write_idf(&spec).unwrap();
    let run = Run::new();
    let expanded = expand_objects(&ep, &idf, &run.dir).unwrap();
    assert!(
        expanded.contains("AirLoopHVAC,"),
        "templates were not expanded"
    );
    let model = run.dir.join("model.idf");
    std::fs::write(&model, expanded).unwrap();
    let epw = weather.write_epw(&run.dir).unwrap();
    let status = Command::new(ep.join("energyplus"))
        .current_dir(&run.dir)
        .args([
            "-w".as_ref(),
            epw.as_os_str(),
            "-d".as_ref(),
            "out".as_ref(),
            model.as_os_str(),
        ])
        .output()
        .unwrap();
    let err = run.read("eplusout.err");
    assert!(status.status.success(), "energyplus failed:\n{err}");
    let severe: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("** Severe") || l.contains("**  Fatal"))
        .collect();
    assert!(severe.is_empty(), "severe errors:\n{err}");
    assert!(err.contains("EnergyPlus Completed Successfully"), "{err}");
    run
}

fn check_meters(run: &Run) {
    let mtr = run.read("eplusout.mtr");
    for m in METERS {
        assert!(
            mtr.contains(&format!("{m} [J] !RunPeriod")),
            "meter {m} missing from eplusout.mtr"
        );
    }
}

const JAN_4_TO_6: RunPeriod = RunPeriod {
    begin_month: 1,
    begin_day: 4,
    end_month: 1,
    end_day: 6,
};

#[test]
fn model_plan_a_open_runs_and_mixes_air() {
    let run = simulate("plan-a", Variant::Open, "greenville", JAN_4_TO_6);
    check_meters(&run);
    let rdd = run.read("eplusout.rdd");
    assert!(
        rdd.contains("Zone Mixing"),
        "no Zone Mixing variables: air boundaries exchange no air"
    );
    let eio = run.read("eplusout.eio");
    assert!(
        eio.contains("Air Boundary Mixing Zones"),
        "no air-boundary cross mixing in eplusout.eio"
    );
}

#[test]
fn model_plan_a_closed_runs_without_mixing() {
    let run = simulate("plan-a", Variant::Closed, "greenville", JAN_4_TO_6);
    check_meters(&run);
    assert!(
        !run.read("eplusout.rdd").contains("Zone Mixing"),
        "closed office must not mix air"
    );
    assert!(!run.read("eplusout.eio").contains("Air Boundary Mixing"));
}

#[test]
fn model_plan_b_open_runs() {
    let run = simulate("plan-b", Variant::Open, "phoenix", JAN_4_TO_6);
    check_meters(&run);
    assert!(run.read("eplusout.rdd").contains("Zone Mixing"));
}

#[test]
fn model_expand_passes_plain_idf_through() {
    let ep = energyplus_dir();
    let dir = tempfile::tempdir().unwrap();
    let text = "Version,25.2;\nTimestep,4;\n";
    assert_eq!(expand_objects(&ep, text, dir.path()).unwrap(), text);
    let err = expand_objects(Path::new("/nonexistent"), text, dir.path())
        .unwrap_err()
        .to_string();
    assert!(err.contains("ExpandObjects not found"), "{err}");
}

/// The run-period total of `meter` in J from an eplusout.mtr text.
fn run_period_total(mtr: &str, meter: &str) -> Option<f64> {
    let tag = format!(",{meter} [J] !RunPeriod");
    let id = mtr
        .lines()
        .find(|l| l.contains(&tag))?
        .split(',')
        .next()?
        .to_string();
    let prefix = format!("{id},");
    let data = mtr
        .lines()
        .skip_while(|l| !l.starts_with("End of Data Dictionary"))
        .filter(|l| l.starts_with(&prefix));
    data.last()?.split(',').nth(1)?.trim().parse().ok()
}

/// Full-year baseline of plan A in Greenville; slow, run with `--ignored --nocapture`.
#[test]
#[ignore]
fn model_plan_a_full_year_greenville() {
    for variant in [Variant::Open, Variant::Closed] {
        let start = std::time::Instant::now();
        let run = simulate("plan-a", variant, "greenville", RunPeriod::FULL_YEAR);
        let elapsed = start.elapsed();
        let mtr = run.read("eplusout.mtr");
        let totals: Vec<String> = METERS
            .iter()
            .map(|m| {
                format!(
                    "{m} {:.0} MJ",
                    run_period_total(&mtr, m).unwrap_or(f64::NAN) / 1e6
                )
            })
            .collect();
        eprintln!(
            "plan-a {variant} greenville full year: {} ({:.1} s)",
            totals.join(", "),
            elapsed.as_secs_f64()
        );
    }
}
