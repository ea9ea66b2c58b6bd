//! The learning controllers on the live swarm: `vavswarm train` (epochs resumed from
//! checkpoints), `vavswarm evaluate` (the frozen policy), and `vavswarm compare` running every
//! controller through the same swarm, each for two simulated days.

use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::{Duration, Instant};

use vavswarm_tests::vavswarm;

const STEPS: u64 = 2 * 24 * 12;

fn swarm_file(dir: &Path, name: &str, controller: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    let text = format!(
        "name = \"{name}\"\n[scenario]\nplan = \"plan-a\"\nvariant = \"open\"\nlocation = \"greenville\"\n\
         run_period = {{ begin = \"07-06\", end = \"07-07\" }}\n{controller}\n"
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn ok(output: Output) -> String {
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success(),
        "{}\n{stdout}",
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn episode(run: &Path) -> serde_json::Value {
    json(&run.join("summary.json"))["kpis"]["episodes"][0].clone()
}

#[test]
fn trainings_given_one_baselines_folder_share_one_schedule_run() {
    let dir = tempfile::tempdir().unwrap();
    let tmp = dir.path();
    let swarm = swarm_file(tmp, "dqn-shared", "[controller]\nkind = \"dqn\"\n");
    // Two trainings of the same scenario, the shared folder given relative to where they run.
    let train = |out: &str| {
        let output = vavswarm()
            .current_dir(tmp)
            .args([
                "train",
                "--epochs",
                "1",
                "--in-process",
                "--baselines",
                "shared",
            ])
            .args(["--out", out])
            .arg(&swarm)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
        ok(output);
        stderr
    };
    let first = train("a");
    assert!(first.contains("shared in"), "{first}");
    let second = train("b");
    assert!(
        second.contains("the schedule's run of the same scenario in"),
        "the second training ran the schedule again:\n{second}"
    );
    let links = [
        tmp.join("a").join("baseline"),
        tmp.join("b").join("baseline"),
    ];
    let shared = vavswarm_tests::links_to_one_run(&tmp.join("shared"), &links);
    let shared = std::fs::canonicalize(shared).unwrap();
    for link in &links {
        // It resolves from the training folder, and the saving is against that run.
        assert_eq!(std::fs::canonicalize(link).unwrap(), shared);
        assert_eq!(episode(link)["steps"].as_u64(), Some(STEPS));
    }
}

#[test]
fn the_dqn_trains_epoch_after_epoch_resumes_and_is_evaluated_frozen() {
    let dir = tempfile::tempdir().unwrap();
    // A small learning start so two days teach it something; the rest is the paper's.
    let swarm = swarm_file(
        dir.path(),
        "dqn-test",
        "[controller]\nkind = \"dqn\"\n[controller.learner]\nlearning_starts = 64\nbatch_size = 32\nseed = 3\n",
    );
    let out = dir.path().join("train");
    let train = |args: &[&str]| {
        vavswarm()
            .arg("train")
            .args(args)
            .arg("--out")
            .arg(&out)
            .arg(&swarm)
            .output()
            .unwrap()
    };
    let printed = ok(train(&["--epochs", "2"]));
    assert!(printed.contains("dqn epoch 2:"), "{printed}");

    let first = json(&out.join("epoch-1/controller.json"));
    let second = json(&out.join("epoch-2/controller.json"));
    let updates = |c: &serde_json::Value| c["controller"]["gradient_steps"].as_u64().unwrap();
    // One gradient step per control step once 64 transitions are in; the second epoch
    // starts from the first one's checkpoint, replay included, so it learns from its start.
    assert_eq!(updates(&first), STEPS - 1 - 64 + 1);
    assert_eq!(updates(&second), updates(&first) + STEPS);
    assert_eq!(
        second["started_from"].as_str().map(PathBuf::from),
        Some(out.join("epoch-1/checkpoint"))
    );
    assert_eq!(
        second["controller"]["replay_len"].as_u64(),
        Some(2 * (STEPS - 1))
    );
    for epoch in ["epoch-1", "epoch-2"] {
        let e = episode(&out.join(epoch));
        assert_eq!(e["steps"].as_u64(), Some(STEPS), "{epoch}");
        assert_eq!(e["missed_zone_steps"].as_u64(), Some(0), "{epoch}");
        // The DQN commands comfort policies: flips are counted.
        assert!(e["signal_changes"].as_u64().unwrap() > 0, "{epoch}");
        assert!(out.join(epoch).join("figures/week.png").is_file());
    }
    let csv = std::fs::read_to_string(out.join("epochs.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(out.join("figures/epochs.png").is_file());
    assert!(out.join("figures/epochs.svg").is_file());
    // The reward column is the paper's terms on each record: never positive.
    let steps = std::fs::read_to_string(out.join("epoch-2/steps.csv")).unwrap();
    let rewards: Vec<f64> = steps
        .lines()
        .skip(1)
        .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(rewards.len() as u64, STEPS);
    assert!(rewards.iter().all(|r| *r <= 0.0) && rewards.iter().any(|r| *r < 0.0));

    // Asking for the same epochs again does nothing new.
    let again = ok(train(&["--epochs", "2"]));
    assert!(again.contains("dqn epoch 2:"), "{again}");
    assert_eq!(
        updates(&json(&out.join("epoch-2/controller.json"))),
        updates(&second)
    );

    // Frozen: greedy, no learning, the checkpoint untouched.
    let eval_out = dir.path().join("eval");
    let table = ok(vavswarm()
        .args(["evaluate", "--locations", "greenville", "--checkpoint"])
        .arg(out.join("epoch-2/checkpoint"))
        .arg("--out")
        .arg(&eval_out)
        .arg(&swarm)
        .output()
        .unwrap());
    assert!(table.contains("dqn, frozen"), "{table}");
    let frozen = json(&eval_out.join("greenville/dqn/controller.json"));
    assert_eq!(frozen["controller"]["training"], false);
    assert_eq!(updates(&frozen), updates(&second));
    assert_eq!(
        frozen["controller"]["stats"]["transitions"].as_u64(),
        Some(0)
    );
    assert!(eval_out.join("evaluation.md").is_file());
    assert_eq!(
        episode(&eval_out.join("greenville/dqn"))["steps"].as_u64(),
        Some(STEPS)
    );

    // A third epoch keeping only the newest replay buffer: it still resumes from the second
    // epoch's whole buffer, then the older checkpoints lose theirs and keep their networks.
    let replay = |epoch: &str| out.join(epoch).join("checkpoint/replay.safetensors");
    assert!(replay("epoch-1").is_file() && replay("epoch-2").is_file());
    let printed = ok(train(&["--epochs", "3", "--keep-replay", "last"]));
    assert!(printed.contains("dqn epoch 3:"), "{printed}");
    assert_eq!(
        json(&out.join("epoch-3/controller.json"))["controller"]["replay_len"].as_u64(),
        Some(3 * (STEPS - 1))
    );
    assert!(!replay("epoch-1").exists() && !replay("epoch-2").exists());
    assert!(replay("epoch-3").is_file());
    for epoch in ["epoch-1", "epoch-2", "epoch-3"] {
        let checkpoint = out.join(epoch).join("checkpoint");
        assert!(checkpoint.join("learner.json").is_file(), "{epoch}");
        assert!(checkpoint.join("online.safetensors").is_file(), "{epoch}");
    }
}

#[test]
fn every_controller_runs_through_the_swarm_and_compare_writes_the_table() {
    let dir = tempfile::tempdir().unwrap();
    // The MPC identifies on the first day and is checked on the last six hours of it.
    let swarm = swarm_file(
        dir.path(),
        "cmp-test",
        "[[compare]]\nname = \"schedule\"\nkind = \"schedule\"\n\
         [[compare]]\nname = \"pid\"\nkind = \"pid\"\n\
         [[compare]]\nname = \"mpc\"\nkind = \"mpc\"\nidentification_days = 1.0\nholdout_days = 0.25\n\
         [[compare]]\nname = \"maddpg\"\nkind = \"maddpg\"\nlearning_starts = 64\nbatch_size = 32\nactor_hidden = [32]\ncritic_hidden = [32]\n\
         [[compare]]\nname = \"dqn\"\nkind = \"dqn\"\n",
    );
    let out = dir.path().join("cmp");
    let table = ok(vavswarm()
        .args(["compare", "--seeds", "1", "--epochs", "1", "--out"])
        .arg(&out)
        .arg(&swarm)
        .output()
        .unwrap());
    for kind in ["schedule", "pid", "mpc", "maddpg", "dqn"] {
        assert!(
            table.contains(&format!("| {kind} | vavswarm")),
            "{kind}: {table}"
        );
        assert!(
            table.contains(&format!("| {kind} | paper")),
            "{kind}: {table}"
        );
    }
    let runs = [
        "baseline",
        "pid",
        "mpc/seed-1/frozen",
        "maddpg/seed-1/frozen",
        "dqn/seed-1/frozen",
    ];
    for run in runs {
        let e = episode(&out.join(run));
        assert_eq!(e["steps"].as_u64(), Some(STEPS), "{run}");
        assert_eq!(e["missed_zone_steps"].as_u64(), Some(0), "{run}");
        assert_eq!(e["fallback_zone_steps"].as_u64(), Some(0), "{run}");
        let mj = e["energy"]["hvac_mj"].as_f64().unwrap();
        // Two July days of this office: hundreds of MJ, whoever controls it.
        assert!((100.0..3000.0).contains(&mj), "{run}: {mj} MJ");
        let violation = e["comfort"]["violation_pct"].as_f64().unwrap();
        assert!((0.0..=100.0).contains(&violation), "{run}: {violation}");
    }
    // The schedule sends set points, the others comfort policies.
    assert_eq!(episode(&out.join("baseline"))["signal_changes"], 0);
    assert!(
        episode(&out.join("pid"))["signal_changes"]
            .as_u64()
            .unwrap()
            > 0
    );
    // The MPC identified a model on the bus data and reported its held-out error.
    let mpc = json(&out.join("mpc/seed-1/epoch-1/controller.json"));
    let rmse = mpc["controller"]["identification"]["held_out"]["temperature_rmse_f"]
        .as_f64()
        .unwrap_or_else(|| panic!("no identification report: {mpc}"));
    assert!(rmse.is_finite() && rmse < 5.0, "{rmse}");
    assert!(
        out.join("mpc/seed-1/epoch-1/checkpoint/mpc-model.json")
            .is_file()
    );
    // The learning controllers report their size; MADDPG's critics see all agents.
    let maddpg = json(&out.join("maddpg/seed-1/frozen/controller.json"));
    assert!(maddpg["controller"]["parameters"].as_u64().unwrap() > 0);
    for file in [
        "compare.md",
        "compare.csv",
        "compare.json",
        "figures/compare.png",
        "figures/tradeoff.png",
        "figures/tradeoff.svg",
    ] {
        assert!(out.join(file).is_file(), "{file}");
    }
}

#[test]
fn compare_runs_every_controller_as_trained_in_further_locations() {
    let dir = tempfile::tempdir().unwrap();
    let swarm = swarm_file(
        dir.path(),
        "cmp-places",
        "[[compare]]\nname = \"schedule\"\nkind = \"schedule\"\n\
         [[compare]]\nname = \"optimal-start\"\nkind = \"optimal-start\"\n\
         [[compare]]\nname = \"dqn\"\nkind = \"dqn\"\n\
         [compare.learner]\nlearning_starts = 64\nbatch_size = 32\n",
    );
    let out = dir.path().join("cmp");
    let compare = || {
        vavswarm()
            .args(["compare", "--in-process", "--seeds", "1", "--epochs", "1"])
            .args(["--locations", "phoenix,greenville", "--out"])
            .arg(&out)
            .arg(&swarm)
            .output()
            .unwrap()
    };
    let printed = ok(compare());
    // Greenville is the file's own location: trained there, not a second time.
    assert!(!out.join("greenville").exists());
    let phoenix = out.join("phoenix");
    for run in ["baseline", "optimal-start", "dqn/seed-1"] {
        let e = episode(&phoenix.join(run));
        assert_eq!(e["steps"].as_u64(), Some(STEPS), "{run}");
        assert_eq!(e["missed_zone_steps"].as_u64(), Some(0), "{run}");
    }
    // Phoenix's schedule is its own baseline: another climate, another energy.
    let mj = |run: &Path| episode(run)["energy"]["hvac_mj"].as_f64().unwrap();
    assert_ne!(mj(&phoenix.join("baseline")), mj(&out.join("baseline")));
    // The DQN in Phoenix is the one trained in Greenville, frozen: no training there.
    assert!(!phoenix.join("dqn/seed-1/epoch-1").exists());
    let ran = std::fs::read_to_string(phoenix.join("dqn/seed-1/swarm.toml")).unwrap();
    let trained = out.join("dqn/seed-1/epoch-1/checkpoint");
    assert!(
        ran.contains(&format!("{:?}", trained.display().to_string())),
        "the Phoenix run did not start from {}:\n{ran}",
        trained.display()
    );
    let frozen = json(&phoenix.join("dqn/seed-1/controller.json"));
    assert_eq!(frozen["controller"]["training"], false);
    assert_eq!(
        frozen["controller"]["stats"]["transitions"].as_u64(),
        Some(0)
    );
    // Each location has its table, and one table sets them side by side.
    for file in [
        "compare.md",
        "phoenix/compare.md",
        "phoenix/figures/tradeoff.png",
    ] {
        assert!(out.join(file).is_file(), "{file}");
    }
    let side = std::fs::read_to_string(out.join("locations.md")).unwrap();
    assert!(side.contains("greenville (trained) saving %"), "{side}");
    assert!(side.contains("phoenix (unseen) saving %"), "{side}");
    assert!(side.contains("- phoenix: "), "{side}");
    assert!(printed.contains("Best on each measure"), "{printed}");
    // A second call reuses every run.
    let again = compare();
    assert!(
        !String::from_utf8_lossy(&again.stderr).contains("in this process"),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert_eq!(ok(again), printed);
}

#[test]
fn in_process_runs_record_exactly_what_the_swarm_records() {
    let dir = tempfile::tempdir().unwrap();
    // A seeded DQN learning from its first steps: any difference in what the controller
    // saw, decided or learnt, in what the zone agents applied or the recorder wrote, shows.
    let swarm = swarm_file(
        dir.path(),
        "same-records",
        "[controller]\nkind = \"dqn\"\n[controller.learner]\nlearning_starts = 32\nbatch_size = 16\nseed = 5\n",
    );
    let run = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        ok(vavswarm()
            .args(["launch", "--quiet", "--run-id", "same-records", "--out"])
            .arg(&out)
            .args(extra)
            .arg(&swarm)
            .output()
            .unwrap());
        out
    };
    let bus = run("bus", &[]);
    let direct = run("direct", &["--in-process"]);
    let steps = |run: &Path| std::fs::read_to_string(run.join("steps.csv")).unwrap();
    assert_eq!(steps(&bus).lines().count() as u64, STEPS + 1);
    assert!(
        steps(&bus) == steps(&direct),
        "steps.csv differs between the swarm and the in-process run"
    );
    assert_eq!(episode(&bus), episode(&direct));
    let updates =
        |run: &Path| json(&run.join("controller.json"))["controller"]["gradient_steps"].clone();
    assert_eq!(updates(&bus), updates(&direct));
    assert_eq!(updates(&direct).as_u64(), Some(STEPS - 1 - 32 + 1));
    assert!(direct.join("checkpoint/learner.json").exists());
}

#[test]
fn a_killed_train_leaves_no_run_going() {
    let dir = tempfile::tempdir().unwrap();
    let swarm = dir.path().join("orphan.toml");
    std::fs::write(
        &swarm,
        "name = \"orphan\"\n[scenario]\nplan = \"plan-a\"\nvariant = \"open\"\n\
         location = \"greenville\"\nrun_period = { begin = \"01-01\", end = \"03-31\" }\n",
    )
    .unwrap();
    let out = dir.path().join("train");
    let train_in_background = || {
        vavswarm()
            .arg("train")
            .arg(&swarm)
            .args(["--epochs", "1", "--in-process", "--out"])
            .arg(&out)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap()
    };
    let mut train = train_in_background();
    // The schedule's run of the same quarter, the train's first child.
    let baseline = out.join("baseline");
    vavswarm_tests::wait_for_steps(&baseline, 100);
    let out_arg = baseline.display().to_string();
    let child_launches = || vavswarm_tests::pids_with(&["launch", &out_arg]).len();
    assert_eq!(child_launches(), 1, "the baseline runs as a child launch");
    train.kill().unwrap(); // SIGKILL: train can tell its child nothing
    let _ = train.wait();
    let deadline = Instant::now() + Duration::from_secs(10);
    while child_launches() > 0 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    assert_eq!(
        child_launches(),
        0,
        "the run outlived the train that started it"
    );
    let steps = std::fs::read_to_string(baseline.join("steps.csv")).unwrap();
    assert!(
        steps.lines().count() > 100 && steps.lines().count() < 90 * 24 * 12,
        "stopped part-way, records kept"
    );
    // The part-way run has its summary, but the train started again runs it to the end
    // instead of taking it for the quarter's baseline.
    assert!(baseline.join("summary.json").is_file());
    let mut again = train_in_background();
    // The epoch starts once the baseline is done (a quarter in a debug build, on shared
    // cores: give it time).
    vavswarm_tests::wait_for_steps_within(&out.join("epoch-1"), 0, Duration::from_secs(600));
    again.kill().unwrap();
    let _ = again.wait();
    let steps = std::fs::read_to_string(baseline.join("steps.csv")).unwrap();
    assert_eq!(steps.lines().count(), 90 * 24 * 12 + 1, "the whole quarter");
    assert_eq!(json(&baseline.join("plant.json"))["stopped_early"], false);
}
