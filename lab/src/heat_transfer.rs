//! The paper's heat-transfer table: the same building, schedule and weather, once with solid
//! partitions between the zones (closed office) and once with air boundaries (open office).

use std::path::Path;

use anyhow::{Context, Result};
use indicatif::MultiProgress;
use serde::Serialize;
use vavswarm_plant::energyplus::Engine;
use vavswarm_plant::model::Variant;
use vavswarm_plant::scenario::Scenario;

use crate::simulate;
use crate::simulate::Control;
use crate::simulate::write_baseline;
use vavswarm_run::SimulateSummary;
use vavswarm_run::{thousands, write_json};

/// The paper's figures (Table "Heat Transfer Test in Open and Close Offices").
#[derive(Debug, Clone, Serialize)]
pub(crate) struct PaperFigures {
    pub energy_mj: f64,
    pub mean_temperature_f: f64,
    pub delta_t_f: f64,
    pub variance_f2: f64,
}

pub(crate) const PAPER_CLOSED: PaperFigures = PaperFigures {
    energy_mj: 223_151.0,
    mean_temperature_f: 69.5,
    delta_t_f: 1.22,
    variance_f2: 0.69,
};
pub(crate) const PAPER_OPEN: PaperFigures = PaperFigures {
    energy_mj: 212_233.0,
    mean_temperature_f: 69.45,
    delta_t_f: 0.47,
    variance_f2: 0.08,
};

/// Both runs and the comparison.
#[derive(Debug, Clone, Serialize)]
pub struct HeatTransferTable {
    pub closed: SimulateSummary,
    pub open: SimulateSummary,
    /// How much more HVAC electricity the closed office uses than the open one, %.
    pub closed_more_pct: f64,
    pub(crate) paper_closed: PaperFigures,
    pub(crate) paper_open: PaperFigures,
    pub paper_closed_more_pct: f64,
}

/// Runs both variants side by side (one thread each: EnergyPlus runs one simulation per
/// thread) and writes `closed/`, `open/` and `heat-transfer.json` into `out`.
pub fn run(engine: &Engine, scenario: &Scenario, out: &Path) -> Result<HeatTransferTable> {
    let bars = MultiProgress::new();
    let days = scenario.run_period.days();
    let variant = |v: Variant| Scenario {
        variant: Some(v),
        ..scenario.clone()
    };
    let (closed, open) = std::thread::scope(|s| {
        let jobs = [Variant::Closed, Variant::Open].map(|v| {
            let bar = bars.add(vavswarm_run::console::day_progress(
                days,
                &format!("{v} office"),
                true,
            ));
            let scenario = variant(v);
            let dir = out.join(v.to_string());
            s.spawn(move || {
                simulate::simulate_with(engine, &scenario, Control::Model, &dir, bar)
                    .with_context(|| format!("the {v} office run failed"))
            })
        });
        let [closed, open] = jobs.map(|j| {
            j.join()
                .map_err(|_| anyhow::anyhow!("a run thread panicked"))?
        });
        Ok::<_, anyhow::Error>((closed?, open?))
    })?;
    write_baseline(&out.join("closed"), &closed)?;
    write_baseline(&out.join("open"), &open)?;
    let table = HeatTransferTable {
        closed_more_pct: 100.0 * (closed.energy_mj.hvac / open.energy_mj.hvac - 1.0),
        closed,
        open,
        paper_closed: PAPER_CLOSED,
        paper_open: PAPER_OPEN,
        paper_closed_more_pct: 100.0 * (PAPER_CLOSED.energy_mj / PAPER_OPEN.energy_mj - 1.0),
    };
    write_json(&out.join("heat-transfer.json"), &table)?;
    Ok(table)
}

/// Prints the table with the paper's figures beside ours.
pub fn print(t: &HeatTransferTable, out: &Path) {
    let (c, o) = (&t.closed, &t.open);
    println!(
        "Heat-transfer test: {} in {}, {} days at {} steps/h, building schedule",
        c.scenario.plan, c.location, c.days, c.steps_per_hour
    );
    println!();
    println!(
        "{:<34} {:>12} {:>12} | {:>12} {:>12}",
        "", "closed", "open", "paper closed", "paper open"
    );
    println!(
        "{:<34} {:>12} {:>12} | {:>12} {:>12}",
        "HVAC electricity (MJ)",
        thousands(c.energy_mj.hvac),
        thousands(o.energy_mj.hvac),
        thousands(t.paper_closed.energy_mj),
        thousands(t.paper_open.energy_mj)
    );
    let row = |name: &str, a: f64, b: f64, pa: f64, pb: f64, digits: usize| {
        println!("{name:<34} {a:>12.digits$} {b:>12.digits$} | {pa:>12.digits$} {pb:>12.digits$}");
    };
    row(
        "  heating (MJ)",
        c.energy_mj.heating,
        o.energy_mj.heating,
        f64::NAN,
        f64::NAN,
        0,
    );
    row(
        "  cooling (MJ)",
        c.energy_mj.cooling,
        o.energy_mj.cooling,
        f64::NAN,
        f64::NAN,
        0,
    );
    row(
        "  fans (MJ)",
        c.energy_mj.fans,
        o.energy_mj.fans,
        f64::NAN,
        f64::NAN,
        0,
    );
    row(
        "mean indoor temperature (F)",
        c.mean_temperature_f,
        o.mean_temperature_f,
        t.paper_closed.mean_temperature_f,
        t.paper_open.mean_temperature_f,
        2,
    );
    row(
        "mean zone spread dT (F)",
        c.delta_t_f,
        o.delta_t_f,
        t.paper_closed.delta_t_f,
        t.paper_open.delta_t_f,
        3,
    );
    row(
        "mean zone variance s2T (F2)",
        c.variance_f2,
        o.variance_f2,
        t.paper_closed.variance_f2,
        t.paper_open.variance_f2,
        3,
    );
    println!();
    println!(
        "closed uses {:+.2} % HVAC electricity vs open (paper: {:+.2} %)",
        t.closed_more_pct, t.paper_closed_more_pct
    );
    println!("written to {}", out.display());
}
