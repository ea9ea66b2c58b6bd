//! `vavswarm bench zenoh-probe` as a test's zenoh session inside a host's namespace: a router, a
//! node's client, or an intruder, with what it prints taken in line by line.

use std::io::{BufRead, BufReader};
use std::process::{Child, ExitStatus, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::netns::Host;

/// Long enough for a loaded machine; a healthy session opens in a second or two.
pub const PATIENCE: Duration = Duration::from_secs(90);

/// One `vavswarm bench zenoh-probe` inside a host's namespace; killed when dropped.
pub struct Probe {
    name: String,
    child: Child,
    lines: Receiver<String>,
    /// Every line it printed that was taken in so far.
    pub seen: Vec<String>,
    stderr: Arc<Mutex<String>>,
}

impl Probe {
    pub fn start(host: &Host, name: &str, args: &[&str]) -> Probe {
        let mut child = host
            .command(crate::vavswarm_exe())
            .args(["bench", "zenoh-probe"])
            // The swarm's default transport: TLS and the access control must work with it.
            .arg("--low-latency")
            .args(args)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start probe {name}: {e}"));
        let (tx, lines) = channel();
        let stdout = child.stdout.take().unwrap();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    return;
                }
            }
        });
        let stderr = Arc::new(Mutex::new(String::new()));
        let sink = stderr.clone();
        let pipe = child.stderr.take().unwrap();
        std::thread::spawn(move || {
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                let mut sink = sink.lock().unwrap();
                sink.push_str(&line);
                sink.push('\n');
            }
        });
        Probe {
            name: name.to_string(),
            child,
            lines,
            seen: Vec::new(),
            stderr,
        }
    }

    /// Whether the probe still runs (a session that opened and was not closed on it).
    pub fn running(&mut self) -> bool {
        self.child.try_wait().unwrap().is_none()
    }

    pub fn stderr(&self) -> String {
        self.stderr.lock().unwrap().clone()
    }

    /// Takes in what the probe printed so far.
    pub fn drain(&mut self) {
        while let Ok(line) = self.lines.try_recv() {
            self.seen.push(line);
        }
    }

    /// Waits until the probe has printed `count` lines equal to `line`.
    pub fn wait_for(&mut self, line: &str, count: usize) {
        let deadline = Instant::now() + PATIENCE;
        loop {
            if self.seen.iter().filter(|l| *l == line).count() >= count {
                return;
            }
            match self.lines.recv_timeout(Duration::from_millis(100)) {
                Ok(l) => self.seen.push(l),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => panic!(
                    "probe {} ended before printing {line:?} {count} times; it printed {:?}; stderr:\n{}",
                    self.name,
                    self.seen,
                    self.stderr()
                ),
            }
            assert!(
                Instant::now() < deadline,
                "probe {} never printed {line:?} {count} times; it printed {:?}; stderr:\n{}",
                self.name,
                self.seen,
                self.stderr()
            );
        }
    }

    pub fn wait_open(&mut self) {
        let deadline = Instant::now() + PATIENCE;
        while !self.seen.iter().any(|l| l.starts_with("OPEN ")) {
            match self.lines.recv_timeout(Duration::from_millis(100)) {
                Ok(l) => self.seen.push(l),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    panic!("probe {} did not open:\n{}", self.name, self.stderr())
                }
            }
            assert!(
                Instant::now() < deadline,
                "probe {} never opened",
                self.name
            );
        }
    }

    /// Waits for the probe to exit by itself.
    pub fn wait_exit(&mut self) -> ExitStatus {
        let deadline = Instant::now() + PATIENCE;
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                // Let the reader threads finish with what it printed.
                std::thread::sleep(Duration::from_millis(50));
                self.drain();
                return status;
            }
            assert!(
                Instant::now() < deadline,
                "probe {} is still running; stderr:\n{}",
                self.name,
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Probe {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
