//! The experiments, each a command over whole runs: [`simulate`] and [`heat_transfer`] (the
//! plant alone), [`train`] and evaluate (one learning controller over epochs), [`compare`]
//! (every controller on one scenario) and [`study`] (grids of swarm-file fields x seeds, here
//! or on Slurm), with their tables and figures.

#![warn(unreachable_pub)]
// The doc comments of clap arguments are the command's help text, where `<name>` is a placeholder.
#![allow(rustdoc::invalid_html_tags)]

pub mod compare;
pub mod heat_transfer;
pub mod simulate;
pub mod study;
pub mod train;
