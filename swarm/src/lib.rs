//! The swarm description: everything a run is, before anything runs.
//!
//! - [`file`]: the swarm file's schema (the bus, timeouts, restarts, hosts and placement,
//!   security, the site, the zones, the controller and shadows, the recorder), its
//!   validation, and the resolved copy each node reads.
//! - `nodes`: each node's own settings, derived once from the file ([`ZoneNodeConfig`],
//!   [`ControllerNodeConfig`], [`ShadowsNodeConfig`], [`RecorderNodeConfig`], [`PlantNodeConfig`], [`SiteNodeConfig`]).
//! - `topology`: the nodes of a swarm as roles, their names, the process kind that plays
//!   each and the role their certificate and the access control know them by.
//! - [`controllers`]: the controller kinds, each one descriptor in one table.

#![warn(unreachable_pub)]

pub mod controllers;
mod file;
mod nodes;
mod topology;

pub use file::{
    BusConfig, BusMode, ClockSource, ControllerSection, Device, Host, NamedController, Restart,
    ShadowController, SiteSection, SwarmFile, Timeouts, Waits, Weekday,
};
pub use nodes::{
    ControllerNodeConfig, FieldDevice, Gathering, NodeBus, PlantNodeConfig, RecorderNodeConfig,
    ShadowsNodeConfig, SiteNodeConfig, ZoneNodeConfig,
};
pub use topology::{NodeKind, Role};
