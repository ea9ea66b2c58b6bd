//! Reading the steps of a few days from a run's `steps.csv`.
//!
//! The `csv` crate splits the file into records and serde turns the cells one figure step
//! needs into typed values. Cells are picked by header name, in the order they are checked,
//! into a record of their own; when that record does not deserialize, the cells are checked
//! one by one in the same order, so the error names the first bad cell's line and column.

use std::collections::HashMap;
use std::path::Path;

use serde::Deserialize;
use serde::de::{self, Deserializer, Visitor};

use vavswarm_run::steps::column as names;

use super::{WeekSeries, date_label};
use crate::{ReportError, Result};

/// Reads the steps of days `first_day_of_year ..= first_day_of_year + days − 1` from a run's
/// `steps.csv`: the rows whose `sim_hours` lie in `[(first_day−1)·24, (first_day−1+days)·24)`.
///
/// Columns are found by header name: `sim_hours`, `outdoor_c`, `working_hours`, `hvac_j`,
/// `zone{i}_t_c` and `zone{i}_policy` for each of the `zone_names`, and `reward` if present
/// (an empty reward field reads as NaN). `sim_hours` is checked on every row, the other fields
/// on the rows picked. A missing column or a bad value is an error naming the line and column.
pub fn from_steps_csv(
    path: impl AsRef<Path>,
    first_day_of_year: u32,
    days: u32,
    zone_names: &[impl AsRef<str>],
) -> Result<WeekSeries> {
    let path = path.as_ref();
    let invalid = |message: String| ReportError::Invalid {
        path: path.to_path_buf(),
        message,
    };
    if first_day_of_year == 0 || days == 0 {
        return Err(invalid(format!(
            "days are counted from 1 and at least one is needed, not first day \
             {first_day_of_year} for {days} days"
        )));
    }
    if zone_names.is_empty() {
        return Err(invalid("no zone names given".into()));
    }
    let text = std::fs::read_to_string(path).map_err(|source| ReportError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let mut reader = csv::ReaderBuilder::new()
        .flexible(true) // a short row is reported by the cell it lacks
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header = reader
        .headers()
        .map_err(|e| csv_error(path, 1, "", e.to_string()))?
        .clone();
    if header.iter().all(str::is_empty) {
        return Err(csv_error(path, 1, "", "the file has no header line".into()));
    }
    let table = Table::new(path, &header, zone_names.len())?;

    let lo = f64::from(first_day_of_year - 1) * 24.0;
    let hi = f64::from(first_day_of_year - 1 + days) * 24.0;
    let zones = zone_names.len();
    let mut s = WeekSeries {
        start_label: format!(
            "days {}–{} ({} – {})",
            first_day_of_year,
            first_day_of_year + days - 1,
            date_label(first_day_of_year),
            date_label(first_day_of_year + days - 1)
        ),
        zone_names: zone_names.iter().map(|z| z.as_ref().to_string()).collect(),
        zone_temp_c: vec![Vec::new(); zones],
        zone_policy_on: vec![Vec::new(); zones],
        reward: table.reward.as_ref().map(|_| Vec::new()),
        ..WeekSeries::default()
    };
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line() as usize);
            csv_error(path, line, "", e.to_string())
        })?;
        if record.len() == 1 && record[0].is_empty() {
            continue; // a blank line
        }
        let row = Row {
            table: &table,
            record: &record,
            line: record.position().map_or(0, |p| p.line() as usize),
        };
        let Number(hours) = row.read(std::slice::from_ref(&table.hours))?;
        if !hours.is_finite() {
            return Err(row.error(&table.hours, format!("{hours} is not finite")));
        }
        if hours < lo || hours >= hi {
            continue;
        }
        let step: StepCells = row.read(&table.step)?;
        s.hours.push(hours);
        s.outdoor_c.push(step.outdoor_c.0);
        s.working.push(step.working_hours.0);
        s.hvac_j.push(step.hvac_j.0);
        for (z, zone) in step.zones.into_iter().enumerate() {
            s.zone_temp_c[z].push(zone.t_c.0);
            s.zone_policy_on[z].push(zone.policy.0);
        }
        if let (Some(column), Some(r)) = (&table.reward, s.reward.as_mut()) {
            let Reward(reward) = row.read(std::slice::from_ref(column))?;
            r.push(reward);
        }
    }
    if s.hours.is_empty() {
        return Err(invalid(format!(
            "no rows with sim_hours in [{lo}, {hi}) (days {first_day_of_year} to {})",
            first_day_of_year + days - 1
        )));
    }
    Ok(s)
}

fn csv_error(path: &Path, line: usize, column: &str, message: String) -> ReportError {
    ReportError::Csv {
        path: path.to_path_buf(),
        line,
        column: column.to_string(),
        message,
    }
}

/// A column the reader uses.
struct Column {
    /// Its position in the header.
    index: usize,
    /// Its header name.
    name: String,
    /// What a cell of it must hold.
    kind: Kind,
}

/// The columns of one file, each in the order its cells are checked.
struct Table<'p> {
    path: &'p Path,
    /// The header's width.
    width: usize,
    hours: Column,
    /// `outdoor_c`, `working_hours`, `hvac_j`, then each zone's `t_c` and `policy`: the
    /// fields of [`StepCells`], in order.
    step: Vec<Column>,
    reward: Option<Column>,
}

impl<'p> Table<'p> {
    fn new(path: &'p Path, header: &csv::StringRecord, zones: usize) -> Result<Self> {
        // The last of two equal names wins, as in any name-to-position map.
        let index: HashMap<&str, usize> = header.iter().enumerate().map(|(i, n)| (n, i)).collect();
        let column = |name: String, kind: Kind| match index.get(name.as_str()) {
            Some(&index) => Ok(Column { index, name, kind }),
            None => Err(csv_error(
                path,
                1,
                &name,
                "the header has no such column".into(),
            )),
        };
        let hours = column(names::SIM_HOURS.into(), Kind::Number)?;
        let mut step = vec![
            column(names::OUTDOOR_C.into(), Kind::Number)?,
            column(names::WORKING_HOURS.into(), Kind::Working)?,
            column(names::HVAC_J.into(), Kind::Number)?,
        ];
        for i in 0..zones {
            step.push(column(names::zone(i, names::T_C), Kind::Number)?);
            step.push(column(names::zone(i, names::POLICY), Kind::Policy)?);
        }
        let reward = column(names::REWARD.into(), Kind::Reward).ok();
        Ok(Table {
            path,
            width: header.len(),
            hours,
            step,
            reward,
        })
    }
}

/// One record of the file, read through its table.
struct Row<'a> {
    table: &'a Table<'a>,
    record: &'a csv::StringRecord,
    /// 1-based, the header being line 1.
    line: usize,
}

impl Row<'_> {
    /// Deserializes the cells of `columns`, in that order, into a `T`.
    fn read<T: for<'de> Deserialize<'de>>(&self, columns: &[Column]) -> Result<T> {
        let cells: Option<csv::StringRecord> =
            columns.iter().map(|c| self.record.get(c.index)).collect();
        match cells.map(|cells| cells.deserialize::<T>(None)) {
            Some(Ok(value)) => Ok(value),
            Some(Err(e)) => Err(self.first_problem(columns, e.to_string())),
            None => Err(self.first_problem(columns, "a cell is missing".into())),
        }
    }

    /// The first of `columns` whose cell is missing or does not read as its kind; `otherwise`
    /// if each reads on its own.
    fn first_problem(&self, columns: &[Column], otherwise: String) -> ReportError {
        for column in columns {
            let Some(cell) = self.record.get(column.index) else {
                return self.error(
                    column,
                    format!(
                        "the row has {} fields, the header {}",
                        self.record.len(),
                        self.table.width
                    ),
                );
            };
            if let Err(message) = column.kind.check(cell) {
                return self.error(column, message);
            }
        }
        // Not reached while each cell type deserializes with its kind's own function.
        csv_error(self.table.path, self.line, "", otherwise)
    }

    fn error(&self, column: &Column, message: String) -> ReportError {
        csv_error(self.table.path, self.line, &column.name, message)
    }
}

/// What a cell holds; each kind reads its text with one function, which both its
/// `Deserialize` and the error search use.
#[derive(Clone, Copy)]
enum Kind {
    Number,
    Working,
    Policy,
    Reward,
}

impl Kind {
    fn check(self, cell: &str) -> std::result::Result<(), String> {
        match self {
            Kind::Number => number(cell).map(drop),
            Kind::Working => working(cell).map(drop),
            Kind::Policy => policy(cell).map(drop),
            Kind::Reward => reward(cell).map(drop),
        }
    }
}

fn number(cell: &str) -> std::result::Result<f64, String> {
    cell.parse::<f64>()
        .map_err(|_| format!("{cell:?} is not a number"))
}

fn working(cell: &str) -> std::result::Result<bool, String> {
    match cell {
        "1" | "true" => Ok(true),
        "0" | "false" => Ok(false),
        _ => Err(format!("{cell:?} is not 0 or 1")),
    }
}

/// `ComfortPolicy` as the recorder writes it: `Some(true)` ON, `Some(false)` OFF.
fn policy(cell: &str) -> std::result::Result<Option<bool>, String> {
    match cell {
        "0" => Ok(None),
        "1" => Ok(Some(true)),
        "2" => Ok(Some(false)),
        _ => Err(format!(
            "{cell:?} is not a ComfortPolicy (0 unspecified, 1 ON, 2 OFF)"
        )),
    }
}

/// A reward, NaN when the step has none.
fn reward(cell: &str) -> std::result::Result<f64, String> {
    if cell.is_empty() {
        Ok(f64::NAN)
    } else {
        number(cell)
    }
}

/// A cell type whose `Deserialize` reads the cell's text with one of the functions above.
macro_rules! cell {
    ($name:ident($value:ty) by $read:ident) => {
        struct $name($value);

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
                struct Text;
                impl Visitor<'_> for Text {
                    type Value = $value;
                    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                        f.write_str("a steps.csv cell")
                    }
                    fn visit_str<E: de::Error>(self, cell: &str) -> std::result::Result<$value, E> {
                        $read(cell).map_err(E::custom)
                    }
                }
                d.deserialize_str(Text).map($name)
            }
        }
    };
}

cell!(Number(f64) by number);
cell!(Working(bool) by working);
cell!(Policy(Option<bool>) by policy);
cell!(Reward(f64) by reward);

/// The cells of one step a figure uses, in [`Table::step`]'s order.
#[derive(Deserialize)]
struct StepCells {
    outdoor_c: Number,
    working_hours: Working,
    hvac_j: Number,
    zones: Vec<ZoneCells>,
}

#[derive(Deserialize)]
struct ZoneCells {
    t_c: Number,
    policy: Policy,
}
