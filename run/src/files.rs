//! Writing and printing what commands report.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Serialize;
use vavswarm_plant::files;
use vavswarm_plant::scenario::Scenario;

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

/// A JSON file of a run folder, read whole; the error names the file.
pub fn read_json(path: &Path) -> Result<serde_json::Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))
}

/// `path` made absolute (against the current folder), without touching the file system.
pub fn absolute(path: &Path) -> Result<PathBuf> {
    std::path::absolute(path).with_context(|| format!("bad path {}", path.display()))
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
