//! Shared helpers for the integration tests: the engine (provisioned on first use, like any
//! user's), short scenarios, fixtures, and the `vavswarm` binary; network namespaces as hosts
//! ([`netns`]), a delaying TCP proxy between them ([`proxy`]) and zenoh sessions inside them
//! ([`probe`]).

/// Network namespaces as hosts: the testkit's, which `vavswarm bench hosts` uses too.
pub use vavswarm_testkit::netns;
pub mod probe;
pub mod proxy;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use vavswarm_plant::energyplus::{Engine, RunSpec};
use vavswarm_plant::model::Variant;
use vavswarm_plant::scenario::{Prepared, RunPeriod, Scenario};

/// EnergyPlus 25.2, found or installed into the cache (as `vavswarm` itself does).
pub fn engine() -> &'static Engine {
    static ENGINE: OnceLock<Engine> = OnceLock::new();
    ENGINE.get_or_init(|| {
        Engine::find_or_provision()
            .unwrap_or_else(|e| panic!("the tests need EnergyPlus 25.2: {e}"))
    })
}

/// Plan A in Greenville, Wednesday 4 to Friday 6 January 2006, 12 steps an hour.
pub fn three_days(variant: Variant) -> Scenario {
    Scenario {
        variant: Some(variant),
        run_period: RunPeriod {
            begin: "01-04".parse().unwrap(),
            end: "01-06".parse().unwrap(),
        },
        ..Scenario::default()
    }
}

/// The scenario's files, prepared once per scenario and process.
pub fn prepare(scenario: &Scenario) -> Prepared {
    scenario
        .prepare(engine())
        .unwrap_or_else(|e| panic!("cannot prepare {scenario:?}: {e}"))
}

/// A run of `scenario` into a fresh temporary folder (kept alive by the returned guard).
pub fn run_spec(scenario: &Scenario) -> (RunSpec, tempfile::TempDir) {
    let dir = tempfile::tempdir().expect("a temporary folder");
    (
        prepare(scenario).run_spec(dir.path().join("energyplus")),
        dir,
    )
}

/// A file of `tests/fixtures/`.
pub fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name)
}

/// The Greenville EPW, written into the cache.
pub fn greenville_epw() -> PathBuf {
    prepare(&three_days(Variant::Open)).weather
}

/// A controller that keeps every observation and answers with `policy`.
pub struct Recording<P> {
    pub seen: Vec<vavswarm_plant::energyplus::Observation>,
    pub policy: P,
}

/// Records every observation while `policy` decides.
pub fn recording<P>(policy: P) -> Recording<P>
where
    P: FnMut(&vavswarm_plant::energyplus::Observation) -> vavswarm_plant::energyplus::Decision
        + Send
        + 'static,
{
    Recording {
        seen: Vec::new(),
        policy,
    }
}

impl<P> vavswarm_plant::energyplus::StepHandler for Recording<P>
where
    P: FnMut(&vavswarm_plant::energyplus::Observation) -> vavswarm_plant::energyplus::Decision
        + Send
        + 'static,
{
    fn decide(
        &mut self,
        obs: &vavswarm_plant::energyplus::Observation,
    ) -> vavswarm_plant::energyplus::Decision {
        self.seen.push(obs.clone());
        (self.policy)(obs)
    }
}

/// Runs `command` to its end; it must succeed (else the test fails showing its stderr).
pub fn succeeded(command: &mut std::process::Command) -> std::process::Output {
    let output = command.output().unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

/// The `vavswarm` binary of this workspace (built by `cargo test --workspace`).
pub fn vavswarm() -> std::process::Command {
    std::process::Command::new(vavswarm_exe())
}

/// The path of the `vavswarm` binary (to run it inside a network namespace).
pub fn vavswarm_exe() -> PathBuf {
    // Test executables live in <target>/<profile>/deps; the binaries one folder up.
    let exe = std::env::current_exe()
        .expect("the test executable's path")
        .parent()
        .and_then(|deps| deps.parent())
        .expect("a target folder")
        .join("vavswarm");
    assert!(
        exe.is_file(),
        "{} is missing: run `cargo test --workspace`",
        exe.display()
    );
    exe
}

/// The pids of the processes whose command line holds every one of `parts`.
pub fn pids_with(parts: &[&str]) -> Vec<u32> {
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
        if parts.iter().all(|part| cmdline.contains(part)) {
            pids.push(pid);
        }
    }
    pids
}

/// Waits until the run in `run_dir` has recorded `steps` steps (its steps.csv has more
/// lines than that).
pub fn wait_for_steps(run_dir: &Path, steps: u64) {
    wait_for_steps_within(run_dir, steps, Duration::from_secs(120));
}

/// [`wait_for_steps`] with a deadline of its own, for a run that starts only after a long
/// one (a training's epoch after its baseline quarter).
pub fn wait_for_steps_within(run_dir: &Path, steps: u64, within: Duration) {
    let deadline = Instant::now() + within;
    while Instant::now() < deadline {
        if std::fs::read_to_string(run_dir.join("steps.csv"))
            .map(|t| t.lines().count() as u64)
            .unwrap_or(0)
            > steps
        {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!(
        "the run in {} never reached step {steps}; its logs end:\n{}",
        run_dir.display(),
        log_tails(run_dir)
    );
}

/// The steps the plant of the run in `run_dir` has applied (its journal's entries).
pub fn plant_steps(run_dir: &Path) -> u64 {
    use vavswarm_proto::Message;
    let bytes = std::fs::read(run_dir.join("plant").join("journal.pb")).unwrap_or_default();
    let mut rest = bytes.as_slice();
    let mut steps = 0;
    while vavswarm_proto::v1::PlantJournalStep::decode_length_delimited(&mut rest).is_ok() {
        steps += 1;
    }
    steps
}

/// Waits until the plant of the run in `run_dir` has applied `steps` steps (whatever the
/// recorder, which may be restarting, has written).
pub fn wait_for_plant_steps(run_dir: &Path, steps: u64) {
    let deadline = Instant::now() + Duration::from_secs(180);
    while Instant::now() < deadline {
        if plant_steps(run_dir) >= steps {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!(
        "the run in {} never reached step {steps}; its logs end:\n{}",
        run_dir.display(),
        log_tails(run_dir)
    );
}

/// The one run in the shared schedule-run folder `shared` (`--baselines`), asserting that each
/// of `links` is a symlink to exactly it.
pub fn links_to_one_run(shared: &Path, links: &[PathBuf]) -> PathBuf {
    let runs: Vec<PathBuf> = std::fs::read_dir(shared)
        .unwrap_or_else(|e| panic!("{}: {e}", shared.display()))
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect();
    assert_eq!(runs.len(), 1, "{runs:?}");
    for link in links {
        let meta = std::fs::symlink_metadata(link).unwrap();
        assert!(meta.file_type().is_symlink(), "{}", link.display());
        assert_eq!(std::fs::read_link(link).unwrap(), runs[0]);
    }
    runs[0].clone()
}

/// A sample of where the tests' two-host split (`[placement] controller = "b"`, zones 3-5 on
/// b) puts the nodes, for [`assert_ran_on`].
pub const SPLIT_SAMPLE: [(&str, &str); 4] = [
    ("a", "plant"),
    ("a", "zone-0"),
    ("b", "controller"),
    ("b", "zone-5"),
];

/// Each `(host, node)` pair's node ran on that host: its log is in `<dir>/<host>/logs` (each
/// host's `launch` or `join` writing into its own folder under `dir`).
pub fn assert_ran_on(dir: &Path, placed: &[(&str, &str)]) {
    for (host, node) in placed {
        assert!(
            dir.join(host)
                .join("logs")
                .join(format!("{node}.log"))
                .is_file(),
            "{node} ran on host {host}"
        );
    }
}

/// The last lines of each node's log in `run_dir`, for a failing test to show what happened
/// (the run folder goes with the test's temporary folder).
pub fn log_tails(run_dir: &Path) -> String {
    file_tails(&run_dir.join("logs"), 4)
}

/// The last `lines` lines of every file in folder `dir`, each under its path.
pub fn file_tails(dir: &Path, lines: usize) -> String {
    let mut tails = String::new();
    let mut logs: Vec<_> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .collect();
    logs.sort();
    for log in logs {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        let all: Vec<&str> = text.lines().collect();
        tails.push_str(&format!("== {}\n", log.display()));
        for line in &all[all.len().saturating_sub(lines)..] {
            tails.push_str(line);
            tails.push('\n');
        }
    }
    tails
}

/// `None` when two CSV texts are equal, else where they first differ: the line number, both
/// lines, and both line counts, for an assertion message.
pub fn csv_difference(got: &str, expected: &str) -> Option<String> {
    if got == expected {
        return None;
    }
    let (g, e): (Vec<&str>, Vec<&str>) = (got.lines().collect(), expected.lines().collect());
    let at = g
        .iter()
        .zip(&e)
        .position(|(a, b)| a != b)
        .unwrap_or(g.len().min(e.len()));
    Some(format!(
        "{} lines against {} expected; first difference at line {}:\n  got      {}\n  expected {}",
        g.len(),
        e.len(),
        at + 1,
        g.get(at).unwrap_or(&"(none)"),
        e.get(at).unwrap_or(&"(none)"),
    ))
}

/// The HVAC electricity (MJ) of `begin`..`end` (MM-DD) through the plant alone, our schedule
/// written through the actuators (what a swarm's schedule controller does), in a process of its
/// own: EnergyPlus runs in one process are bit-exact, runs side by side in one process are not.
pub fn schedule_alone_mj(begin: &str, end: &str) -> f64 {
    let dir = tempfile::tempdir().unwrap();
    let output = succeeded(
        vavswarm()
            .args([
                "simulate",
                "--control",
                "schedule",
                "--begin",
                begin,
                "--end",
                end,
                "--json",
                "--out",
            ])
            .arg(dir.path()),
    );
    let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    report["energy_mj"]["hvac"].as_f64().unwrap()
}
