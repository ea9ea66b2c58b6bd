//! A Python virtual environment with pymodbus and bacpypes3, for the interoperability tests.
//!
//! Created (or reused) under the vavswarm cache, `$VAVSWARM_HOME` or
//! `$XDG_CACHE_HOME/vavswarm` (`~/.cache/vavswarm`), as `pyenv/`, with the pinned packages
//! installed from PyPI. A missing package is installed, never skipped; a failed install fails
//! the test with pip's message.

use std::fs::{self, File};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The packages and versions the tests were written against.
pub const PACKAGES: [&str; 2] = ["pymodbus==3.16.1", "bacpypes3==0.0.110"];

fn cache_home() -> PathBuf {
    if let Some(home) = std::env::var_os("VAVSWARM_HOME").filter(|v| !v.is_empty()) {
        return PathBuf::from(home);
    }
    std::env::var_os("XDG_CACHE_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir)
        .join("vavswarm")
}

fn has_packages(python: &Path) -> bool {
    let check = "import importlib.metadata as m, sys\n\
                 want = dict(p.split('==') for p in sys.argv[1:])\n\
                 sys.exit(0 if all(m.version(k) == v for k, v in want.items()) else 1)";
    Command::new(python)
        .arg("-c")
        .arg(check)
        .args(PACKAGES)
        .output()
        .is_ok_and(|o| o.status.success())
}

fn run(cmd: &mut Command, what: &str) {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {what} ({e}); install python3 with venv and pip"));
    assert!(
        out.status.success(),
        "{what} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The environment's interpreter, the packages installed (safe from many tests at once).
pub fn python() -> PathBuf {
    let cache = cache_home();
    fs::create_dir_all(&cache).unwrap_or_else(|e| panic!("cannot create {}: {e}", cache.display()));
    let env = cache.join("pyenv");
    let python = env.join("bin").join("python");
    if has_packages(&python) {
        return python;
    }
    let lock_path = cache.join("pyenv.lock");
    let lock = File::create(&lock_path)
        .unwrap_or_else(|e| panic!("cannot create {}: {e}", lock_path.display()));
    lock.lock()
        .unwrap_or_else(|e| panic!("cannot lock {}: {e}", lock_path.display()));
    if has_packages(&python) {
        return python;
    }
    if !python.exists() {
        let system = std::env::var("VAVSWARM_PYTHON").unwrap_or_else(|_| "python3".into());
        eprintln!(
            "vavswarm: creating a Python environment in {}",
            env.display()
        );
        run(
            Command::new(&system).args(["-m", "venv"]).arg(&env),
            &format!("`{system} -m venv`"),
        );
    }
    eprintln!(
        "vavswarm: installing {} into {}",
        PACKAGES.join(" "),
        env.display()
    );
    run(
        Command::new(&python)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
            ])
            .args(PACKAGES),
        &format!("pip install {}", PACKAGES.join(" ")),
    );
    assert!(
        has_packages(&python),
        "{} installed, but Python does not see them",
        PACKAGES.join(" ")
    );
    python
}

/// Runs a script of `tests/py/` with arguments; returns its standard output, failing the test
/// with its output when it fails or runs over a minute.
pub async fn script(name: &str, args: &[String]) -> String {
    let name = name.to_string();
    let args = args.to_vec();
    tokio::task::spawn_blocking(move || run_script(&name, &args))
        .await
        .expect("the script runner does not panic")
}

fn run_script(name: &str, args: &[String]) -> String {
    use std::io::Read;
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let python = python();
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("py")
        .join(name);
    let mut child = Command::new(&python)
        .arg(&path)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", path.display()));
    let deadline = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(status) = child.try_wait().expect("the script can be waited for") {
            break status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{name} did not finish within 60 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut stdout = String::new();
    let mut stderr = String::new();
    if let Some(mut o) = child.stdout.take() {
        let _ = o.read_to_string(&mut stdout);
    }
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut stderr);
    }
    assert!(
        status.success(),
        "{name} failed ({status}):\n{stdout}\n{stderr}"
    );
    stdout
}

/// A script of `tests/py/` serving until dropped (its stdin is closed, then it is killed).
pub struct Served {
    child: std::process::Child,
}

impl Served {
    /// Starts the script and waits (up to a minute) for its "ready" line.
    pub fn start(name: &str, args: &[String]) -> Served {
        use std::io::{BufRead, BufReader};
        use std::process::Stdio;
        let python = python();
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests")
            .join("py")
            .join(name);
        let mut child = Command::new(&python)
            .arg(&path)
            .args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot run {}: {e}", path.display()));
        let stdout = child.stdout.take().expect("piped");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut lines = BufReader::new(stdout).lines();
            let first = lines.next();
            let _ = tx.send(first);
            // Keep draining so the script never blocks on a full pipe.
            for _ in lines {}
        });
        let served = Served { child };
        match rx.recv_timeout(std::time::Duration::from_secs(60)) {
            Ok(Some(Ok(line))) if line.trim() == "ready" => served,
            other => panic!("{name} did not get ready: {other:?}"),
        }
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        drop(self.child.stdin.take());
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
        while std::time::Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
