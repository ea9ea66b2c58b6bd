//! Every figure drawn from a realistic example, read back as PNG and SVG.
//!
//! Set `VAVSWARM_REPORT_KEEP=<folder>` to keep the figures there for a look.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use vavswarm_plant::model::FloorPlan;
use vavswarm_report::compare::{self, CompareRow};
use vavswarm_report::epochs::{self, EpochPoint};
use vavswarm_report::pareto::{self, Goal, Scatter, ScatterPoint, ScatterSeries};
use vavswarm_report::sweep::{self, SpreadStyle, Sweep, SweepPanel, SweepPoint, SweepSeries};
use vavswarm_report::week::{self, WeekSeries};
use vavswarm_report::{ReportError, Written, floor, mean_temperatures};

/// A temp folder, or the one named by `VAVSWARM_REPORT_KEEP`.
struct Out {
    _tmp: Option<tempfile::TempDir>,
    dir: PathBuf,
}

fn out() -> Out {
    match std::env::var_os("VAVSWARM_REPORT_KEEP") {
        Some(dir) => Out {
            _tmp: None,
            dir: PathBuf::from(dir),
        },
        None => {
            let tmp = tempfile::tempdir().unwrap();
            let dir = tmp.path().to_path_buf();
            Out {
                _tmp: Some(tmp),
                dir,
            }
        }
    }
}

/// Decodes the PNG and checks its size and that it is not one flat colour; returns the
/// number of distinct colours.
fn check_png(path: &Path, size: (u32, u32)) -> usize {
    let bytes = std::fs::read(path).unwrap();
    assert!(
        bytes.len() > 1000,
        "{} is only {} bytes",
        path.display(),
        bytes.len()
    );
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is no PNG",
        path.display()
    );
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), size);
    let px = info.color_type.samples();
    let colours: HashSet<&[u8]> = buf[..info.buffer_size()].chunks(px).collect();
    assert!(
        colours.len() > 20,
        "{} has only {} colours",
        path.display(),
        colours.len()
    );
    colours.len()
}

fn check_svg(path: &Path, texts: &[&str]) {
    let svg = std::fs::read_to_string(path).unwrap();
    assert!(
        svg.starts_with("<svg") || svg.starts_with("<?xml"),
        "{}",
        path.display()
    );
    for t in texts {
        assert!(svg.contains(t), "{} lacks the text {t:?}", path.display());
    }
}

fn check(written: &Written, size: (u32, u32), texts: &[&str]) {
    check_png(&written.png, size);
    check_svg(&written.svg, texts);
}

/// A deterministic wiggle in -1..1.
fn noise(k: f64) -> f64 {
    (k * 12.9898).sin() * 0.6 + (k * 3.7).cos() * 0.4
}

fn epochs_example() -> Vec<EpochPoint> {
    let mut points = Vec::new();
    for e in 1..=30u32 {
        let t = f64::from(e) / 30.0;
        let k = f64::from(e);
        points.push(EpochPoint {
            epoch: e,
            energy_saving_pct: 30.0 * (1.0 - (-3.0 * t).exp()) + 2.0 * noise(k),
            temperature_violation_pct: 45.0 * (-2.5 * t).exp() + 4.0 + 1.5 * noise(k + 1.0),
            temperature_violation_relaxed_pct: 18.0 * (-3.0 * t).exp() + 1.0 + 0.8 * noise(k + 2.0),
            humidity_violation_pct: 6.0 + noise(k + 3.0),
            mean_reward: Some(-2.6 + 1.7 * (1.0 - (-3.0 * t).exp()) + 0.1 * noise(k + 4.0)),
            evaluation: false,
        });
        if e % 5 == 0 {
            points.push(EpochPoint {
                epoch: e,
                energy_saving_pct: 31.0 * (1.0 - (-3.0 * t).exp()),
                temperature_violation_pct: 40.0 * (-2.5 * t).exp() + 3.0,
                temperature_violation_relaxed_pct: 15.0 * (-3.0 * t).exp() + 0.5,
                humidity_violation_pct: 5.0,
                mean_reward: Some(-2.4 + 1.7 * (1.0 - (-3.0 * t).exp())),
                evaluation: true,
            });
        }
    }
    points
}

const ZONES: [&str; 6] = ["Zone 1", "Zone 2", "Zone 3", "Zone 4", "Zone 5", "Zone 6"];

/// Seven January days from day 9 in 15-minute steps, working hours 07–19 on weekdays.
fn week_example() -> WeekSeries {
    let steps = 7 * 96;
    let first = 8.0 * 24.0;
    let mut s = WeekSeries {
        start_label: "days 9–15 (9 Jan – 15 Jan)".into(),
        zone_names: ZONES.iter().map(|z| z.to_string()).collect(),
        zone_temp_c: vec![Vec::new(); 6],
        zone_policy_on: vec![Vec::new(); 6],
        reward: Some(Vec::new()),
        ..WeekSeries::default()
    };
    for i in 0..steps {
        let h = first + 0.25 * (i + 1) as f64;
        let hod = h % 24.0;
        let day = (i / 96) as u32;
        let working = day % 7 < 5 && (7.0..19.0).contains(&hod);
        s.hours.push(h);
        s.working.push(working);
        s.outdoor_c
            .push(4.0 + 6.0 * ((hod - 9.0) / 24.0 * std::f64::consts::TAU).sin() + noise(h));
        let mut energy = 0.0;
        for z in 0..6 {
            let zf = z as f64;
            let on = working && !(z == 5 && day == 2);
            let target = if on {
                22.6 + 0.15 * zf
            } else {
                17.0 + 0.6 * zf
            };
            let t = target + 0.35 * noise(h + zf * 7.0);
            s.zone_temp_c[z].push(t);
            s.zone_policy_on[z].push(if day == 6 && z == 3 { None } else { Some(on) });
            energy += if on { 0.9 + 0.2 * zf } else { 0.15 };
        }
        s.hvac_j.push(energy * 3.6e6 * (1.0 + 0.1 * noise(h + 0.5)));
        s.reward
            .as_mut()
            .unwrap()
            .push(-0.4 - 0.3 * energy / 6.0 + 0.05 * noise(h + 0.3));
    }
    // A gap, as a lost record leaves it.
    for k in 300..306 {
        s.zone_temp_c[1][k] = f64::NAN;
        s.outdoor_c[k] = f64::NAN;
    }
    s
}

fn compare_example() -> Vec<CompareRow> {
    vec![
        CompareRow {
            name: "Rule-based baseline".into(),
            energy_saving_pct: 0.0,
            saving_spread: None,
            temperature_violation_pct: 11.2,
            temperature_violation_relaxed_pct: 2.1,
        },
        CompareRow {
            name: "Single-agent DQN".into(),
            energy_saving_pct: 14.8,
            saving_spread: Some(3.1),
            temperature_violation_pct: 18.5,
            temperature_violation_relaxed_pct: 4.9,
        },
        CompareRow {
            name: "MARL swarm".into(),
            energy_saving_pct: 27.3,
            saving_spread: Some(2.4),
            temperature_violation_pct: 9.4,
            temperature_violation_relaxed_pct: 1.2,
        },
        CompareRow {
            name: "MARL swarm, closed office".into(),
            energy_saving_pct: 22.1,
            saving_spread: Some(4.0),
            temperature_violation_pct: 12.7,
            temperature_violation_relaxed_pct: 2.8,
        },
    ]
}

#[test]
fn epochs_figure() {
    let out = out();
    let w = epochs::draw(&out.dir, "epochs", &epochs_example()).unwrap();
    assert_eq!(w.png, out.dir.join("epochs.png"));
    check(
        &w,
        (1200, 700),
        &[
            "Epoch",
            "Mean reward per step",
            "evaluation (frozen policy)",
            "71–74 °F",
        ],
    );
}

#[test]
fn epochs_skip_nan_and_missing_reward() {
    let out = out();
    let mut points = epochs_example();
    points[3].energy_saving_pct = f64::NAN;
    points[7].mean_reward = None;
    points[8].mean_reward = Some(f64::NAN);
    for p in points.iter_mut().skip(20) {
        p.temperature_violation_pct = f64::INFINITY;
    }
    let w = epochs::draw(&out.dir, "epochs-gaps", &points).unwrap();
    check(&w, (1200, 700), &["Epoch"]);

    for p in &mut points {
        p.mean_reward = None;
    }
    let w = epochs::draw(&out.dir, "epochs-no-reward", &points).unwrap();
    check(&w, (1200, 700), &["no reward recorded"]);
}

#[test]
fn week_figure() {
    let out = out();
    let s = week_example();
    let w = week::draw(&out.dir, "week", &s).unwrap();
    check(
        &w,
        (1600, 1000),
        &[
            "Zone air (°F)",
            "Outdoor (°F)",
            "kWh per step",
            "Day of the simulated year",
            "9 Jan",
            "Zone 6",
            "comfort band 71–74 °F",
            "safe band 60–90 °F",
            "kWh per 15 min",
        ],
    );
    let mut s = s;
    s.reward = None;
    let w = week::draw(&out.dir, "week-no-reward", &s).unwrap();
    check(&w, (1600, 1000), &["Zone air (°F)"]);
    assert!(
        !std::fs::read_to_string(&w.svg)
            .unwrap()
            .contains("reward per step")
    );
}

#[test]
fn floor_figure() {
    let out = out();
    let plan = FloorPlan::builtin("plan-a").unwrap();
    let temps = mean_temperatures(&week_example(), true);
    assert_eq!(temps.len(), 6);
    assert!(temps.iter().all(|t| (22.0..24.0).contains(t)), "{temps:?}");
    let w = floor::draw(
        &out.dir,
        "floor",
        &plan,
        &temps,
        "Plan A: mean zone air temperature in working hours, 9–15 Jan",
    )
    .unwrap();
    check(
        &w,
        (1200, 700),
        &[
            "x (m, east of the drawing)",
            "Zone 3",
            "°F",
            "Mean zone air (°F)",
            "N",
        ],
    );
    let mut temps = temps;
    temps[2] = f64::NAN;
    let w = floor::draw(
        &out.dir,
        "floor-gap",
        &plan,
        &temps,
        "One zone without data",
    )
    .unwrap();
    check(&w, (1200, 700), &["no data"]);
    let plan_b = FloorPlan::builtin("plan-b").unwrap();
    let temps_b: Vec<f64> = (0..plan_b.zones.len()).map(|i| 20.0 + i as f64).collect();
    let w = floor::draw(&out.dir, "floor-b", &plan_b, &temps_b, "Plan B").unwrap();
    check(&w, (1200, 700), &["y (m, north of the drawing)"]);
}

#[test]
fn compare_figure() {
    let out = out();
    let w = compare::draw(&out.dir, "compare", &compare_example()).unwrap();
    check(
        &w,
        (1200, 700),
        &[
            "Energy saving (%)",
            "Outside band (%)",
            "MARL swarm",
            "27.3 ± 2.4",
        ],
    );
}

/// Ten E:T ratios' saving against violation, both bands.
fn scatter_example() -> Scatter {
    let ratios = [
        (1.0, 1.0),
        (2.0, 1.0),
        (5.0, 1.0),
        (10.0, 1.0),
        (1.0, 2.0),
        (1.0, 5.0),
        (1.0, 10.0),
        (2.0, 2.0),
        (5.0, 5.0),
        (10.0, 10.0),
    ];
    let series = |name: &str, scale: f64| ScatterSeries {
        name: name.into(),
        points: ratios
            .iter()
            .enumerate()
            .map(|(i, (e, t))| {
                let r: f64 = e / t;
                ScatterPoint {
                    label: format!("{e}:{t}"),
                    x: scale * (2.0 + 3.0 * r.ln().max(-2.0) + 2.0) + noise(i as f64).abs(),
                    y: 15.0 + 4.0 * r.ln() + 2.0 * noise(i as f64 + 9.0),
                    x_spread: Some(0.4),
                    y_spread: (i % 3 != 0).then_some(1.2),
                }
            })
            .collect(),
    };
    Scatter {
        title: "Energy-comfort trade-off".into(),
        x_label: "Occupied time outside the band (%)".into(),
        y_label: "HVAC energy saving (%)".into(),
        x_goal: Goal::Min,
        y_goal: Goal::Max,
        series: vec![
            series("outside 71–74 °F", 1.0),
            series("outside 68–77 °F", 0.3),
        ],
    }
}

/// Saving, violation and signal changes over η_S, for two η_T.
fn sweep_example() -> Sweep {
    let panel = |label: &str, f: &dyn Fn(f64, f64) -> f64| SweepPanel {
        y_label: label.into(),
        series: [1.0, 5.0]
            .iter()
            .map(|t| SweepSeries {
                name: format!("eta_t={t}"),
                points: [0.0, 1.0, 3.0, 5.0, 6.0, 7.0, 10.0]
                    .iter()
                    .map(|s| SweepPoint {
                        x: *s,
                        y: f(*s, *t),
                        spread: Some(0.1 * f(*s, *t).abs()),
                    })
                    .collect(),
            })
            .collect(),
    };
    Sweep {
        title: "Signal smoothness".into(),
        x_label: "eta_s".into(),
        panels: vec![
            panel("Saving (%)", &|s, t| 20.0 - s - t),
            panel("Outside 71–74 °F (%)", &|s, t| 3.0 + 0.3 * s + 0.2 * t),
            panel("Signal changes", &|s, t| 4000.0 / (1.0 + s) + 10.0 * t),
        ],
        spread: SpreadStyle::Bars,
    }
}

#[test]
fn pareto_figure() {
    let out = out();
    let w = pareto::draw(&out.dir, "pareto", &scatter_example()).unwrap();
    check(
        &w,
        (1200, 800),
        &[
            "Energy-comfort trade-off",
            "HVAC energy saving (%)",
            "Pareto front",
            "outside 68–77 °F",
            "10:1",
            "better: up and left",
        ],
    );
    // Points that cannot be placed are left out; one placeable point is enough.
    let mut s = scatter_example();
    s.series[0].points[0].x = f64::NAN;
    s.series[1].points.clear();
    let w = pareto::draw(&out.dir, "pareto-gaps", &s).unwrap();
    check(&w, (1200, 800), &["Pareto front"]);
}

#[test]
fn sweep_figure() {
    let out = out();
    let w = sweep::draw(&out.dir, "sweep", &sweep_example()).unwrap();
    check(
        &w,
        (1200, 60 + 3 * 230 + 40),
        &["Signal smoothness", "Signal changes", "eta_t=5", "eta_s"],
    );
    let mut s = sweep_example();
    s.panels[0].series[1].points[2].y = f64::NAN;
    s.panels.truncate(1);
    let w = sweep::draw(&out.dir, "sweep-one", &s).unwrap();
    check(&w, (1200, 60 + 230 + 40), &["Saving (%)"]);
}

/// Over seeds, a band is one shaded polygon per line (split where a value is missing) in
/// place of an error bar at each point.
#[test]
fn sweep_spread_as_bars_or_band() {
    let out = out();
    let count = |w: &Written, tag: &str| {
        std::fs::read_to_string(&w.svg)
            .unwrap()
            .matches(&format!("<{tag} "))
            .count()
    };
    let bars = sweep::draw(&out.dir, "sweep-bars", &sweep_example()).unwrap();
    let band = sweep::draw(
        &out.dir,
        "sweep-band",
        &Sweep {
            spread: SpreadStyle::Band,
            ..sweep_example()
        },
    )
    .unwrap();
    check(&band, (1200, 60 + 3 * 230 + 40), &["Signal smoothness"]);
    // Three panels, two lines each, seven points a line, every point with a spread.
    assert_eq!(
        count(&bars, "polyline") - count(&band, "polyline"),
        3 * 2 * 7
    );
    assert_eq!(count(&band, "polygon") - count(&bars, "polygon"), 3 * 2);
    // A missing value splits its line's band in two; a line without spread has none.
    let banded = || Sweep {
        spread: SpreadStyle::Band,
        ..sweep_example()
    };
    let mut s = banded();
    s.panels[0].series[0].points[3].y = f64::NAN;
    let split = sweep::draw(&out.dir, "sweep-band-split", &s).unwrap();
    assert_eq!(count(&split, "polygon"), count(&band, "polygon") + 1);
    let mut s = banded();
    for p in &mut s.panels[1].series[1].points {
        p.spread = None;
    }
    let one_seed = sweep::draw(&out.dir, "sweep-band-one-seed", &s).unwrap();
    assert_eq!(count(&one_seed, "polygon"), count(&band, "polygon") - 1);
}

/// A parameter over two decades (an η_T scan from 1 to 100) goes on a log axis: its ticks
/// include 2 and 5 near the left, which a linear axis of 0-100 would not label.
#[test]
fn sweep_over_decades_is_logarithmic() {
    let out = out();
    let scan = |xs: &[f64]| Sweep {
        title: "CCR scan".into(),
        x_label: "eta_t".into(),
        panels: vec![SweepPanel {
            y_label: "Outside 71–74 °F (%)".into(),
            series: vec![SweepSeries {
                name: "scan".into(),
                points: xs
                    .iter()
                    .map(|&x| SweepPoint {
                        x,
                        y: 16.0 / x.sqrt(),
                        spread: None,
                    })
                    .collect(),
            }],
        }],
        spread: SpreadStyle::Bars,
    };
    let w = sweep::draw(
        &out.dir,
        "sweep-log",
        &scan(&[1.0, 2.0, 5.0, 10.0, 30.0, 100.0]),
    )
    .unwrap();
    let svg = std::fs::read_to_string(&w.svg).unwrap();
    let labels = |svg: &str| -> Vec<String> {
        ["2", "5", "20", "30", "50", "60", "80"]
            .iter()
            .filter(|t| svg.contains(&format!(">\n{t}\n</text>")))
            .map(|t| t.to_string())
            .collect()
    };
    let log = labels(&svg);
    assert!(
        log.contains(&"2".into()) && log.contains(&"5".into()),
        "{log:?}"
    );
    assert!(
        !log.contains(&"60".into()) && !log.contains(&"80".into()),
        "{log:?}"
    );
    // Epochs 1 to 40 span more than 20 times but are evenly spaced: linear, 30 labelled.
    let epochs: Vec<f64> = (1..=40).map(f64::from).collect();
    let w = sweep::draw(&out.dir, "sweep-epochs", &scan(&epochs)).unwrap();
    let even = labels(&std::fs::read_to_string(&w.svg).unwrap());
    assert!(even.contains(&"30".into()), "{even:?}");
    // The same scan from 10 to 100 spans one decade: linear, 60 and 80 labelled.
    let w = sweep::draw(&out.dir, "sweep-lin", &scan(&[10.0, 30.0, 100.0])).unwrap();
    let lin = labels(&std::fs::read_to_string(&w.svg).unwrap());
    assert!(
        lin.contains(&"60".into()) && lin.contains(&"80".into()),
        "{lin:?}"
    );
}

fn input_error(r: Result<Written, ReportError>, needle: &str) {
    match r {
        Err(e @ ReportError::Input { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains(needle), "{msg:?} lacks {needle:?}");
            assert!(msg.contains(".{png,svg}"), "{msg:?} names no file");
        }
        other => panic!("expected an input error with {needle:?}, got {other:?}"),
    }
}

#[test]
fn bad_week_input_is_an_error() {
    let out = out();
    let good = week_example();

    let mut s = good.clone();
    s.hvac_j.pop();
    input_error(week::draw(&out.dir, "bad", &s), "hvac_j has 671");

    let mut s = good.clone();
    s.zone_temp_c[4].truncate(10);
    input_error(
        week::draw(&out.dir, "bad", &s),
        "\"Zone 5\" has 10 temperatures",
    );

    let mut s = good.clone();
    s.zone_names.clear();
    s.zone_temp_c.clear();
    s.zone_policy_on.clear();
    input_error(week::draw(&out.dir, "bad", &s), "no zones");

    let mut s = good.clone();
    s.zone_policy_on.pop();
    input_error(week::draw(&out.dir, "bad", &s), "5 policy series");

    let mut s = good.clone();
    s.hours[17] = f64::NAN;
    input_error(week::draw(&out.dir, "bad", &s), "hours[17] is NaN");

    let mut s = good.clone();
    s.hours.swap(3, 4);
    input_error(week::draw(&out.dir, "bad", &s), "must not decrease");

    let mut s = good.clone();
    s.reward.as_mut().unwrap().push(0.0);
    input_error(week::draw(&out.dir, "bad", &s), "reward has 673");

    input_error(
        week::draw(&out.dir, "bad", &WeekSeries::default()),
        "no steps",
    );
    input_error(
        week::draw(&out.dir, "a/b", &good),
        "plain, non-empty file name",
    );
    assert!(!out.dir.join("bad.png").exists());

    // Values that are all NaN still draw (as empty panels), never panic.
    let mut s = good;
    for t in s.zone_temp_c.iter_mut().flatten() {
        *t = f64::NAN;
    }
    s.outdoor_c.fill(f64::NAN);
    s.hvac_j.fill(f64::NAN);
    s.reward = Some(vec![f64::NAN; s.hours.len()]);
    let w = week::draw(&out.dir, "week-all-nan", &s).unwrap();
    check_svg(&w.svg, &["Zone air (°F)"]);
    assert!(mean_temperatures(&s, false).iter().all(|t| t.is_nan()));
}

#[test]
fn bad_other_input_is_an_error() {
    let out = out();
    input_error(epochs::draw(&out.dir, "bad", &[]), "no epochs");
    let mut points = epochs_example();
    for p in &mut points {
        p.energy_saving_pct = f64::NAN;
        p.temperature_violation_pct = f64::NAN;
        p.temperature_violation_relaxed_pct = f64::NAN;
        p.humidity_violation_pct = f64::NAN;
    }
    input_error(epochs::draw(&out.dir, "bad", &points), "finite");

    let plan = FloorPlan::builtin("plan-a").unwrap();
    input_error(
        floor::draw(&out.dir, "bad", &plan, &[21.0; 5], "t"),
        "6 zones but 5 mean temperatures",
    );
    input_error(
        floor::draw(&out.dir, "bad", &plan, &[f64::NAN; 6], "t"),
        "finite",
    );
    let mut empty = plan.clone();
    empty.zones.clear();
    input_error(floor::draw(&out.dir, "bad", &empty, &[], "t"), "no zones");

    input_error(compare::draw(&out.dir, "bad", &[]), "no controllers");
    let mut rows = compare_example();
    rows[2].temperature_violation_relaxed_pct = f64::NAN;
    input_error(
        compare::draw(&out.dir, "bad", &rows),
        "\"MARL swarm\": temperature_violation_relaxed_pct is NaN",
    );
    let mut rows = compare_example();
    rows[1].saving_spread = Some(-1.0);
    input_error(compare::draw(&out.dir, "bad", &rows), "saving_spread is -1");

    let mut s = scatter_example();
    for series in &mut s.series {
        for p in &mut series.points {
            p.y = f64::NAN;
        }
    }
    input_error(pareto::draw(&out.dir, "bad", &s), "no point with finite");
    let mut s = scatter_example();
    s.series[1].points[4].x_spread = Some(-0.5);
    input_error(
        pareto::draw(&out.dir, "bad", &s),
        "point \"1:2\": x_spread is -0.5",
    );
    input_error(
        sweep::draw(
            &out.dir,
            "bad",
            &Sweep {
                panels: vec![],
                ..sweep_example()
            },
        ),
        "no panels",
    );
    let mut s = sweep_example();
    for p in &mut s.panels[1].series {
        p.points.clear();
    }
    input_error(
        sweep::draw(&out.dir, "bad", &s),
        "panel \"Outside 71–74 °F (%)\" has no point",
    );
    let mut s = sweep_example();
    s.panels[2].series[0].points[1].spread = Some(f64::NAN);
    input_error(sweep::draw(&out.dir, "bad", &s), "spread is NaN");
    assert!(!out.dir.join("bad.png").exists());
}

#[test]
fn an_unwritable_folder_is_an_error_naming_it() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("not-a-folder");
    std::fs::write(&file, "x").unwrap();
    let err = compare::draw(&file, "c", &compare_example()).unwrap_err();
    assert!(matches!(err, ReportError::CreateDir { .. }), "{err:?}");
    assert!(err.to_string().contains("not-a-folder"), "{err}");
}
