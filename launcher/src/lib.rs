//! The launcher: `vavswarm launch` and `vavswarm join` start a swarm's nodes as processes,
//! supervise them with their restart policies and report the run (`launch`); `vavswarm
//! emulate` serves a scenario as field devices for a swarm to run against ([`emulate`]).

#![warn(unreachable_pub)]
// The doc comments of clap arguments are the command's help text, where `<name>` is a placeholder.
#![allow(rustdoc::invalid_html_tags)]

pub mod emulate;
mod launch;

pub use launch::{LaunchArgs, node_command_in, run};
