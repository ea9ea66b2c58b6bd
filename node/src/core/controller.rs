//! The controller's side of a step, outside its gathering: the controller the swarm file asks
//! for, and at the end of the episode its checkpoint and `controller.json`.

use std::path::Path;

use anyhow::{Context, Result, anyhow};
use vavswarm_agents::Controller;
use vavswarm_run::{ControllerReport, Quantiles};
use vavswarm_swarm::ControllerSection;

/// The controller the swarm file asks for, from its checkpoint if it names one.
pub(crate) fn controller_of(node: &ControllerSection) -> Result<Box<dyn Controller>> {
    node.spec
        .build(node.checkpoint.as_deref())?
        .context("controller.kind = \"none\" has no controller node")
}

/// When the episode ends: the checkpoint (learning controllers) and `controller.json`.
pub(crate) fn finish(
    section: &ControllerSection,
    run_dir: &Path,
    controller: &dyn Controller,
    decide_us: &mut [f64],
    learn_us: &mut [f64],
) -> Result<()> {
    let save_to = section.save_to_in(run_dir);
    let saved = controller
        .save(&save_to)
        .map_err(|e| anyhow!("cannot save the checkpoint to {}: {e}", save_to.display()))?;
    if saved {
        tracing::info!(checkpoint = %save_to.display(), "checkpoint saved");
    }
    ControllerReport {
        kind: section.spec.kind().to_string(),
        name: controller.name().to_string(),
        checkpoint: saved.then_some(save_to),
        started_from: section.checkpoint.clone(),
        decide_us: Quantiles::of(decide_us),
        after_decision_us: Quantiles::of(learn_us),
        controller: controller.report(),
    }
    .write(run_dir)
}
