//! [`MpcController`]: the paper's MPC row, a model-predictive controller over the same joint
//! ON/OFF action and the same loss as the DQN. Read in this order:
//!
//! - [`config`]: the configuration ([`MpcConfig`]), with defaults and meanings;
//! - [`model`]: the thermal and energy model and its ridge least-squares fit;
//! - [`identify`]: the protocol's identification: the exciting policy, the samples, the fit
//!   and the re-identifications;
//! - [`search`]: the loss of a plan over the horizon and the move-blocked search;
//! - [`controller`]: [`MpcController`], identification then control, as a
//!   [`Controller`](crate::controller::Controller).
//!
//! **Protocol.** For `identification_days` of simulated time it applies an exciting policy:
//! ON in working hours and OFF otherwise, with each zone's policy inverted during random
//! spells (a seeded two-state Markov chain per zone: a spell starts with probability
//! `excite_start_prob` per step and ends with `excite_stop_prob`, about a quarter of the
//! time in spells of some 35 minutes). Each step's transition, as it crossed the bus, is a
//! sample: the temperatures, outdoor dry-bulb and working hours of the previous step, the
//! policies the zones report were in force during it, and this step's temperatures and
//! `hvac_energy_j`. At the end it fits the model on all but the last `holdout_days`, reports
//! the one-step errors on those ([`IdentificationReport`]), refits on every sample and
//! controls. A fit that fails (too few usable samples) is retried a simulated day later.
//! While controlling it keeps recording, and every `refit_every_days` re-identifies on the
//! last `refit_window_days` (the rule of [`identify`] keeps a worse fit out): the building
//! of January is not the building of July, and a model identified in January lets the
//! zones overheat in summer.
//! [`MpcController::with_model`] skips identification with a model saved from another run
//! ([`ThermalModel::to_json`] / [`ThermalModel::from_json`]).
//!
//! **Control.** Each step: the forecast (outdoor dry-bulb by persistence, the current value
//! held over the horizon; working hours from the site's flag now and from the calendar,
//! weekdays 08:00–17:00, ahead), then [`search::search`] over the joint action; the first
//! block's action is applied. Working hours ahead are what makes it pre-condition: within
//! the horizon of 8:00 the comfort loss appears in the plan.
//!
//! A step whose zone count is wrong, or (when controlling) with a reading that is not a
//! number, repeats the last decision (ON in working hours, OFF otherwise, if there is none)
//! and is counted; an unusable transition is not stored and counted.

pub(crate) mod config;
pub(crate) mod controller;
pub(crate) mod identify;
pub(crate) mod model;
pub(crate) mod search;

pub use config::{DEFAULT_IDENTIFICATION_DAYS, MpcConfig, MpcError};
pub use controller::{MODEL_FILE, MpcController, MpcStats};
pub use identify::IdentificationReport;
pub use model::{EnergyTerms, Features, PredictionErrors, ThermalModel};
