//! vavswarm's controllers and the arithmetic of its KPIs, as plain Rust: nothing here touches
//! the bus or the engine, so every algorithm can be read and tested on its own.
//!
//! - [`schedule`]: the building's own rule-based schedule (the baseline).
//! - [`kpi`]: figures computed from zone temperatures and energy, step by step.

pub mod kpi;
pub mod schedule;
