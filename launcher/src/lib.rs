//! The launcher: `vavswarm launch` and `vavswarm join` start a swarm's nodes as processes,
//! supervise them with their restart policies and report the run ([`launch`]); `vavswarm
//! emulate` serves a scenario as field devices for a swarm to run against ([`emulate`]).

pub mod emulate;
pub mod launch;

pub use launch::*;
