//! The launcher: `vavswarm launch` and `vavswarm join` start a swarm's nodes as processes,
//! supervise them with their restart policies and report the run (`launch`); `vavswarm
//! emulate` serves a scenario as field devices for a swarm to run against ([`emulate`]);
//! `vavswarm relinquish` hands a swarm's zone devices back after a crash ([`relinquish`]).

#![warn(unreachable_pub)]
// The doc comments of clap arguments are the command's help text, where `<name>` is a placeholder.
#![allow(rustdoc::invalid_html_tags)]

pub mod emulate;
mod handback;
mod launch;

pub use handback::{RelinquishArgs, run as relinquish};
pub use launch::{LaunchArgs, node_command_in, run};
