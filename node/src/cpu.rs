//! What a node process cost: CPU time and context switches, read from Linux's `/proc/self`
//! (nothing on other systems). The swarm benchmark adds them up per step.

use std::path::Path;

use serde::{Deserialize, Serialize};

/// One process's CPU use since it started.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ProcessCpu {
    /// CPU time in user space, s.
    pub user_s: f64,
    /// CPU time in the kernel, s.
    pub system_s: f64,
    /// Times the process gave up the CPU to wait (summed over its threads).
    pub voluntary_switches: u64,
    /// Times the scheduler took the CPU away.
    pub involuntary_switches: u64,
}

impl ProcessCpu {
    /// This process's figures, if `/proc` has them.
    pub(crate) fn of_this_process() -> Option<ProcessCpu> {
        let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
        let mut cpu = parse_stat(&stat)?;
        // Per-thread counts: the process-wide lines of /proc/self/status count only the
        // main thread, and zenoh's work is on its own threads.
        let tasks = std::fs::read_dir("/proc/self/task").ok()?;
        for task in tasks.flatten() {
            if let Ok(status) = std::fs::read_to_string(task.path().join("status")) {
                let (v, n) = parse_switches(&status);
                cpu.voluntary_switches += v;
                cpu.involuntary_switches += n;
            }
        }
        Some(cpu)
    }
}

/// Writes this process's figures to `<run_dir>/cpu/<name>.json`, for `vavswarm bench swarm`
/// (best effort: they are not a result of the run).
pub fn record(run_dir: &Path, name: &str) {
    let Some(cpu) = ProcessCpu::of_this_process() else {
        return;
    };
    let dir = run_dir.join("cpu");
    let written = std::fs::create_dir_all(&dir)
        .map_err(anyhow::Error::from)
        .and_then(|()| vavswarm_run::write_json(&dir.join(format!("{name}.json")), &cpu));
    if let Err(e) = written {
        tracing::debug!("cannot write {name}'s CPU use: {e:#}");
    }
}

/// utime and stime of a `/proc/<pid>/stat` line (fields 14 and 15, in clock ticks of 1/100 s,
/// the value on every Linux this runs on).
fn parse_stat(stat: &str) -> Option<ProcessCpu> {
    // The command name (field 2) may hold spaces and parentheses: split after its last ')'.
    let rest = &stat[stat.rfind(')')? + 1..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // `rest` starts at field 3 (state), so field n is fields[n - 3].
    let ticks = |n: usize| fields.get(n - 3)?.parse::<f64>().ok();
    Some(ProcessCpu {
        user_s: ticks(14)? / 100.0,
        system_s: ticks(15)? / 100.0,
        ..ProcessCpu::default()
    })
}

fn parse_switches(status: &str) -> (u64, u64) {
    let field = |name: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or(0)
    };
    (
        field("voluntary_ctxt_switches:"),
        field("nonvoluntary_ctxt_switches:"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stat_line_with_spaces_in_the_name() {
        let line = "42 (vav swarm) S 1 42 42 0 -1 4194304 100 0 0 0 250 75 0 0 20 0 9 0 1 2 3";
        let cpu = parse_stat(line).unwrap();
        assert_eq!(cpu.user_s, 2.5);
        assert_eq!(cpu.system_s, 0.75);
    }

    #[test]
    fn switch_counts() {
        let status = "Name:\tx\nvoluntary_ctxt_switches:\t17\nnonvoluntary_ctxt_switches:\t3\n";
        assert_eq!(parse_switches(status), (17, 3));
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn this_process_has_figures() {
        let cpu = ProcessCpu::of_this_process().unwrap();
        assert!(cpu.user_s >= 0.0 && cpu.voluntary_switches + cpu.involuntary_switches > 0);
    }
}
