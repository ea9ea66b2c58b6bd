//! `--beside DIR`: the controllers of a `vavswarm compare` folder of the same scenario, drawn
//! on the study's trade-off figure with its points under one Pareto front and listed below
//! its table. It shows where a study's settings stand against the rules and the MPC.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use vavswarm_report::pareto::{Goal, pareto_front};

use super::collect::Row;
use super::file::Study;
use crate::compare::Spread;
use vavswarm_swarm::SwarmFile;

/// What `--beside` and `--beside-controllers` ask for.
#[derive(Debug, Clone)]
pub(super) struct Wanted {
    pub folder: PathBuf,
    /// Only these controllers, by name; empty for all.
    pub controllers: Vec<String>,
}

impl Wanted {
    pub(super) fn new(folder: &Path, controllers: &[String]) -> Wanted {
        Wanted {
            folder: folder.to_path_buf(),
            controllers: controllers.to_vec(),
        }
    }
}

/// The comparison's rows, as `compare.json` has them.
#[derive(Debug, Clone, Serialize)]
pub(super) struct Beside {
    /// The comparison folder, absolute.
    pub folder: PathBuf,
    pub controllers: Vec<Controller>,
}

/// One controller of the comparison: its seeds' mean and half range of each figure.
#[derive(Debug, Clone, Serialize)]
pub(super) struct Controller {
    pub name: String,
    /// The building's schedule, the baseline every saving is against: listed, not drawn.
    pub baseline: bool,
    pub seeds: usize,
    pub saving_pct: Spread,
    pub violation_pct: Spread,
    pub violation_relaxed_pct: Spread,
    pub discomfort_kh: Spread,
}

/// What of a `compare.json` row is read; the rest is ignored.
#[derive(Deserialize)]
struct CompareRow {
    controller: String,
    baseline: bool,
    seeds: usize,
    saving_pct: JsonSpread,
    violation_pct: JsonSpread,
    violation_relaxed_pct: JsonSpread,
    discomfort_kh: JsonSpread,
}

/// A [`Spread`] as JSON writes it: a figure that is not a number is `null`.
#[derive(Deserialize)]
struct JsonSpread {
    mean: Option<f64>,
    half_range: Option<f64>,
}

impl Beside {
    /// The controllers that save against the schedule: what the figure and the fronts show.
    pub(super) fn saving(&self) -> impl Iterator<Item = &Controller> {
        self.controllers.iter().filter(|c| !c.baseline)
    }
}

impl JsonSpread {
    fn spread(&self) -> Spread {
        Spread {
            mean: self.mean.unwrap_or(f64::NAN),
            half_range: self.half_range.unwrap_or(f64::NAN),
        }
    }
}

/// Reads the comparison in `dir` and checks that it ran the scenario every point of the study
/// trains in: a saving is against that scenario's schedule year.
pub(super) fn load(wanted: &Wanted, study: &Study) -> Result<Beside> {
    let folder = vavswarm_run::absolute(&wanted.folder)?;
    let what = || format!("--beside {}", folder.display());
    let json = folder.join("compare.json");
    let text = std::fs::read_to_string(&json).with_context(|| {
        format!(
            "{}: cannot read {}; give a folder `vavswarm compare` wrote",
            what(),
            json.display()
        )
    })?;
    let rows: Vec<CompareRow> = serde_json::from_str(&text)
        .with_context(|| format!("{}: {} is not a comparison table", what(), json.display()))?;
    let ran = folder.join("baseline").join("swarm.toml");
    let theirs = SwarmFile::load(&ran)
        .with_context(|| format!("{}: cannot read its schedule run's swarm file", what()))?
        .scenario;
    // The seeds of a point share its scenario: one task of each is enough.
    for t in study.tasks.iter().filter(|t| t.seed == study.seeds[0]) {
        let ours = toml::from_str::<SwarmFile>(&t.swarm_text)?.scenario;
        if ours != theirs {
            let show = |s: &vavswarm_plant::scenario::Scenario| {
                format!(
                    "{} in {} ({}–{}, {} steps an hour)",
                    s.plan, s.location, s.run_period.begin, s.run_period.end, s.steps_per_hour
                )
            };
            bail!(
                "{}: the comparison ran {}, but point {} of the study trains {}; savings \
                 against different schedule years do not compare",
                what(),
                show(&theirs),
                study.points[t.point].id,
                show(&ours)
            );
        }
    }
    for name in &wanted.controllers {
        if !rows.iter().any(|r| &r.controller == name) {
            let names: Vec<&str> = rows.iter().map(|r| r.controller.as_str()).collect();
            bail!(
                "--beside-controllers: {name:?} is not in {} (it has {})",
                json.display(),
                names.join(", ")
            );
        }
    }
    let controllers = rows
        .iter()
        .filter(|r| wanted.controllers.is_empty() || wanted.controllers.contains(&r.controller))
        .map(|r| Controller {
            name: r.controller.clone(),
            baseline: r.baseline,
            seeds: r.seeds,
            saving_pct: r.saving_pct.spread(),
            violation_pct: r.violation_pct.spread(),
            violation_relaxed_pct: r.violation_relaxed_pct.spread(),
            discomfort_kh: r.discomfort_kh.spread(),
        })
        .collect();
    Ok(Beside {
        folder,
        controllers,
    })
}

/// The names on the front of saving against `band`'s violation, over the study's trained
/// rows and the comparison's controllers together: study points by their label.
fn front_names(
    rows: &[(&str, &Row)],
    beside: &Beside,
    band: fn(&Row) -> f64,
    theirs: fn(&Controller) -> f64,
) -> Vec<String> {
    let mut names: Vec<String> = rows.iter().map(|(l, _)| (*l).to_string()).collect();
    let mut points: Vec<(f64, f64)> = rows
        .iter()
        .map(|(_, r)| (band(r), r.saving_pct.mean))
        .collect();
    for c in beside.saving() {
        names.push(c.name.clone());
        points.push((theirs(c), c.saving_pct.mean));
    }
    pareto_front(&points, Goal::Min, Goal::Max)
        .into_iter()
        .zip(names)
        .filter_map(|(on, name)| on.then_some(name))
        .collect()
}

/// The Markdown below the study's table: the comparison's rows, and each band's front over
/// them and the study's trained points (`rows`, with their labels).
pub(super) fn markdown(beside: &Beside, rows: &[(&str, &Row)]) -> String {
    let mut t = format!(
        "\nBeside them, the comparison in {} (frozen controllers of the same scenario):\n\n\
         | controller | seeds | saving % | outside 71-74 °F % | outside 68-77 °F % | K·h per zone |\n\
         |---|---:|---:|---:|---:|---:|\n",
        beside.folder.display()
    );
    for c in &beside.controllers {
        t.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            c.name,
            c.seeds,
            if c.baseline {
                "-".into()
            } else {
                c.saving_pct.show(2)
            },
            c.violation_pct.show(2),
            c.violation_relaxed_pct.show(2),
            c.discomfort_kh.show(1)
        ));
    }
    let strict = front_names(
        rows,
        beside,
        |r| r.violation_pct.mean,
        |c| c.violation_pct.mean,
    );
    let relaxed = front_names(
        rows,
        beside,
        |r| r.violation_relaxed_pct.mean,
        |c| c.violation_relaxed_pct.mean,
    );
    t.push_str(&format!(
        "\nOn the front of saving against the time outside 71-74 °F, the study's points and \
         these together (the schedule aside, as the baseline): {}.\nAgainst the time outside \
         68-77 °F: {}.\n",
        strict.join(", "),
        relaxed.join(", ")
    ));
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A comparison folder in `dir` whose schedule ran in `location`: the schedule and one
    /// rule, as `compare.json` writes them.
    fn comparison(dir: &Path, location: &str) -> PathBuf {
        let folder = dir.join(format!("cmp-{location}"));
        std::fs::create_dir_all(folder.join("baseline")).unwrap();
        std::fs::write(
            folder.join("baseline/swarm.toml"),
            format!("name = \"c\"\n[scenario]\nplan = \"plan-a\"\nlocation = \"{location}\"\n"),
        )
        .unwrap();
        let spread = |m: &str| format!("{{\"mean\":{m},\"half_range\":0.0}}");
        let row = |name: &str, baseline: bool, saving: &str| {
            format!(
                "{{\"controller\":\"{name}\",\"kind\":\"schedule\",\"baseline\":{baseline},\
                 \"seeds\":1,\"saving_pct\":{},\"violation_pct\":{},\
                 \"violation_relaxed_pct\":{},\"discomfort_kh\":{},\"runs\":[]}}",
                spread(saving),
                spread("2.5"),
                spread("0.0"),
                spread("0.7")
            )
        };
        std::fs::write(
            folder.join("compare.json"),
            format!(
                "[{},{}]",
                row("schedule", true, "null"),
                row("optimal-start", false, "25.85")
            ),
        )
        .unwrap();
        folder
    }

    #[test]
    fn a_comparison_of_the_points_scenario_is_read_and_another_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("base.toml"),
            "name = \"b\"\n[scenario]\nplan = \"plan-a\"\n[controller]\nkind = \"dqn\"\n",
        )
        .unwrap();
        let file = dir.path().join("s.toml");
        std::fs::write(
            &file,
            "base = \"base.toml\"\nseeds = [1]\nepochs = 1\n[grid]\n\"controller.reward.eta_s\" = [1, 2]\n",
        )
        .unwrap();
        let study = Study::load(&file).unwrap();

        let all = |folder: PathBuf| Wanted::new(&folder, &[]);
        let greenville = comparison(dir.path(), "greenville");
        let b = load(&all(greenville.clone()), &study).unwrap();
        let names: Vec<&str> = b.controllers.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["schedule", "optimal-start"]);
        assert!(b.controllers[0].baseline && b.controllers[0].saving_pct.mean.is_nan());
        assert_eq!(b.controllers[1].saving_pct.mean, 25.85);
        let saving: Vec<&str> = b.saving().map(|c| c.name.as_str()).collect();
        assert_eq!(saving, ["optimal-start"]);
        let only = Wanted::new(&greenville, &["optimal-start".into()]);
        let b = load(&only, &study).unwrap();
        assert_eq!(b.controllers.len(), 1);
        let typo = Wanted::new(&greenville, &["optimal_start".into()]);
        let err = format!("{:#}", load(&typo, &study).unwrap_err());
        assert!(
            err.contains("\"optimal_start\" is not in") && err.contains("schedule, optimal-start"),
            "{err}"
        );

        let err = format!(
            "{:#}",
            load(&all(comparison(dir.path(), "phoenix")), &study).unwrap_err()
        );
        assert!(
            err.contains("ran plan-a in phoenix") && err.contains("trains plan-a in greenville"),
            "{err}"
        );
        let err = format!(
            "{:#}",
            load(&all(dir.path().to_path_buf()), &study).unwrap_err()
        );
        assert!(err.contains("compare.json"), "{err}");
    }
}
