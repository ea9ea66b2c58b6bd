//! Reading a run's `steps.csv` into a [`WeekSeries`].

use std::path::{Path, PathBuf};

use vavswarm_report::ReportError;
use vavswarm_report::week::{self, from_steps_csv};

const ZONES: [&str; 2] = ["Zone 1", "Zone 2"];

/// The recorder's header for two zones, optionally with `reward`.
fn header(reward: bool) -> String {
    let mut h = String::from("step,sim_hours,outdoor_c,outdoor_rh,working_hours,hvac_j");
    for i in 0..2 {
        for f in [
            "t_c",
            "rh",
            "heat_sp_c",
            "cool_sp_c",
            "policy",
            "mode",
            "missed",
        ] {
            h.push_str(&format!(",zone{i}_{f}"));
        }
    }
    if reward {
        h.push_str(",reward");
    }
    h
}

/// A row as the recorder writes it.
fn row(step: u32, hours: f64, working: bool, t0: f64, policy0: u8, reward: Option<&str>) -> String {
    let mut r = format!(
        "{step},{hours:.4},{:.3},45.00,{},{:.1}",
        -1.5 + hours / 100.0,
        working as u8,
        1.8e6 + f64::from(step)
    );
    r.push_str(&format!(",{t0:.3},40.00,21.00,24.00,{policy0},1,0"));
    r.push_str(",18.500,41.00,15.60,32.20,2,0,0");
    if let Some(x) = reward {
        r.push(',');
        r.push_str(x);
    }
    r
}

fn write(dir: &Path, name: &str, lines: &[String]) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    path
}

/// Hourly rows over days 1–4: row k has sim_hours k + 1 (the end of hour k).
fn hourly(reward: bool) -> Vec<String> {
    let mut lines = vec![header(reward)];
    for k in 0..96u32 {
        let h = f64::from(k + 1);
        let working = (8.0..18.0).contains(&(h % 24.0));
        let r = reward.then(|| format!("{:.3}", -0.5 - f64::from(k) / 1000.0));
        lines.push(row(
            k + 1,
            h,
            working,
            20.0 + h / 10.0,
            1 + (k % 2) as u8,
            r.as_deref(),
        ));
    }
    lines
}

#[test]
fn picks_the_rows_of_the_days_asked_for() {
    let tmp = tempfile::tempdir().unwrap();
    let path = write(tmp.path(), "steps.csv", &hourly(true));
    // Days 2 and 3: sim_hours in [24, 72).
    let s = from_steps_csv(&path, 2, 2, &ZONES).unwrap();
    assert_eq!(s.hours.len(), 48);
    assert_eq!(s.hours.first(), Some(&24.0));
    assert_eq!(s.hours.last(), Some(&71.0));
    assert_eq!(s.zone_names, ZONES);
    assert_eq!(s.zone_temp_c.len(), 2);
    assert!((s.zone_temp_c[0][0] - 22.4).abs() < 1e-9);
    assert_eq!(s.zone_temp_c[1][5], 18.5);
    // Row k = 23 (hours 24) has policy 1 + 23 % 2 = 2, OFF; the next ON.
    assert_eq!(s.zone_policy_on[0][..2], [Some(false), Some(true)]);
    assert!(s.zone_policy_on[1].iter().all(|p| *p == Some(false)));
    assert_eq!(s.working.iter().filter(|w| **w).count(), 20);
    assert!((s.hvac_j[0] - (1.8e6 + 24.0)).abs() < 1e-6);
    assert!((s.outdoor_c[0] - (-1.26)).abs() < 1e-9);
    let reward = s.reward.as_ref().expect("the reward column is read");
    assert!((reward[0] - (-0.523)).abs() < 1e-12);
    assert!(s.start_label.contains("2 Jan"), "{}", s.start_label);
    s.validate().unwrap();

    // The series draws.
    let w = week::draw(tmp.path(), "csv-week", &s).unwrap();
    assert!(std::fs::metadata(&w.png).unwrap().len() > 1000);
}

#[test]
fn reward_may_be_absent_or_empty() {
    let tmp = tempfile::tempdir().unwrap();
    let path = write(tmp.path(), "steps.csv", &hourly(false));
    let s = from_steps_csv(&path, 1, 1, &ZONES).unwrap();
    assert_eq!(s.hours.len(), 23); // hours 1..=23; hour 24 is day 2
    assert_eq!(s.reward, None);

    let mut lines = vec![header(true)];
    lines.push(row(1, 0.25, false, 20.0, 0, Some("")));
    lines.push(row(2, 0.5, false, 20.0, 0, Some("-0.25")));
    let path = write(tmp.path(), "steps2.csv", &lines);
    let s = from_steps_csv(&path, 1, 1, &ZONES).unwrap();
    let reward = s.reward.unwrap();
    assert!(reward[0].is_nan());
    assert_eq!(reward[1], -0.25);
    assert_eq!(s.zone_policy_on[0], [None, None]);
}

#[test]
fn columns_are_found_by_name_not_position() {
    let tmp = tempfile::tempdir().unwrap();
    // The same table with its columns reversed.
    let lines: Vec<String> = hourly(true)
        .iter()
        .map(|l| l.split(',').rev().collect::<Vec<_>>().join(","))
        .collect();
    let path = write(tmp.path(), "reversed.csv", &lines);
    let s = from_steps_csv(&path, 2, 2, &ZONES).unwrap();
    assert_eq!(s.hours.len(), 48);
    assert!((s.zone_temp_c[0][0] - 22.4).abs() < 1e-9);
    assert_eq!(s.zone_temp_c[1][0], 18.5);
}

/// Replaces field `i` of a CSV line.
fn set_field(line: &mut String, i: usize, value: &str) {
    let mut fields: Vec<&str> = line.split(',').collect();
    fields[i] = value;
    *line = fields.join(",");
}

fn csv_error(r: vavswarm_report::Result<week::WeekSeries>) -> (usize, String, String) {
    match r {
        Err(e @ ReportError::Csv { .. }) => {
            let text = e.to_string();
            let ReportError::Csv { line, column, .. } = e else {
                unreachable!()
            };
            (line, column, text)
        }
        other => panic!("expected a CSV error, got {other:?}"),
    }
}

#[test]
fn a_missing_column_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let lines: Vec<String> = hourly(false)
        .iter()
        .map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            f.remove(6 + 7); // zone1_t_c
            f.join(",")
        })
        .collect();
    let path = write(tmp.path(), "steps.csv", &lines);
    let (line, column, text) = csv_error(from_steps_csv(&path, 1, 1, &ZONES));
    assert_eq!((line, column.as_str()), (1, "zone1_t_c"));
    assert!(
        text.contains("steps.csv line 1, column zone1_t_c"),
        "{text}"
    );

    // Asking for a third zone the file does not have.
    let path = write(tmp.path(), "two.csv", &hourly(false));
    let (line, column, _) = csv_error(from_steps_csv(&path, 1, 1, &["a", "b", "c"]));
    assert_eq!((line, column.as_str()), (1, "zone2_t_c"));
}

#[test]
fn a_bad_number_is_named_with_line_and_column() {
    let tmp = tempfile::tempdir().unwrap();
    let mut lines = hourly(false);
    // Line 31 of the file is row k = 29, sim_hours 30: inside day 2.
    set_field(&mut lines[30], 5, "xyz");
    let path = write(tmp.path(), "steps.csv", &lines);
    let (line, column, text) = csv_error(from_steps_csv(&path, 2, 1, &ZONES));
    assert_eq!((line, column.as_str()), (31, "hvac_j"));
    assert!(text.contains("\"xyz\" is not a number"), "{text}");

    // A bad sim_hours is found on every row, even outside the days asked for.
    let mut lines = hourly(false);
    set_field(&mut lines[90], 1, "8g.0");
    let path = write(tmp.path(), "hours.csv", &lines);
    let (line, column, _) = csv_error(from_steps_csv(&path, 1, 1, &ZONES));
    assert_eq!((line, column.as_str()), (91, "sim_hours"));

    // An unknown policy value, and a short row.
    let mut lines = hourly(false);
    lines[2] = row(2, 2.0, false, 20.0, 7, None);
    let path = write(tmp.path(), "policy.csv", &lines);
    let (line, column, text) = csv_error(from_steps_csv(&path, 1, 1, &ZONES));
    assert_eq!((line, column.as_str()), (3, "zone0_policy"));
    assert!(text.contains("ComfortPolicy"), "{text}");

    let mut lines = hourly(false);
    lines[4] = lines[4].split(',').take(13).collect::<Vec<_>>().join(",");
    let path = write(tmp.path(), "short.csv", &lines);
    let (line, column, text) = csv_error(from_steps_csv(&path, 1, 1, &ZONES));
    assert_eq!((line, column.as_str()), (5, "zone1_t_c"));
    assert!(text.contains("the row has 13 fields"), "{text}");
}

#[test]
fn impossible_requests_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let path = write(tmp.path(), "steps.csv", &hourly(false));
    let err = from_steps_csv(&path, 10, 7, &ZONES).unwrap_err();
    assert!(matches!(err, ReportError::Invalid { .. }), "{err:?}");
    assert!(
        err.to_string()
            .contains("no rows with sim_hours in [216, 384)"),
        "{err}"
    );
    assert!(from_steps_csv(&path, 0, 7, &ZONES).is_err());
    assert!(from_steps_csv(&path, 1, 0, &ZONES).is_err());
    let none: [&str; 0] = [];
    assert!(matches!(
        from_steps_csv(&path, 1, 1, &none),
        Err(ReportError::Invalid { .. })
    ));
    let missing = tmp.path().join("absent.csv");
    let err = from_steps_csv(&missing, 1, 1, &ZONES).unwrap_err();
    assert!(matches!(err, ReportError::Read { .. }));
    assert!(err.to_string().contains("absent.csv"), "{err}");
    let empty = write(tmp.path(), "empty.csv", &[]);
    let (line, _, _) = csv_error(from_steps_csv(&empty, 1, 1, &ZONES));
    assert_eq!(line, 1);
}

#[test]
fn the_first_bad_cell_of_a_row_is_named_in_reading_order() {
    let tmp = tempfile::tempdir().unwrap();
    // working_hours is read before hvac_j, hvac_j before the zones' policies.
    let mut lines = hourly(false);
    set_field(&mut lines[3], 4, "x");
    set_field(&mut lines[3], 5, "y");
    let path = write(tmp.path(), "two-bad.csv", &lines);
    let (line, column, text) = csv_error(from_steps_csv(&path, 1, 1, &ZONES));
    assert_eq!((line, column.as_str()), (4, "working_hours"));
    assert!(text.contains("\"x\" is not 0 or 1"), "{text}");

    let mut lines = hourly(false);
    set_field(&mut lines[3], 5, "y");
    set_field(&mut lines[3], 10, "7"); // zone0_policy
    let path = write(tmp.path(), "number-first.csv", &lines);
    let (line, column, _) = csv_error(from_steps_csv(&path, 1, 1, &ZONES));
    assert_eq!((line, column.as_str()), (4, "hvac_j"));

    // A bad cell is named before a missing one further along the row.
    let mut lines = hourly(false);
    lines[3] = lines[3].split(',').take(13).collect::<Vec<_>>().join(",");
    set_field(&mut lines[3], 2, "warm");
    let path = write(tmp.path(), "bad-then-short.csv", &lines);
    let (line, column, _) = csv_error(from_steps_csv(&path, 1, 1, &ZONES));
    assert_eq!((line, column.as_str()), (4, "outdoor_c"));
}
