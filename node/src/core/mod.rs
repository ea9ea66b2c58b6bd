//! One control step's logic with no transport: what the plant, a zone, the controller and
//! the recorder do with a step's messages (a zone's side is `vavswarm_agents::ZoneAgent`). The node loops (`plant.rs`, `zone.rs`, ...) carry
//! these over the bus; the in-process run (`direct.rs`) calls them directly.
//!
//! - [`plant`]: an EnergyPlus observation becomes the site and sensor messages, the zones'
//!   actuations the set points and the step's record; the ledger of a run.
//! - [`controller`]: the controller, and what it leaves at the end of the episode.
//! - [`recorder`]: each record into the KPIs and `steps.csv`, then `summary.json`.

pub(crate) mod controller;
pub(crate) mod plant;
pub(crate) mod recorder;
