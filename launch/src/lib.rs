//! The `vavswarm` command as a library: the swarm file, the bus, the node processes, the
//! supervisor, the in-process run, the experiment drivers and the benchmarks.
//!
//! Where a control step goes (start with [`direct`], which shows a whole step in one place):
//! - [`step`]: an EnergyPlus observation becomes the site and sensor messages, and the
//!   actuations of the step become its record; shared by the swarm and the in-process run.
//! - [`nodes`]: the processes of a swarm (plant, zones, controller, recorder), each one loop
//!   over the events of its [`bus`] subscriptions, handing each to the plain-Rust logic of
//!   `vavswarm-agents`.
//! - [`launcher`]: `vavswarm launch`, which starts and supervises the nodes.
//! - [`swarm`]: the swarm file; [`controllers`]: the controller kinds and their one factory.
//! - [`simulate`], [`heat_transfer`], [`train`], [`compare`], [`study`]: the experiment commands;
//!   [`bench`]: the benchmarks.
//! - [`security`]: TLS with mutual authentication, access control by role and user/password
//!   authentication, for swarms that span hosts (`vavswarm certs`).

pub mod bench;
pub mod bus;
pub mod cli;
pub mod compare;
pub mod console;
pub mod controllers;
pub mod direct;
pub mod emulate;
pub mod heat_transfer;
pub mod journal;
pub mod launcher;
pub mod netns;
pub mod nodes;
pub mod output;
pub mod security;
pub mod simulate;
pub mod step;
pub mod steps_csv;
pub mod study;
pub mod swarm;
pub mod train;

/// The loaded engine, found or provisioned.
pub fn engine() -> anyhow::Result<vavswarm_plant::energyplus::Engine> {
    use anyhow::Context;
    vavswarm_plant::energyplus::Engine::find_or_provision().context("EnergyPlus 25.2 is needed")
}
