//! The plant: EnergyPlus 25.2 driven through its C API, and the building models vavswarm writes.
//!
//! - [`model`] reads floor-plan files and weather, and writes the EnergyPlus input.
//! - [`scenario`] names a building, a place, a period and a step, and prepares the files.
//! - [`energyplus`] finds or provisions the engine and runs one simulation on its own thread,
//!   step by step.

pub mod energyplus;
pub mod files;
pub mod model;
pub mod scenario;
