//! What the console shows. A node logs everything it does at info level to stderr, which the
//! launcher copies into the node's log file; on the console the launcher shows a progress bar
//! and only the nodes' warnings and errors (everything with `-v`). Colour escapes only go to
//! a terminal.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressStyle};

/// Sets up logging to stderr at the level `-v` flags ask for (RUST_LOG overrides), in colour
/// only when stderr is a terminal.
pub fn init_logging(verbose: u8) {
    let default = match verbose {
        0 => "warn",
        1 => "info",
        2 => "debug,energyplus=info",
        _ => "trace",
    };
    // Every mesh peer warns once that, with gossip off, it "cannot de-duplicate data
    // traversing region gateways": a mesh has none, and gossip stays off (docs/swarm.md).
    // The emulator's BACnet devices warn once each that their vendor id is ASHRAE's (0): an
    // emulated device has no vendor of its own to give.
    let quiet = "zenoh::net::routing::hat::peer=error,bacnet_server::server::lifecycle=error";
    let default = if verbose > 2 {
        default.to_string()
    } else {
        format!("{default},{quiet}")
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(|| LossyStderr)
        .init();
}

/// stderr that never fails. A node's stderr is a pipe to its launcher; once the launcher is
/// gone (killed outright) a write fails, and tracing reports a failed write with a print
/// that panics on the same closed pipe, which ended the node before it could hand its field
/// device back. A line that cannot be written is lost instead.
struct LossyStderr;

impl std::io::Write for LossyStderr {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let _ = std::io::stderr().write_all(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        let _ = std::io::stderr().flush();
        Ok(())
    }
}

/// Whether a node's log line belongs on the console at verbosity `verbose`: its warnings and
/// errors always, its info and debug lines only with `-v`. A line that is not a log record
/// (a panic message, the error a node exits with) always does.
pub fn shows_on_console(line: &str, verbose: u8) -> bool {
    if verbose > 0 {
        return true;
    }
    // tracing's format: `<timestamp> <LEVEL> <target>: <message>`.
    let mut words = line.split_whitespace();
    let (Some(stamp), Some(level)) = (words.next(), words.next()) else {
        return !line.trim().is_empty();
    };
    let is_record = stamp.len() >= 20 && stamp.as_bytes()[4] == b'-' && stamp.contains('T');
    !is_record || matches!(level, "WARN" | "ERROR")
}

/// A progress bar over simulated days (hidden when `show` is false or stderr is no terminal).
pub fn day_progress(days: u32, label: &str, show: bool) -> ProgressBar {
    count_progress(u64::from(days), "day", label, show)
}

/// A progress bar over `total` of `unit` (hidden when `show` is false or stderr is no
/// terminal).
pub fn count_progress(total: u64, unit: &str, label: &str, show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{prefix:>14}} [{{bar:40}}] {unit} {{pos}}/{{len}} ({{elapsed}}, eta {{eta}})"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_prefix(label.to_string());
    bar
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_warnings_errors_and_other_output_reach_the_console() {
        let info = "2026-12-17T05:01:02.123456Z  INFO vavswarm::bus: declared alive node=\"plant\"";
        let warn = "2026-12-17T05:01:02.123456Z  WARN vavswarm::nodes::controller: deciding without every zone's state";
        let error = "2026-12-17T05:01:02.123456Z ERROR zenoh::net: link lost";
        assert!(!shows_on_console(info, 0));
        assert!(shows_on_console(info, 1));
        assert!(shows_on_console(warn, 0));
        assert!(shows_on_console(error, 0));
        assert!(shows_on_console("error: the swarm file has no run id", 0));
        assert!(shows_on_console(
            "thread 'main' panicked at src/x.rs:1:1:",
            0
        ));
        assert!(!shows_on_console("", 0));
    }
}
