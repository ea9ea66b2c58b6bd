//! One simulation on its own thread, a [`StepHandler`] deciding every step from inside the
//! EnergyPlus callbacks.
//!
//! - [`callbacks`]: the functions EnergyPlus calls back, and the thread-local they find the
//!   run in;
//! - [`context`]: the run's model handles, and what happens at each step.

mod callbacks;
mod context;

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

pub use context::METERS;

use super::api::{Api, State};
use super::input;
use super::types::*;
use super::{EnergyPlusError, Engine, errfile};
use context::{Context, SITE_VARIABLES, ZONE_VARIABLES};

/// What a step handler decides at a step.
#[derive(Debug, Clone, PartialEq)]
pub enum Decision {
    /// Apply these per-zone commands (one per controlled zone).
    Act(Actuation),
    /// Keep every actuator as it is.
    Hold,
    /// End the run after this step.
    Stop,
}

/// Decides each control step. Runs on the simulation thread, inside the EnergyPlus callback,
/// so a step costs no thread hand-off.
pub trait StepHandler: Send + 'static {
    /// Called once, before the first step, with the zones the run controls.
    fn start(&mut self, _zones: &[ZoneInfo]) {}
    /// The decision for the step `obs` opens.
    fn decide(&mut self, obs: &Observation) -> Decision;
}

impl<F: FnMut(&Observation) -> Decision + Send + 'static> StepHandler for F {
    fn decide(&mut self, obs: &Observation) -> Decision {
        self(obs)
    }
}

/// Runs a whole simulation with `handler` deciding every step, on a thread of its own;
/// returns the summary and the handler (with whatever it learned or recorded).
pub fn run<H: StepHandler>(
    engine: &Engine,
    spec: RunSpec,
    handler: H,
) -> Result<(RunSummary, H), EnergyPlusError> {
    let api = engine.api.clone();
    let thread = std::thread::Builder::new()
        .name("energyplus".into())
        .spawn(move || run_here(api, spec, handler))
        .map_err(|e| EnergyPlusError::Thread(e.to_string()))?;
    let (result, handler) = thread
        .join()
        .map_err(|_| EnergyPlusError::Thread("panicked outside the callbacks".into()))?;
    result.map(|summary| (summary, handler))
}

/// Checks one step's commands: one per zone of `zones`, finite, heating not above cooling.
pub(super) fn validate(
    step: u64,
    actuation: &Actuation,
    zones: usize,
) -> Result<(), EnergyPlusError> {
    if actuation.len() != zones {
        return Err(EnergyPlusError::Actuation {
            step,
            reason: format!("{} commands for {zones} zones", actuation.len()),
        });
    }
    for (zone, sp) in actuation.iter().enumerate() {
        if let Some(sp) = sp {
            let bad = |reason: String| EnergyPlusError::Actuation { step, reason };
            if !sp.heating_c.is_finite() || !sp.cooling_c.is_finite() {
                return Err(bad(format!(
                    "zone {zone}: set points must be finite, got {sp:?}"
                )));
            }
            if sp.heating_c > sp.cooling_c {
                return Err(bad(format!(
                    "zone {zone}: heating set point {:.2} °C is above cooling {:.2} °C",
                    sp.heating_c, sp.cooling_c
                )));
            }
        }
    }
    Ok(())
}

fn input_error(what: &'static str, path: &Path, reason: impl ToString) -> EnergyPlusError {
    EnergyPlusError::Input {
        what,
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}

/// Checks the files before EnergyPlus sees them: a missing weather file makes it fail with
/// no error file at all.
fn check_inputs(spec: &RunSpec) -> Result<(), EnergyPlusError> {
    if !spec.weather.is_file() {
        return Err(input_error(
            "weather file",
            &spec.weather,
            "not found (give an EPW file)",
        ));
    }
    std::fs::create_dir_all(&spec.output_dir)
        .map_err(|e| input_error("cannot create output folder", &spec.output_dir, e))?;
    input::check_model(&spec.model)
}

/// The model to hand to EnergyPlus: the user's file, or its expansion when it holds HVAC
/// templates (expanded here, quietly and in the run's own folder, rather than by `-x`).
fn expanded_model(api: &Api, spec: &RunSpec) -> Result<std::path::PathBuf, EnergyPlusError> {
    if !input::has_templates(&spec.model) {
        return Ok(spec.model.clone());
    }
    let text =
        std::fs::read_to_string(&spec.model).map_err(|e| input_error("model", &spec.model, e))?;
    let work = spec.output_dir.join("expand-objects");
    let expanded = crate::model::expand_objects(api.dir(), &text, &work).map_err(|e| {
        input_error(
            "model",
            &spec.model,
            format!("HVAC templates could not be expanded: {e}"),
        )
    })?;
    let path = spec.output_dir.join("expanded.idf");
    std::fs::write(&path, expanded).map_err(|e| input_error("cannot write", &path, e))?;
    Ok(path)
}

/// Runs on the current thread (which must be the run's own thread).
pub(super) fn run_here<H: StepHandler>(
    api: Arc<Api>,
    spec: RunSpec,
    handler: H,
) -> (Result<RunSummary, EnergyPlusError>, H) {
    if let Err(e) = check_inputs(&spec) {
        return (Err(e), handler);
    }
    let model = match expanded_model(&api, &spec) {
        Ok(model) => model,
        Err(e) => return (Err(e), handler),
    };
    let started = Instant::now();
    let state = State::new(api.clone());
    state.set_console_output(false);
    state.set_root_directory(api.dir());
    callbacks::register_messages(&state);
    // Every zone's: the zones are only known once EnergyPlus has read the model.
    for variable in ZONE_VARIABLES {
        state.request_variable(variable, "*");
    }
    for variable in SITE_VARIABLES {
        state.request_variable(variable, "Environment");
    }
    callbacks::register_steps(&state);

    let mut args = vec![
        "--output-directory".to_string(),
        spec.output_dir.display().to_string(),
        "--weather".to_string(),
        spec.weather.display().to_string(),
    ];
    args.push(model.display().to_string());
    let callbacks::Ran {
        exit,
        callbacks: context,
        severe,
    } = callbacks::run(state, Context::new(spec.clone(), handler), &args);
    let err_file = spec.output_dir.join("eplusout.err");
    let err_text = std::fs::read_to_string(&err_file).unwrap_or_default();

    let Context {
        handler,
        error,
        bound,
        step,
        steps_per_hour,
        total,
        stopped_early,
        ..
    } = context;
    if let Some(e) = error {
        return (Err(e), handler);
    }
    if exit != 0 {
        let mut lines = errfile::severe_lines(&err_text);
        if lines.is_empty() {
            lines = severe;
        }
        if lines.is_empty() {
            lines.push(format!(
                "EnergyPlus exited with code {exit} and wrote no error file"
            ));
        }
        return (
            Err(EnergyPlusError::Failed {
                model: spec.model.clone(),
                severe: lines,
                err_file,
            }),
            handler,
        );
    }
    let Some(bound) = bound else {
        return (
            Err(EnergyPlusError::Uncontrollable {
                model: spec.model.clone(),
                reason: "it ran no weather-file run period (add a RunPeriod and set \
                         SimulationControl's 'Run Simulation for Weather File Run Periods' to Yes)"
                    .into(),
            }),
            handler,
        );
    };
    let summary = RunSummary {
        zones: bound.zones,
        steps: step,
        steps_per_hour,
        energy: total,
        stopped_early,
        output_dir: spec.output_dir.clone(),
        warnings: errfile::warning_count(&err_text),
        seconds: started.elapsed().as_secs_f64(),
    };
    (Ok(summary), handler)
}
