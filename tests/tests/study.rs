//! `vavswarm study` through a real Slurm and locally: a two-point study of a few January
//! days, submitted as a job array to the single-node Slurm `.ci/slurm-up` starts (Debian's
//! slurm-wlm 22.05 and munge), then run here; the two must give the same tables and every
//! run the same records. Needs root (it installs and starts Slurm), as CI has.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository's `.ci/` scripts.
fn ci(script: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(".ci")
        .join(script)
}

/// A single-node Slurm for the test's life: the daemons `.ci/slurm-up` started are stopped
/// again by `.ci/slurm-down` when it drops, those that ran before are left alone.
struct Slurm {
    started: bool,
}

impl Slurm {
    fn up() -> Slurm {
        // Without root the test fails, saying why: it is never skipped.
        let uid = Command::new("id").arg("-u").output().expect("id -u");
        assert_eq!(
            String::from_utf8_lossy(&uid.stdout).trim(),
            "0",
            "this test installs and starts Slurm, which needs root (CI runs as root)"
        );
        let out = Command::new(ci("slurm-up"))
            .output()
            .expect("run .ci/slurm-up");
        let stdout = String::from_utf8_lossy(&out.stdout);
        if !out.status.success() {
            // What it started before failing is recorded: stop it.
            let _ = Command::new(ci("slurm-down")).status();
        }
        assert!(
            out.status.success(),
            ".ci/slurm-up failed:\n{stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        Slurm {
            started: stdout.contains("started:"),
        }
    }
}

impl Drop for Slurm {
    fn drop(&mut self) {
        if self.started {
            let _ = Command::new(ci("slurm-down")).status();
        }
    }
}

/// `vavswarm <args>` in `dir`; its output, the test failing with it if it failed.
fn vavswarm(dir: &Path, args: &[&str]) -> Output {
    let out = vavswarm_tests::vavswarm()
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run vavswarm");
    assert!(
        out.status.success(),
        "vavswarm {} failed ({}):\n{}\n{}",
        args.join(" "),
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Every `steps.csv` below `dir`, by its path relative to `dir`.
fn steps_files(dir: &Path) -> Vec<PathBuf> {
    fn walk(root: &Path, dir: &Path, found: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap().flatten() {
            let path = entry.path();
            if path.is_dir() {
                walk(root, &path, found);
            } else if path.file_name().is_some_and(|n| n == "steps.csv") {
                found.push(path.strip_prefix(root).unwrap().to_path_buf());
            }
        }
    }
    let mut found = Vec::new();
    walk(dir, dir, &mut found);
    found.sort();
    found
}

/// Every file of the Slurm logs folder, for a failure message.
fn slurm_logs(out: &Path) -> String {
    let mut text = String::new();
    for entry in std::fs::read_dir(out.join("slurm"))
        .into_iter()
        .flatten()
        .flatten()
    {
        text.push_str(&format!("== {}\n", entry.path().display()));
        text.push_str(&std::fs::read_to_string(entry.path()).unwrap_or_default());
    }
    text
}

#[test]
fn a_study_through_slurm_gives_the_records_of_a_local_run() {
    let _slurm = Slurm::up();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::write(
        dir.join("base.toml"),
        "name = \"study-test\"\n\
         [scenario]\n\
         run_period = { begin = \"01-04\", end = \"01-05\" }\n\
         [controller]\n\
         kind = \"dqn\"\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("study.toml"),
        "name = \"two-points\"\n\
         base = \"base.toml\"\n\
         seeds = [3, 4]\n\
         epochs = 1\n\
         [grid]\n\
         \"controller.reward.eta_e\" = [1, 10]\n",
    )
    .unwrap();

    let on_slurm = vavswarm(
        dir,
        &[
            "study",
            "study.toml",
            "--out",
            "slurm",
            "--slurm",
            "--wait",
            "--jobs",
            "2",
            // Only seed 3, the first of the file's two: a first look the full study reuses.
            "--seeds",
            "1",
        ],
    );
    let slurm_out = dir.join("slurm");
    let script =
        std::fs::read_to_string(slurm_out.join("slurm").join("two-points.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0-1%2\n"), "{script}");
    assert!(
        script.contains("--task \"$SLURM_ARRAY_TASK_ID\" --seeds 1\n"),
        "{script}"
    );
    let logs = slurm_logs(&slurm_out);
    assert!(
        logs.contains("task 0: eta_e=1 seed 3: saving")
            && logs.contains("task 1: eta_e=10 seed 3: saving"),
        "each array task ran its point:\n{logs}"
    );

    let local = vavswarm(
        dir,
        &[
            "study",
            "study.toml",
            "--out",
            "local",
            "--jobs",
            "2",
            "--seeds",
            "1",
        ],
    );
    let local_out = dir.join("local");
    // With no terminal for the bar, a line says the units done (two tasks, an epoch and an
    // evaluation each).
    let stderr = String::from_utf8_lossy(&local.stderr);
    assert!(
        stderr.contains("4 of 4 epochs and evaluations done"),
        "{stderr}"
    );

    // The same tables ...
    for table in ["study.md", "study.csv"] {
        let a = std::fs::read_to_string(slurm_out.join(table)).unwrap();
        let b = std::fs::read_to_string(local_out.join(table)).unwrap();
        assert_eq!(a, b, "{table} differs between Slurm and the local run");
    }
    let md = std::fs::read_to_string(local_out.join("study.md")).unwrap();
    assert_eq!(
        String::from_utf8_lossy(&on_slurm.stdout),
        md,
        "--slurm --wait prints the collected table"
    );
    let csv = std::fs::read_to_string(local_out.join("study.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 3, "{csv}");
    assert!(rows[1].starts_with("eta_e=1,1,greenville,true,1,"), "{csv}");
    assert!(
        rows[2].starts_with("eta_e=10,10,greenville,true,1,"),
        "{csv}"
    );

    // ... from the same records, run by run: the schedule's, the epoch's, the frozen policy's.
    for point in ["eta_e=1", "eta_e=10"] {
        let task = Path::new(point).join("seed-3");
        let a = steps_files(&slurm_out.join(&task));
        let b = steps_files(&local_out.join(&task));
        assert_eq!(a, b, "{point}: the runs differ");
        assert!(a.len() >= 3, "{point}: only {a:?}");
        for file in &a {
            let x = std::fs::read(slurm_out.join(&task).join(file)).unwrap();
            let y = std::fs::read(local_out.join(&task).join(file)).unwrap();
            assert!(x.len() > 1000, "{}: {} bytes", file.display(), x.len());
            assert!(
                x == y,
                "{point}: {} differs between Slurm and local",
                file.display()
            );
        }
    }
    // One schedule year for the whole study: each task's baseline is a link to the shared run.
    for out in [&slurm_out, &local_out] {
        let links: Vec<PathBuf> = ["eta_e=1", "eta_e=10"]
            .iter()
            .map(|point| {
                out.join(point)
                    .join("seed-3")
                    .join("train")
                    .join("baseline")
            })
            .collect();
        let shared = vavswarm_tests::links_to_one_run(&out.join("baselines"), &links);
        assert!(shared.join("summary.json").is_file());
    }
    let figures = local_out.join("figures");
    for figure in [
        "pareto.png",
        "pareto.svg",
        "sweep-eta_e.png",
        "sweep-eta_e.svg",
    ] {
        assert!(figures.join(figure).is_file(), "no {figure}");
    }

    // Run again: every task is done, nothing runs; --collect rebuilds the same table.
    let again = vavswarm(
        dir,
        &["study", "study.toml", "--out", "local", "--seeds", "1"],
    );
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(stderr.contains("2 done, 0 to run"), "{stderr}");
    let collected = vavswarm(
        dir,
        &[
            "study",
            "study.toml",
            "--out",
            "slurm",
            "--collect",
            "--seeds",
            "1",
        ],
    );
    assert_eq!(String::from_utf8_lossy(&collected.stdout), md);
    // The whole study (both seeds) keeps seed 3's tasks and has only seed 4's to run.
    let whole = vavswarm(dir, &["study", "study.toml", "--out", "local", "--dry-run"]);
    let stderr = String::from_utf8_lossy(&whole.stderr);
    assert!(
        stderr.contains("4 tasks of 1 epoch, 2 done, 2 to run"),
        "{stderr}"
    );
}
