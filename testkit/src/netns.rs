//! Network namespaces as hosts, for the multi-host tests and `vavswarm bench hosts`: each
//! namespace a host with its own address, all on one bridge, made by the test or the bench and
//! deleted when it ends (also after a panic).
//!
//! The bridge lives in a namespace of its own (the "switch"), each host's `eth0` is one end of
//! a veth pair whose other end is a port of that bridge, so nothing is added to the machine's
//! own network and two networks made side by side (tests running at once) cannot clash, even
//! with the same addresses. Cutting a host's cable is setting its switch port down.
//!
//! Needs root and iproute2's `ip` (`tc`, `iptables` and `nft` are not used: delay comes from
//! the tests' delaying proxy, faults from links set down and killed processes). Without
//! them, [`Network::new`] fails with a message saying so; the tests fail, never skip.

use std::ffi::OsStr;
use std::net::Ipv4Addr;
use std::path::PathBuf;
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The prefix of every namespace these tests make, so leftovers can be found.
const PREFIX: &str = "vst-";

/// What went wrong making or using a network.
#[derive(Debug, thiserror::Error)]
pub enum NetnsError {
    #[error(
        "cannot make network namespaces: `{command}` failed: {stderr}. The multi-host tests need root and iproute2's `ip netns` (CI runs them as root): run them as root"
    )]
    Refused { command: String, stderr: String },
    #[error("`{command}` failed: {stderr}")]
    Failed { command: String, stderr: String },
    #[error("cannot run `{command}`: {source} (is iproute2 installed?)")]
    Spawn {
        command: String,
        source: std::io::Error,
    },
    #[error("cannot enter network namespace {namespace}: {message}")]
    Enter { namespace: String, message: String },
}

/// Runs `ip` with `args`, returning its stdout.
fn ip(args: &[&str]) -> Result<String, NetnsError> {
    let command = format!("ip {}", args.join(" "));
    let output = Command::new("ip")
        .args(args)
        .output()
        .map_err(|source| NetnsError::Spawn {
            command: command.clone(),
            source,
        })?;
    if output.status.success() {
        Ok(String::from_utf8_lossy(&output.stdout).into_owned())
    } else {
        Err(NetnsError::Failed {
            command,
            stderr: String::from_utf8_lossy(&output.stderr).trim().to_string(),
        })
    }
}

/// One host of a [`Network`]: a namespace with `lo` and `eth0` up, `eth0` at `address`/24.
#[derive(Debug, Clone)]
pub struct Host {
    namespace: String,
    address: Ipv4Addr,
    /// Its bridge port, in the switch's namespace.
    port: String,
}

impl Host {
    /// The namespace's name (for `ip netns exec`, or [`in_namespace`]).
    pub fn namespace(&self) -> &str {
        &self.namespace
    }

    /// The host's address on the network.
    pub fn address(&self) -> Ipv4Addr {
        self.address
    }

    /// A command that runs `program` inside this host's namespace.
    pub fn command(&self, program: impl AsRef<OsStr>) -> Command {
        let mut command = Command::new("ip");
        command
            .args(["netns", "exec", &self.namespace])
            .arg(program);
        command
    }
}

/// Hosts on one bridge, deleted (with every process still inside) when dropped.
#[derive(Debug)]
pub struct Network {
    switch: String,
    switch_address: Ipv4Addr,
    hosts: Vec<Host>,
}

impl Network {
    /// `hosts` hosts at 10.77.0.1, 10.77.0.2, ... on one bridge; the switch's own address on
    /// the bridge is 10.77.0.254 (for a proxy between hosts, run in [`Network::switch`]).
    pub fn new(hosts: usize) -> Result<Network, NetnsError> {
        assert!((1..=200).contains(&hosts), "1 to 200 hosts, not {hosts}");
        remove_leftovers();
        static SEQUENCE: AtomicUsize = AtomicUsize::new(0);
        let tag = format!(
            "{PREFIX}{}-{}",
            std::process::id(),
            SEQUENCE.fetch_add(1, Ordering::Relaxed)
        );
        let switch = format!("{tag}-sw");
        ip(&["netns", "add", &switch]).map_err(|e| match e {
            NetnsError::Failed { command, stderr } => NetnsError::Refused { command, stderr },
            other => other,
        })?;
        // From here on, a failure deletes what was made (the Drop of `network`).
        let mut network = Network {
            switch: switch.clone(),
            switch_address: Ipv4Addr::new(10, 77, 0, 254),
            hosts: Vec::new(),
        };
        let sw = switch.as_str();
        ip(&["-n", sw, "link", "set", "lo", "up"])?;
        ip(&["-n", sw, "link", "add", "br0", "type", "bridge"])?;
        ip(&["-n", sw, "addr", "add", "10.77.0.254/24", "dev", "br0"])?;
        ip(&["-n", sw, "link", "set", "br0", "up"])?;
        for i in 0..hosts {
            let namespace = format!("{tag}-h{}", i + 1);
            ip(&["netns", "add", &namespace])?;
            let host = Host {
                namespace,
                address: Ipv4Addr::new(10, 77, 0, i as u8 + 1),
                port: format!("p{}", i + 1),
            };
            network.hosts.push(host.clone());
            let ns = host.namespace.as_str();
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
            // Both ends are named inside their own namespaces, so no name is taken in the
            // machine's own namespace, and networks side by side do not clash.
            ip(&[
                "-n", sw, "link", "add", &host.port, "type", "veth", "peer", "name", "eth0",
                "netns", ns,
            ])?;
            ip(&["-n", sw, "link", "set", &host.port, "master", "br0"])?;
            ip(&["-n", sw, "link", "set", &host.port, "up"])?;
            let cidr = format!("{}/24", host.address);
            ip(&["-n", ns, "addr", "add", &cidr, "dev", "eth0"])?;
            ip(&["-n", ns, "link", "set", "eth0", "up"])?;
        }
        Ok(network)
    }

    /// Every host, in order (host 0 is at 10.77.0.1).
    pub fn hosts(&self) -> &[Host] {
        &self.hosts
    }

    /// Host `i` (from 0).
    pub fn host(&self, i: usize) -> &Host {
        &self.hosts[i]
    }

    /// The switch's namespace: it holds the bridge and reaches every host.
    pub fn switch(&self) -> &str {
        &self.switch
    }

    /// The switch's own address on the bridge.
    pub fn switch_address(&self) -> Ipv4Addr {
        self.switch_address
    }

    /// Plugs host `i`'s cable back in (`up`) or pulls it out: its bridge port set up or down.
    /// Its TCP connections stay open, as over a real cut cable, until their owners give up.
    pub fn set_link(&self, i: usize, up: bool) -> Result<(), NetnsError> {
        let state = if up { "up" } else { "down" };
        ip(&[
            "-n",
            &self.switch,
            "link",
            "set",
            &self.hosts[i].port,
            state,
        ])
        .map(drop)
    }
}

impl Drop for Network {
    fn drop(&mut self) {
        for namespace in self
            .hosts
            .iter()
            .map(|h| h.namespace.as_str())
            .chain([self.switch.as_str()])
        {
            if let Err(e) = delete(namespace) {
                eprintln!("netns: {e}");
            }
        }
    }
}

/// Kills every process in `namespace` (a namespace lives on while a process is in it), then
/// deletes it.
fn delete(namespace: &str) -> Result<(), NetnsError> {
    kill_inside(namespace);
    ip(&["netns", "del", namespace]).map(drop)
}

fn kill_inside(namespace: &str) {
    let Ok(pids) = ip(&["netns", "pids", namespace]) else {
        return;
    };
    for pid in pids
        .split_whitespace()
        .filter_map(|p| p.parse::<i32>().ok())
    {
        let _ = nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(pid),
            nix::sys::signal::Signal::SIGKILL,
        );
    }
}

/// Deletes the namespaces of test processes that are gone (killed before they could clean up).
fn remove_leftovers() {
    let Ok(list) = ip(&["netns", "list"]) else {
        return;
    };
    for name in list.lines().filter_map(|l| l.split_whitespace().next()) {
        let Some(rest) = name.strip_prefix(PREFIX) else {
            continue;
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        if !PathBuf::from(format!("/proc/{pid}")).exists() {
            let _ = delete(name);
        }
    }
}

/// Runs `f` on a thread inside network namespace `namespace`: every socket it makes belongs
/// to that namespace (and keeps to it when used from other threads afterwards).
pub fn in_namespace<T: Send>(
    namespace: &str,
    f: impl FnOnce() -> T + Send,
) -> Result<T, NetnsError> {
    let enter_err = |message: String| NetnsError::Enter {
        namespace: namespace.to_string(),
        message,
    };
    let file = std::fs::File::open(format!("/run/netns/{namespace}"))
        .map_err(|e| enter_err(e.to_string()))?;
    std::thread::scope(|scope| {
        scope
            .spawn(move || {
                // A thread's network namespace is its own: the test's other threads stay put.
                nix::sched::setns(&file, nix::sched::CloneFlags::CLONE_NEWNET)
                    .map_err(|e| enter_err(e.to_string()))?;
                Ok(f())
            })
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn network(hosts: usize) -> Network {
        Network::new(hosts).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn hosts_reach_each_other_until_a_cable_is_pulled_and_everything_goes_on_drop() {
        let net = network(3);
        let names: Vec<String> = net.hosts().iter().map(|h| h.namespace.clone()).collect();
        let (a, b) = (net.host(0), net.host(1));
        assert_eq!(b.address(), Ipv4Addr::new(10, 77, 0, 2));
        // TCP both ways through the bridge (no ping needed on the machine).
        let listener = in_namespace(b.namespace(), || {
            std::net::TcpListener::bind((b.address(), 0))
        })
        .unwrap()
        .unwrap();
        let port = listener.local_addr().unwrap().port();
        let connect = |timeout_s: u64| {
            in_namespace(a.namespace(), || {
                std::net::TcpStream::connect_timeout(
                    &(b.address(), port).into(),
                    std::time::Duration::from_secs(timeout_s),
                )
            })
            .unwrap()
        };
        connect(10).expect("host 1 reaches host 2");
        net.set_link(1, false).unwrap();
        assert!(connect(1).is_err(), "host 2's cable is out");
        net.set_link(1, true).unwrap();
        connect(10).expect("host 2's cable is back");
        // The machine's own namespace cannot reach the hosts.
        assert!(
            std::net::TcpStream::connect_timeout(
                &(b.address(), port).into(),
                std::time::Duration::from_millis(300)
            )
            .is_err()
        );
        let sleeper = a.command("sleep").arg("600").spawn().unwrap();
        // `ip netns exec` enters the namespace after the spawn returns: wait until it is in
        // (a process not yet in when the namespace goes is not one the drop can find).
        let inside = |pid: u32| {
            ip(&["netns", "pids", a.namespace()])
                .unwrap()
                .split_whitespace()
                .any(|p| p == pid.to_string())
        };
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
        while !inside(sleeper.id()) {
            assert!(
                std::time::Instant::now() < deadline,
                "sleep never entered {}",
                a.namespace()
            );
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        drop(listener);
        drop(net);
        let list = ip(&["netns", "list"]).unwrap();
        for name in &names {
            assert!(!list.contains(name.as_str()), "{name} left behind:\n{list}");
        }
        // The process inside was killed with its namespace.
        let mut sleeper = sleeper;
        let status = sleeper.wait().unwrap();
        assert!(!status.success());
    }

    #[test]
    fn a_panicking_test_still_deletes_its_namespaces() {
        let names = std::sync::Mutex::new(Vec::new());
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let net = network(2);
            names
                .lock()
                .unwrap()
                .extend(net.hosts().iter().map(|h| h.namespace.clone()));
            names.lock().unwrap().push(net.switch().to_string());
            panic!("a test failing with its network up");
        }));
        assert!(outcome.is_err());
        let list = ip(&["netns", "list"]).unwrap();
        let names = names.into_inner().unwrap();
        assert_eq!(names.len(), 3);
        for name in &names {
            assert!(!list.contains(name.as_str()), "{name} left behind:\n{list}");
        }
    }
}
