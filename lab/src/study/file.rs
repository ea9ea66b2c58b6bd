//! The study file (docs/studies.md): a base swarm file, the points (a grid of fields by their
//! path in the swarm file, a list of points, or both), seeds, epochs, the locations to
//! evaluate on, and the paper's figures per point. [`Study::load`] reads and checks it and
//! expands every point x seed into the swarm file it runs, so a bad field or path is an
//! error before anything runs.

use std::collections::BTreeSet;
use std::fmt;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
use toml::Value;

use vavswarm_swarm::SwarmFile;

/// The study file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyText {
    /// A short name (default: the file's stem): the default folder and the Slurm job's name.
    #[serde(default)]
    name: Option<String>,
    /// The swarm file every point starts from, relative to the study file's folder.
    base: PathBuf,
    /// Fields and their values; the points are every combination.
    #[serde(default)]
    grid: Option<toml::Table>,
    /// Points as lists of field = value, each combined with every combination of the grid.
    #[serde(default)]
    points: Option<Vec<toml::Table>>,
    #[serde(default)]
    seeds: Seeds,
    #[serde(default = "default_epochs")]
    epochs: u32,
    /// Locations to evaluate each trained policy on, besides the training one.
    #[serde(default)]
    locations: Vec<String>,
    /// The paper's figures, one row per point (and location).
    #[serde(default)]
    paper: Vec<PaperRow>,
    /// Operating points picked from the points by their comfort compliance.
    #[serde(default)]
    operating_points: Vec<OperatingPoint>,
}

/// An operating point the paper reports by its comfort compliance ratio ("Ours @ 99 % CCR"):
/// the study's point whose CCR at the training location (100 minus the mean occupied time
/// outside 71–74 °F over seeds) is nearest `ccr_pct`, with the paper's figures beside it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct OperatingPoint {
    /// The CCR aimed at, %.
    pub ccr_pct: f64,
    /// The paper's name for the row.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub saving_pct: Option<f64>,
    /// Occupied time outside 71–74 °F, %.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub violation_pct: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub humidity_violation_pct: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signal_changes: Option<f64>,
}

fn default_epochs() -> u32 {
    5
}

/// The controller seeds each point runs with: a count `n` (seeds 1 to n) or a list.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Seeds(Vec<u64>);

impl Default for Seeds {
    fn default() -> Self {
        Seeds(vec![1])
    }
}

impl<'de> Deserialize<'de> for Seeds {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct SeedsVisitor;
        impl<'de> Visitor<'de> for SeedsVisitor {
            type Value = Seeds;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "a count of seeds (3 runs seeds 1, 2 and 3) or a list of seeds, e.g. [1, 7]",
                )
            }
            fn visit_i64<E: de::Error>(self, n: i64) -> Result<Seeds, E> {
                if !(1..=1000).contains(&n) {
                    return Err(E::custom(format!(
                        "{n} seeds: give between 1 and 1000, or a list of seeds"
                    )));
                }
                Ok(Seeds((1..=n as u64).collect()))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Seeds, A::Error> {
                let mut seeds = Vec::new();
                while let Some(seed) = seq.next_element::<u64>()? {
                    if seeds.contains(&seed) {
                        return Err(de::Error::custom(format!("seed {seed} is listed twice")));
                    }
                    seeds.push(seed);
                }
                if seeds.is_empty() {
                    return Err(de::Error::custom("no seeds: give at least one"));
                }
                Ok(Seeds(seeds))
            }
        }
        deserializer.deserialize_any(SeedsVisitor)
    }
}

/// The paper's figures for one point of the study, shown beside ours.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct PaperRow {
    /// The id of the study's point, e.g. `eta_e=5,eta_t=1`.
    pub point: String,
    /// The evaluation location the figures are for (default: the training location).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub location: Option<String>,
    /// The paper's name for the row, e.g. `5:1`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub saving_pct: Option<f64>,
    /// Occupied time outside 71–74 °F, %.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub violation_pct: Option<f64>,
    /// Occupied time outside 68–77 °F, %.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub violation_relaxed_pct: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub humidity_violation_pct: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signal_changes: Option<f64>,
    /// Discomfort, K·h per zone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub discomfort_kh: Option<f64>,
    /// HVAC electricity of the year, MJ.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hvac_mj: Option<f64>,
    /// The paper's T_offset, °F (ours: the mean distance of the violating steps from
    /// 71–74 °F).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset_f: Option<f64>,
    /// The paper's T_var (ours: the mean variance of the zone temperatures, °F²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variance_f2: Option<f64>,
    /// Outdoor dry-bulb over the run: mean, maximum, minimum, °F.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outdoor_mean_f: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outdoor_max_f: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outdoor_min_f: Option<f64>,
    /// Mean outdoor relative humidity, %.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outdoor_rh_pct: Option<f64>,
}

/// One point of the study: the fields it sets.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Point {
    /// Stable and readable, e.g. `eta_e=5,eta_t=1`; the point's folder.
    pub id: String,
    /// `(path, value)` in the order of [`Study::paths`].
    pub values: Vec<(String, Value)>,
    /// The location it trains in (its swarm file's `scenario.location`).
    pub trained_in: String,
}

/// One point x seed: what one local job or one Slurm array task runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// Its place in the study's list (the Slurm array index).
    pub index: usize,
    /// Index into `Study::points`.
    pub point: usize,
    pub seed: u64,
    /// The swarm file it trains and evaluates, as written into its folder.
    pub swarm_text: String,
}

/// A checked study, every point x seed expanded.
#[derive(Debug, Clone)]
pub struct Study {
    pub name: String,
    /// The study file, absolute.
    pub file: PathBuf,
    /// Every path some point sets, in id order.
    pub paths: Vec<String>,
    pub(crate) points: Vec<Point>,
    pub seeds: Vec<u64>,
    pub epochs: u32,
    /// Where each policy is evaluated besides its training location.
    pub locations: Vec<String>,
    pub(crate) paper: Vec<PaperRow>,
    pub(crate) operating_points: Vec<OperatingPoint>,
    /// Point-major: task `p * seeds + s` is point `p` with seed `s`.
    pub tasks: Vec<Task>,
    /// `Some(n)` when only the file's first `n` seeds run (`--seeds n`).
    pub first_seeds: Option<usize>,
}

/// Longest point id: it is a folder name.
const MAX_ID: usize = 200;

impl Study {
    /// Reads, checks and expands the study file at `path`.
    pub fn load(path: &Path) -> Result<Study> {
        let file =
            std::path::absolute(path).with_context(|| format!("bad path {}", path.display()))?;
        let text = std::fs::read_to_string(&file)
            .with_context(|| format!("cannot read the study file {}", file.display()))?;
        Study::parse(&text, &file)
            .with_context(|| format!("{} is not a valid study file", file.display()))
    }

    /// Checks and expands the study file `text`, read from `file` (absolute).
    pub(super) fn parse(text: &str, file: &Path) -> Result<Study> {
        let raw: StudyText = toml::from_str(text)?;
        let name = match &raw.name {
            Some(name) => name.clone(),
            None => file
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
        };
        if !vavswarm_proto::keys::valid_chunk(&name) {
            bail!("name: {name:?} must be 1-64 letters, digits, '-', '_' or '.'");
        }
        if raw.epochs == 0 {
            bail!("epochs: 0; a study trains each point for at least one epoch");
        }
        let folder = file.parent().unwrap_or(Path::new("."));
        let base = folder.join(&raw.base);
        let base_text = std::fs::read_to_string(&base).map_err(|e| {
            anyhow!(
                "base: cannot read the swarm file {} ({e}); the path is relative to the study file's folder",
                base.display()
            )
        })?;
        let base_table: toml::Table = base_text
            .parse()
            .with_context(|| format!("base: {} is not TOML", base.display()))?;

        let grid = match &raw.grid {
            Some(g) => {
                let axes = grid_axes(g)?;
                if axes.is_empty() {
                    bail!(
                        "grid: no fields; give at least one, e.g. \"controller.reward.eta_e\" = [1, 5], or leave [grid] out"
                    );
                }
                axes
            }
            None => Vec::new(),
        };
        let listed = match &raw.points {
            Some(p) if p.is_empty() => {
                bail!("points: an empty list; give at least one point, or leave points out")
            }
            None => vec![Vec::new()],
            Some(points) => points
                .iter()
                .enumerate()
                .map(|(i, t)| {
                    let mut fields = Vec::new();
                    flatten(t, "", &mut fields);
                    if fields.is_empty() {
                        bail!("points[{i}]: sets no field; give at least one path = value");
                    }
                    for (path, _) in &fields {
                        check_path(path).map_err(|e| anyhow!("points[{i}]: {e}"))?;
                        if grid.iter().any(|(p, _)| p == path) {
                            bail!("points[{i}]: {path:?} is also in [grid]; set it in one of them");
                        }
                    }
                    Ok(fields)
                })
                .collect::<Result<Vec<_>>>()?,
        };
        let mut points = expand(&grid, &listed)?;
        let paths = paths_of(&points);
        name_points(&mut points, &paths)?;
        let locations = locations(&raw.locations)?;

        let seeds = raw.seeds.0;
        let mut tasks = Vec::new();
        for (p, point) in points.iter_mut().enumerate() {
            for &seed in &seeds {
                let swarm = expand_task(&base_table, &base, point, seed)?;
                // Seeds change only the seed: every task of a point trains in one place.
                point.trained_in = swarm.scenario.location.clone();
                let swarm_text = toml::to_string_pretty(&swarm)?;
                check_kept(&swarm_text, point)?;
                tasks.push(Task {
                    index: tasks.len(),
                    point: p,
                    seed,
                    swarm_text,
                });
            }
        }
        let study = Study {
            name,
            file: file.to_path_buf(),
            paths,
            points,
            seeds,
            epochs: raw.epochs,
            locations,
            paper: raw.paper,
            operating_points: raw.operating_points,
            tasks,
            first_seeds: None,
        };
        study.check_paper()?;
        study.check_operating_points()?;
        Ok(study)
    }

    /// Keeps only the first `n` of the file's seeds (`vavswarm study --seeds N`): a first
    /// look with fewer seeds, whose task folders the full study later reuses. The tasks are
    /// numbered again, point-major, so `--task i` with the same `--seeds` is the same task.
    pub(super) fn keep_first_seeds(&mut self, n: usize) -> Result<()> {
        if n == 0 || n > self.seeds.len() {
            bail!(
                "--seeds {n}: the study file runs {}; give between 1 and {}",
                crate::study::count(self.seeds.len(), "seed"),
                self.seeds.len()
            );
        }
        self.seeds.truncate(n);
        self.first_seeds = Some(n);
        let kept = &self.seeds;
        self.tasks.retain(|t| kept.contains(&t.seed));
        for (index, task) in self.tasks.iter_mut().enumerate() {
            task.index = index;
        }
        Ok(())
    }

    /// The task folder: `<out>/<point id>/seed-<seed>`.
    pub(super) fn task_dir(&self, out: &Path, task: &Task) -> PathBuf {
        out.join(&self.points[task.point].id)
            .join(format!("seed-{}", task.seed))
    }

    /// Where `point`'s policies are evaluated: its training location, then the study's
    /// others.
    pub(super) fn locations_of(&self, point: &Point) -> Vec<String> {
        let mut all = vec![point.trained_in.clone()];
        all.extend(
            self.locations
                .iter()
                .filter(|l| **l != point.trained_in)
                .cloned(),
        );
        all
    }

    /// The training location all points share, if they do.
    pub(super) fn common_training_location(&self) -> Option<&str> {
        let first = self.points.first()?.trained_in.as_str();
        self.points
            .iter()
            .all(|p| p.trained_in == first)
            .then_some(first)
    }

    fn check_paper(&self) -> Result<()> {
        let mut seen = BTreeSet::new();
        for (i, row) in self.paper.iter().enumerate() {
            let Some(point) = self.points.iter().find(|p| p.id == row.point) else {
                let ids: Vec<&str> = self.points.iter().map(|p| p.id.as_str()).collect();
                bail!(
                    "paper[{i}].point: {:?} is not a point of this study (its points: {})",
                    row.point,
                    ids.join("; ")
                );
            };
            let location = row.location.as_deref().unwrap_or(&point.trained_in);
            let evaluated = self.locations_of(point);
            if !evaluated.iter().any(|l| l == location) {
                bail!(
                    "paper[{i}].location: {location:?} is not where point {} is evaluated ({})",
                    row.point,
                    evaluated.join(", ")
                );
            }
            if !seen.insert((row.point.clone(), location.to_string())) {
                bail!(
                    "paper[{i}]: a second row for point {:?} in {location}",
                    row.point
                );
            }
        }
        Ok(())
    }

    fn check_operating_points(&self) -> Result<()> {
        for (i, op) in self.operating_points.iter().enumerate() {
            if !(op.ccr_pct > 0.0 && op.ccr_pct <= 100.0) {
                bail!(
                    "operating_points[{i}].ccr_pct: {} is no compliance ratio; give a percentage in (0, 100]",
                    op.ccr_pct
                );
            }
            if self.operating_points[..i]
                .iter()
                .any(|o| o.ccr_pct == op.ccr_pct)
            {
                bail!(
                    "operating_points[{i}].ccr_pct: {} is listed twice",
                    op.ccr_pct
                );
            }
        }
        if !self.operating_points.is_empty() && self.points.len() < 2 {
            bail!(
                "operating_points: the study has one point, nothing to choose from; give a grid (e.g. of controller.reward.eta_t)"
            );
        }
        Ok(())
    }

    /// The paper's row for `point` in `location`, if the study gives one.
    pub(super) fn paper_row(&self, point: &Point, location: &str) -> Option<&PaperRow> {
        self.paper.iter().find(|r| {
            r.point == point.id && r.location.as_deref().unwrap_or(&point.trained_in) == location
        })
    }
}

/// The grid's fields and their values, each checked.
fn grid_axes(grid: &toml::Table) -> Result<Vec<(String, Vec<Value>)>> {
    let mut fields = Vec::new();
    flatten(grid, "", &mut fields);
    fields
        .into_iter()
        .map(|(path, values)| {
            check_path(&path).map_err(|e| anyhow!("grid: {e}"))?;
            match values {
                Value::Array(values) if !values.is_empty() => Ok((path, values)),
                Value::Array(_) => bail!("grid.{path:?}: no values; give at least one"),
                other => bail!(
                    "grid.{path:?}: {other} is one value; give a list of them, e.g. [{other}]"
                ),
            }
        })
        .collect()
}

/// The fields of a points or grid table, by path. A quoted key with dots
/// (`"controller.reward.eta_e" = 5`) is a whole path and its value is set as it is, a
/// table included; an unquoted one (`controller.reward.eta_e = 5`) is TOML's nesting,
/// followed down to the values.
fn flatten(table: &toml::Table, prefix: &str, out: &mut Vec<(String, Value)>) {
    for (key, value) in table {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        match value {
            Value::Table(inner) if !key.contains('.') => flatten(inner, &path, out),
            _ => out.push((path, value.clone())),
        }
    }
}

/// A path is dot-separated non-empty names.
fn check_path(path: &str) -> Result<(), String> {
    if path.split('.').any(str::is_empty) {
        return Err(format!(
            "{path:?} is not a field path (names separated by single dots, e.g. controller.reward.eta_e)"
        ));
    }
    Ok(())
}

/// Every combination of the grid's values with every listed point, the grid's fields in the
/// order of their paths (a TOML table keeps none: `scenario.location` before `scenario.plan`),
/// the first varying slowest.
fn expand(grid: &[(String, Vec<Value>)], listed: &[Vec<(String, Value)>]) -> Result<Vec<Point>> {
    let mut combos: Vec<Vec<(String, Value)>> = vec![Vec::new()];
    for (path, values) in grid {
        combos = combos
            .into_iter()
            .flat_map(|combo| {
                values.iter().map(move |v| {
                    let mut c = combo.clone();
                    c.push((path.clone(), v.clone()));
                    c
                })
            })
            .collect();
    }
    let mut points = Vec::new();
    for fields in listed {
        for combo in &combos {
            let mut values = fields.clone();
            values.extend(combo.iter().cloned());
            points.push(Point {
                id: String::new(),
                values,
                trained_in: String::new(),
            });
        }
    }
    if points.len() > 100_000 {
        bail!(
            "grid: {} points is more than a study should hold; split it",
            points.len()
        );
    }
    Ok(points)
}

/// The paths the points set, in order of first appearance.
fn paths_of(points: &[Point]) -> Vec<String> {
    let mut paths: Vec<String> = Vec::new();
    for p in points {
        for (path, _) in &p.values {
            if !paths.contains(path) {
                paths.push(path.clone());
            }
        }
    }
    paths
}

/// The shortest tail of each path's names that no other path ends with: `eta_e` for
/// `controller.reward.eta_e`, `learner.seed` and `mpc.seed` when both seeds vary.
pub(super) fn labels(paths: &[String]) -> Vec<String> {
    let tail = |path: &str, k: usize| {
        let names: Vec<&str> = path.split('.').collect();
        names[names.len().saturating_sub(k)..].join(".")
    };
    paths
        .iter()
        .map(|path| {
            let depth = path.split('.').count();
            (1..=depth)
                .map(|k| tail(path, k))
                .find(|label| {
                    paths
                        .iter()
                        .filter(|other| *other != path)
                        .all(|other| tail(other, label.split('.').count()) != *label)
                })
                .unwrap_or_else(|| path.clone())
        })
        .collect()
}

/// A value as it reads in a point id: `5` for 5.0, `128_128` for [128, 128].
pub(super) fn show_value(value: &Value) -> String {
    match value {
        Value::String(s) => s.clone(),
        Value::Integer(i) => i.to_string(),
        Value::Float(f) if f.fract() == 0.0 && f.abs() < 1e15 => format!("{}", *f as i64),
        Value::Float(f) => format!("{f}"),
        Value::Boolean(b) => b.to_string(),
        Value::Datetime(d) => d.to_string(),
        Value::Array(items) => items.iter().map(show_value).collect::<Vec<_>>().join("_"),
        Value::Table(t) => t
            .iter()
            .map(|(k, v)| format!("{k}-{}", show_value(v)))
            .collect::<Vec<_>>()
            .join("_"),
    }
}

/// Only characters that are safe in a folder name and a shell word.
fn folder_safe(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._+-=".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Gives each point its id, `label=value` joined by commas (`base` for a point that sets
/// nothing); two points with one id are an error.
fn name_points(points: &mut [Point], paths: &[String]) -> Result<()> {
    let labels = labels(paths);
    for p in points.iter_mut() {
        // The id lists the fields in the study's path order, whatever order a point gave.
        p.values
            .sort_by_key(|(path, _)| paths.iter().position(|q| q == path));
        let parts: Vec<String> = p
            .values
            .iter()
            .map(|(path, v)| {
                let label = &labels[paths.iter().position(|q| q == path).unwrap_or(0)];
                folder_safe(&format!("{label}={}", show_value(v)))
            })
            .collect();
        p.id = if parts.is_empty() {
            "base".into()
        } else {
            parts.join(",")
        };
        if p.id.len() > MAX_ID {
            bail!(
                "points: the id {:?} is longer than {MAX_ID} characters (it names a folder); vary fewer fields at once",
                p.id
            );
        }
    }
    for (i, p) in points.iter().enumerate() {
        if let Some(j) = points[..i].iter().position(|q| q.id == p.id) {
            bail!(
                "points: point {} and point {} are both {:?}; give each point different values",
                j + 1,
                i + 1,
                p.id
            );
        }
    }
    Ok(())
}

/// Sets `value` at `path` in `root`, making the sections on the way; a number in the path
/// indexes a list (`compare.0.name`).
pub(super) fn set_path(root: &mut Value, path: &str, value: Value) -> Result<(), String> {
    let names: Vec<&str> = path.split('.').collect();
    let mut here = root;
    for (k, name) in names.iter().enumerate() {
        let last = k + 1 == names.len();
        here = match here {
            Value::Table(t) => {
                if last {
                    t.insert((*name).to_string(), value);
                    return Ok(());
                }
                t.entry((*name).to_string())
                    .or_insert_with(|| Value::Table(toml::Table::new()))
            }
            Value::Array(items) => {
                let index: usize = name.parse().map_err(|_| {
                    format!(
                        "{path}: {} is a list; index it with a number, not {name:?}",
                        names[..k].join(".")
                    )
                })?;
                let len = items.len();
                let item = items.get_mut(index).ok_or_else(|| {
                    format!(
                        "{path}: {} has {len} entries, no entry {index}",
                        names[..k].join(".")
                    )
                })?;
                if last {
                    *item = value;
                    return Ok(());
                }
                item
            }
            other => {
                return Err(format!(
                    "{path}: {} is the value {other}, not a section",
                    names[..k].join(".")
                ));
            }
        };
    }
    Ok(())
}

/// The value at `path` in `root`, if there is one.
fn get_path<'a>(root: &'a Value, path: &str) -> Option<&'a Value> {
    path.split('.').try_fold(root, |here, name| match here {
        Value::Table(t) => t.get(name),
        Value::Array(items) => items.get(name.parse::<usize>().ok()?),
        _ => None,
    })
}

/// The swarm file of `point` with `seed`: the base with the point's values set, checked as a
/// swarm file, its controller's seed set.
fn expand_task(
    base: &toml::Table,
    base_file: &Path,
    point: &Point,
    seed: u64,
) -> Result<SwarmFile> {
    let mut doc = Value::Table(base.clone());
    for (path, value) in &point.values {
        set_path(&mut doc, path, value.clone()).map_err(|e| anyhow!("point {}: {e}", point.id))?;
    }
    let sets = || {
        point
            .values
            .iter()
            .map(|(p, v)| format!("{p} = {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let text = toml::to_string(&doc)?;
    let mut swarm: SwarmFile = toml::from_str(&text).map_err(|e| {
        anyhow!(
            "point {}: the base with {} is not a valid swarm file: {}",
            point.id,
            sets(),
            e.message()
        )
    })?;
    // Its relative paths as the base's folder reads them: the task's copy lives elsewhere.
    swarm.resolve_relative_to(base_file)?;
    swarm.validate().map_err(|e| {
        anyhow!(
            "point {}: the base with {} is not a valid swarm file: {e:#}",
            point.id,
            sets()
        )
    })?;
    if !swarm.controller.spec.learns() {
        bail!(
            "point {}: controller.kind is {:?}, which does not learn; a study trains every point: use dqn, maddpg or mpc",
            point.id,
            swarm.controller.spec.kind()
        );
    }
    swarm.controller.spec.set_seed(seed);
    Ok(swarm)
}

/// Every path the point sets must survive as a field of the swarm file: a path no section
/// has (and no section rejects) would otherwise be ignored.
fn check_kept(swarm_text: &str, point: &Point) -> Result<()> {
    let doc = Value::Table(swarm_text.parse()?);
    for (path, _) in &point.values {
        if get_path(&doc, path).is_none() {
            bail!(
                "point {}: {path} is no field of a swarm file (nothing reads it); check its spelling",
                point.id
            );
        }
    }
    Ok(())
}

/// The study's evaluation locations, each a shipped location or a weather file.
fn locations(listed: &[String]) -> Result<Vec<String>> {
    for (i, location) in listed.iter().enumerate() {
        if listed[..i].contains(location) {
            bail!("locations: {location:?} is listed twice");
        }
        vavswarm_plant::model::Weather::resolve(location)
            .map_err(|e| anyhow!("locations[{i}]: {e}"))?;
    }
    Ok(listed.to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A study file `text` beside a base swarm file `base`, in a temporary folder.
    fn study(base: &str, text: &str) -> Result<Study> {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("base.toml"), base).unwrap();
        let file = dir.path().join("s.toml");
        std::fs::write(&file, text).unwrap();
        Study::load(&file)
    }

    const DQN: &str = "name = \"b\"\n[controller]\nkind = \"dqn\"\n";

    fn ok(text: &str) -> Study {
        study(DQN, text).unwrap_or_else(|e| panic!("{text}\n-> {e:#}"))
    }

    fn bad(text: &str, needle: &str) {
        let err = match study(DQN, text) {
            Ok(_) => panic!("{text} was accepted"),
            Err(e) => format!("{e:#}"),
        };
        assert!(err.contains(needle), "{text}\n-> {err}\nlacks {needle:?}");
    }

    /// The DQN settings of a task's swarm file.
    fn dqn(swarm: &SwarmFile) -> vavswarm_agents::DqnConfig {
        match &swarm.controller.spec {
            vavswarm_swarm::controllers::ControllerSpec::Dqn(c) => c.clone(),
            other => panic!("not a DQN: {other:?}"),
        }
    }

    fn ids(s: &Study) -> Vec<&str> {
        s.points.iter().map(|p| p.id.as_str()).collect()
    }

    #[test]
    fn a_grid_is_the_product_of_its_fields() {
        let s = ok(r#"
base = "base.toml"
seeds = [1]
[grid]
"controller.reward.eta_e" = [1, 2.5]
"controller.reward.eta_t" = [1.0, 5, 10]
"#);
        assert_eq!(
            ids(&s),
            [
                "eta_e=1,eta_t=1",
                "eta_e=1,eta_t=5",
                "eta_e=1,eta_t=10",
                "eta_e=2.5,eta_t=1",
                "eta_e=2.5,eta_t=5",
                "eta_e=2.5,eta_t=10"
            ]
        );
        assert_eq!(s.tasks.len(), 6);
        let swarm: SwarmFile = toml::from_str(&s.tasks[5].swarm_text).unwrap();
        let reward = dqn(&swarm).reward;
        assert_eq!((reward.eta_e, reward.eta_t), (2.5, 10.0));
        // Unquoted dotted keys nest, and mean the same paths.
        let nested = ok(r#"
base = "base.toml"
[grid]
controller.reward.eta_e = [1, 2.5]
controller.reward.eta_t = [1.0, 5, 10]
"#);
        assert_eq!(ids(&nested), ids(&s));
        assert_eq!(nested.tasks, s.tasks);
    }

    #[test]
    fn listed_points_keep_their_order_and_combine_with_the_grid() {
        let s = ok(r#"
base = "base.toml"
[[points]]
"controller.reward.eta_e" = 10
"controller.reward.eta_t" = 1
[[points]]
"controller.reward.eta_t" = 2
"controller.reward.eta_e" = 1
"#);
        assert_eq!(ids(&s), ["eta_e=10,eta_t=1", "eta_e=1,eta_t=2"]);
        let s = ok(r#"
base = "base.toml"
grid = { "controller.reward.eta_s" = [0, 6] }
[[points]]
"controller.reward.eta_e" = 10
[[points]]
"controller.reward.eta_e" = 1
"#);
        assert_eq!(
            ids(&s),
            [
                "eta_e=10,eta_s=0",
                "eta_e=10,eta_s=6",
                "eta_e=1,eta_s=0",
                "eta_e=1,eta_s=6"
            ]
        );
        // No grid and no points: the base itself.
        assert_eq!(ids(&ok("base = \"base.toml\"\n")), ["base"]);
    }

    #[test]
    fn seeds_are_a_count_or_a_list_and_set_the_controllers_seed() {
        let s = ok("base = \"base.toml\"\nseeds = 3\n");
        assert_eq!(s.seeds, [1, 2, 3]);
        let s = ok(r#"
base = "base.toml"
seeds = [7, 2]
grid = { "controller.reward.eta_e" = [1, 5] }
"#);
        let runs: Vec<(usize, u64)> = s.tasks.iter().map(|t| (t.point, t.seed)).collect();
        assert_eq!(runs, [(0, 7), (0, 2), (1, 7), (1, 2)]);
        for t in &s.tasks {
            assert_eq!(t.index, t.point * 2 + usize::from(t.seed == 2));
            let swarm: SwarmFile = toml::from_str(&t.swarm_text).unwrap();
            assert_eq!(dqn(&swarm).learner.seed, t.seed);
        }
        assert_eq!(ok("base = \"base.toml\"\n").seeds, [1]);
        bad("base = \"base.toml\"\nseeds = []\n", "no seeds");
        bad(
            "base = \"base.toml\"\nseeds = [1, 1]\n",
            "seed 1 is listed twice",
        );
        bad("base = \"base.toml\"\nseeds = 0\n", "0 seeds");
        bad(
            "base = \"base.toml\"\nseeds = \"all\"\n",
            "a count of seeds",
        );
    }

    #[test]
    fn first_seeds_keeps_the_first_and_numbers_the_tasks_again() {
        let text = r#"
base = "base.toml"
seeds = [7, 2, 9]
grid = { "controller.reward.eta_e" = [1, 5] }
"#;
        let full = ok(text);
        let mut first = ok(text);
        first.keep_first_seeds(2).unwrap();
        assert_eq!(first.seeds, [7, 2]);
        assert_eq!(first.first_seeds, Some(2));
        let runs: Vec<(usize, usize, u64)> = first
            .tasks
            .iter()
            .map(|t| (t.index, t.point, t.seed))
            .collect();
        assert_eq!(runs, [(0, 0, 7), (1, 0, 2), (2, 1, 7), (3, 1, 2)]);
        // Each kept task is the full study's task of that point and seed, in the same folder.
        for t in &first.tasks {
            let same = full
                .tasks
                .iter()
                .find(|f| f.point == t.point && f.seed == t.seed)
                .unwrap();
            assert_eq!(t.swarm_text, same.swarm_text);
            let out = Path::new("/s");
            assert_eq!(first.task_dir(out, t), full.task_dir(out, same));
        }
        for n in [0, 4] {
            let err = ok(text).keep_first_seeds(n).unwrap_err().to_string();
            assert!(
                err.contains(&format!("--seeds {n}")) && err.contains("3 seeds"),
                "{err}"
            );
        }
    }

    #[test]
    fn bad_fields_are_named() {
        bad(
            "base = \"nowhere.toml\"\n",
            "base: cannot read the swarm file",
        );
        bad("bse = \"base.toml\"\n", "bse");
        bad("base = \"base.toml\"\nepochs = 0\n", "epochs: 0");
        bad("base = \"base.toml\"\nname = \"a b\"\n", "name: \"a b\"");
        bad(
            "base = \"base.toml\"\ngrid = { \"controller.reward.eta_e\" = 5 }\n",
            "grid.\"controller.reward.eta_e\": 5 is one value",
        );
        bad(
            "base = \"base.toml\"\ngrid = { \"controller.reward.eta_e\" = [] }\n",
            "no values",
        );
        bad(
            "base = \"base.toml\"\ngrid = { \"controller..eta_e\" = [1] }\n",
            "is not a field path",
        );
        bad(
            "base = \"base.toml\"\nlocations = [\"atlantis\"]\n",
            "locations[0]",
        );
        bad(
            "base = \"base.toml\"\nlocations = [\"phoenix\", \"phoenix\"]\n",
            "\"phoenix\" is listed twice",
        );
        bad(
            "base = \"base.toml\"\ngrid = { \"controller.reward.eta_e\" = [1] }\n[[paper]]\npoint = \"eta_e=2\"\n",
            "paper[0].point: \"eta_e=2\" is not a point of this study (its points: eta_e=1)",
        );
        bad(
            "base = \"base.toml\"\n[[paper]]\npoint = \"base\"\nlocation = \"miami\"\n",
            "paper[0].location: \"miami\" is not where point base is evaluated (greenville)",
        );
        bad(
            "base = \"base.toml\"\n[[paper]]\npoint = \"base\"\nsaving = 3.0\n",
            "saving",
        );
        bad(
            "base = \"base.toml\"\ngrid = { \"controller.reward.eta_e\" = [1] }\n[[points]]\n\"controller.reward.eta_e\" = 2\n",
            "points[0]: \"controller.reward.eta_e\" is also in [grid]",
        );
        bad(
            "base = \"base.toml\"\n[[points]]\n\"controller.reward.eta_e\" = 2\n[[points]]\n\"controller.reward.eta_e\" = 2.0\n",
            "point 1 and point 2 are both \"eta_e=2\"",
        );
        bad(
            "base = \"base.toml\"\ngrid = { \"controller.reward.eta_t\" = [1, 5] }\n[[operating_points]]\nccr_pct = 101\n",
            "operating_points[0].ccr_pct: 101 is no compliance ratio",
        );
        bad(
            "base = \"base.toml\"\ngrid = { \"controller.reward.eta_t\" = [1, 5] }\n[[operating_points]]\nccr_pct = 99\n[[operating_points]]\nccr_pct = 99\n",
            "operating_points[1].ccr_pct: 99 is listed twice",
        );
        bad(
            "base = \"base.toml\"\n[[operating_points]]\nccr_pct = 99\n",
            "operating_points: the study has one point",
        );
        bad(
            "base = \"base.toml\"\ngrid = { \"controller.reward.eta_t\" = [1, 5] }\n[[operating_points]]\nccr = 99\n",
            "unknown field `ccr`",
        );
        bad("base = \"base.toml\"\n[grid]\n", "grid: no fields");
        bad(
            "base = \"base.toml\"\n[grid.controller]\n",
            "grid: no fields",
        );
        bad(
            "base = \"base.toml\"\npoints = []\n",
            "points: an empty list",
        );
        bad(
            "base = \"base.toml\"\n[[points]]\n\"controller.reward.eta_e\" = 1\n[[points]]\n",
            "points[1]: sets no field",
        );
        bad("base = \"base.toml\"\ngrid = [1, 2]\n", "grid");
        // The base must train.
        let err = format!(
            "{:#}",
            study("name = \"b\"\n", "base = \"base.toml\"\n").unwrap_err()
        );
        assert!(
            err.contains("controller.kind is \"schedule\", which does not learn"),
            "{err}"
        );
    }

    #[test]
    fn an_unknown_path_is_an_error_naming_it() {
        bad(
            "base = \"base.toml\"\ngrid = { \"controller.reward.eta_x\" = [1] }\n",
            "point eta_x=1: the base with controller.reward.eta_x = 1 is not a valid swarm file: [controller] (kind = \"dqn\"): unknown field `eta_x`",
        );
        bad(
            "base = \"base.toml\"\ngrid = { \"scenrio.location\" = [\"miami\"] }\n",
            "unknown field `scenrio`",
        );
        bad(
            "base = \"base.toml\"\ngrid = { \"controller.kind.x\" = [1] }\n",
            "controller.kind.x: controller.kind is the value \"dqn\", not a section",
        );
        // A value the swarm file rejects is named by its own check.
        bad(
            "base = \"base.toml\"\ngrid = { \"zones.count\" = [0] }\n",
            "zones.count",
        );
        // Each point is evaluated where it trained first, then in the study's locations.
        let s = ok(
            "base = \"base.toml\"\nlocations = [\"phoenix\", \"miami\"]\n[grid]\n\"scenario.location\" = [\"miami\", \"boston\"]\n",
        );
        assert_eq!(s.common_training_location(), None);
        assert_eq!(s.locations_of(&s.points[0]), ["miami", "phoenix"]);
        assert_eq!(s.locations_of(&s.points[1]), ["boston", "phoenix", "miami"]);
    }

    #[test]
    fn labels_are_the_shortest_unique_tails() {
        let paths: Vec<String> = [
            "controller.dqn.learner.seed",
            "controller.mpc.seed",
            "controller.reward.eta_e",
            "name",
        ]
        .map(String::from)
        .to_vec();
        assert_eq!(
            labels(&paths),
            ["learner.seed", "mpc.seed", "eta_e", "name"]
        );
        assert_eq!(show_value(&Value::Float(5.0)), "5");
        assert_eq!(show_value(&Value::Float(0.25)), "0.25");
        let hidden = Value::Array(vec![Value::Integer(128), Value::Integer(64)]);
        assert_eq!(show_value(&hidden), "128_64");
        assert_eq!(folder_safe("plan=my plan/b"), "plan=my_plan_b");
    }

    #[test]
    fn paths_reach_into_lists_and_make_missing_sections() {
        let mut doc = Value::Table(
            "a = [{ b = 1 }, { b = 2 }]\nc = 3\n"
                .parse::<toml::Table>()
                .unwrap(),
        );
        set_path(&mut doc, "a.1.b", Value::Integer(5)).unwrap();
        set_path(&mut doc, "x.y.z", Value::Boolean(true)).unwrap();
        assert_eq!(get_path(&doc, "a.1.b"), Some(&Value::Integer(5)));
        assert_eq!(get_path(&doc, "x.y.z"), Some(&Value::Boolean(true)));
        let err = set_path(&mut doc, "a.7.b", Value::Integer(1)).unwrap_err();
        assert!(err.contains("a has 2 entries, no entry 7"), "{err}");
        let err = set_path(&mut doc, "a.b", Value::Integer(1)).unwrap_err();
        assert!(err.contains("index it with a number"), "{err}");
    }

    /// Every study file shipped in `examples/studies/` parses, validates and expands against
    /// the swarm files it names, and every paper row names one of its points.
    #[test]
    fn every_shipped_study_file_is_valid() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/studies");
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        assert!(files.len() >= 5, "only {files:?} in {}", dir.display());
        for file in &files {
            let s = Study::load(file).unwrap_or_else(|e| panic!("{}: {e:#}", file.display()));
            assert!(!s.tasks.is_empty(), "{}: no tasks", file.display());
            assert_eq!(s.tasks.len(), s.points.len() * s.seeds.len());
            for t in &s.tasks {
                let swarm: SwarmFile = toml::from_str(&t.swarm_text)
                    .unwrap_or_else(|e| panic!("{} task {}: {e}", file.display(), t.index));
                swarm
                    .validate()
                    .unwrap_or_else(|e| panic!("{} task {}: {e:#}", file.display(), t.index));
            }
        }
        let et = Study::load(&dir.join("et-tradeoff.toml")).unwrap();
        assert_eq!(et.points.len(), 10);
        assert_eq!(et.paper.len(), 10);
        assert!(
            et.paper
                .iter()
                .all(|r| r.saving_pct.is_some() && r.hvac_mj.is_some())
        );
        let places = Study::load(&dir.join("generalisation.toml")).unwrap();
        assert_eq!(places.points.len(), 7);
        assert!(
            places
                .points
                .iter()
                .all(|p| places.locations_of(p).len() == 7)
        );
    }
}
