//! `steps.csv`: one row per step record, with the same columns for every run (`simulate`, the
//! swarm's recorder, the in-process run), so one reader (the week figure's) reads them all.
//!
//! Columns: `step`, `sim_hours` (hours since the start of the year at the step's start),
//! `outdoor_c`, `outdoor_rh`, `working_hours` (0/1), `hvac_j` (the step's own HVAC
//! electricity), then per zone `i`: `zone{i}_t_c`, `zone{i}_rh` (at the step's start),
//! `zone{i}_heat_sp_c`, `zone{i}_cool_sp_c` (in force during the step), `zone{i}_policy` and
//! `zone{i}_mode` (the proto enums' numbers), `zone{i}_missed` (0/1), `zone{i}_offline` (0/1:
//! a gateway zone whose device did not answer; its readings are NaN), and last `reward`, the
//! paper's R of the step.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use vavswarm_proto::v1::StepRecord;

/// The columns' names, defined once for the writer here and every reader (the week figure,
/// the study tables, the tests).
pub mod column {
    /// The record's step.
    pub const STEP: &str = "step";
    /// Hours since the start of the year at the step's start.
    pub const SIM_HOURS: &str = "sim_hours";
    /// Outdoor dry-bulb temperature, °C.
    pub const OUTDOOR_C: &str = "outdoor_c";
    /// Outdoor relative humidity, %.
    pub const OUTDOOR_RH: &str = "outdoor_rh";
    /// 1 in working hours, else 0.
    pub const WORKING_HOURS: &str = "working_hours";
    /// The step's own HVAC electricity, J.
    pub const HVAC_J: &str = "hvac_j";
    /// The paper's reward R of the step (the last column).
    pub const REWARD: &str = "reward";
    /// The site's columns, in order, before the zones'.
    pub const SITE: [&str; 6] = [
        STEP,
        SIM_HOURS,
        OUTDOOR_C,
        OUTDOOR_RH,
        WORKING_HOURS,
        HVAC_J,
    ];

    /// The per-zone columns' fields, in order: zone `i`'s column is `zone{i}_{field}`.
    pub const ZONE_FIELDS: [&str; 8] = [
        T_C,
        "rh",
        "heat_sp_c",
        "cool_sp_c",
        POLICY,
        "mode",
        "missed",
        "offline",
    ];
    /// A zone's temperature at the step's start, °C.
    pub const T_C: &str = "t_c";
    /// A zone's comfort policy (the proto enum's number).
    pub const POLICY: &str = "policy";

    /// The column of `field` (one of [`ZONE_FIELDS`]) for zone `i` (0-based).
    pub fn zone(i: usize, field: &str) -> String {
        format!("zone{i}_{field}")
    }
}

/// A `steps.csv` being written.
pub struct StepsCsv {
    path: PathBuf,
    file: BufWriter<File>,
}

impl StepsCsv {
    /// Creates (or empties) `path` and writes the header for `zones` zones.
    pub fn create(path: &Path, zones: u32) -> Result<Self> {
        let file =
            File::create(path).with_context(|| format!("cannot write {}", path.display()))?;
        let mut csv = StepsCsv {
            path: path.to_path_buf(),
            file: BufWriter::new(file),
        };
        let mut header = column::SITE.join(",");
        for i in 0..zones as usize {
            for field in column::ZONE_FIELDS {
                header.push(',');
                header.push_str(&column::zone(i, field));
            }
        }
        header.push(',');
        header.push_str(column::REWARD);
        writeln!(csv.file, "{header}").with_context(|| csv.error())?;
        Ok(csv)
    }

    /// Writes `record`'s row, with its `reward`.
    pub fn write(&mut self, r: &StepRecord, reward: f64) -> Result<()> {
        self.row(r, reward).with_context(|| self.error())
    }

    /// Hands what is buffered to the kernel.
    pub fn flush(&mut self) -> Result<()> {
        self.file.flush().with_context(|| self.error())
    }

    fn error(&self) -> String {
        format!("cannot write {}", self.path.display())
    }

    fn row(&mut self, r: &StepRecord, reward: f64) -> std::io::Result<()> {
        let w = &mut self.file;
        let (step, hours) = r
            .header
            .as_ref()
            .map(|h| (h.step, h.sim_hours))
            .unwrap_or_default();
        write!(
            w,
            "{step},{hours:.4},{:.3},{:.2},{},{:.1}",
            r.outdoor_drybulb_c, r.outdoor_rh_pct, r.working_hours as u8, r.hvac_energy_j
        )?;
        for z in &r.zones {
            write!(
                w,
                ",{:.3},{:.2},{:.2},{:.2},{},{},{},{}",
                z.temperature_c,
                z.rh_pct,
                z.heating_setpoint_c,
                z.cooling_setpoint_c,
                z.policy,
                z.mode,
                z.missed as u8,
                z.offline as u8
            )?;
        }
        writeln!(w, ",{reward:.4}")
    }
}
