//! The controller's side of a step, outside its gathering: the controller the swarm file asks
//! for, and at the end of the episode its checkpoint and `controller.json`.

use std::path::Path;

use anyhow::{Context, Result, anyhow};
use vavswarm_agents::Controller;
use vavswarm_run::{percentile, write_json};
use vavswarm_swarm::SwarmFile;

/// The controller the swarm file asks for, from its checkpoint if it names one.
pub(crate) fn controller_of(swarm: &SwarmFile) -> Result<Box<dyn Controller>> {
    let node = &swarm.controller;
    node.spec
        .build(node.checkpoint.as_deref())?
        .context("controller.kind = \"none\" has no controller node")
}

/// Time spent per step, µs: median and 99th percentile.
pub(crate) fn quantiles_us(samples: &mut [f64]) -> serde_json::Value {
    samples.sort_by(f64::total_cmp);
    serde_json::json!({
        "p50": percentile(samples, 0.5),
        "p99": percentile(samples, 0.99),
        "steps": samples.len(),
    })
}

/// When the episode ends: the checkpoint (learning controllers) and `controller.json`.
pub(crate) fn finish(
    swarm: &SwarmFile,
    run_dir: &Path,
    controller: &dyn Controller,
    decide_us: &mut [f64],
    learn_us: &mut [f64],
) -> Result<()> {
    let save_to = swarm
        .controller
        .save_to
        .clone()
        .unwrap_or_else(|| run_dir.join("checkpoint"));
    let saved = controller
        .save(&save_to)
        .map_err(|e| anyhow!("cannot save the checkpoint to {}: {e}", save_to.display()))?;
    if saved {
        tracing::info!(checkpoint = %save_to.display(), "checkpoint saved");
    }
    let report = serde_json::json!({
        "kind": swarm.controller.spec.kind(),
        "name": controller.name(),
        "checkpoint": saved.then_some(save_to),
        "started_from": swarm.controller.checkpoint,
        "decide_us": quantiles_us(decide_us),
        "after_decision_us": quantiles_us(learn_us),
        "controller": controller.report(),
    });
    write_json(&run_dir.join("controller.json"), &report)
}
