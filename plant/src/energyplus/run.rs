//! One simulation on its own thread, driven from two EnergyPlus callbacks.
//!
//! EnergyPlus calls back with nothing but its state pointer, so the run's context lives in a
//! thread-local of the simulation thread. At the start of every zone time step of the weather
//! run period (never sizing, never warm-up) the context reads the zones and the site, asks the
//! controller, and writes the set-point actuators; at the end of the step it reads the meters.
//! Both callbacks catch every panic: nothing unwinds into C++.

use std::any::Any;
use std::cell::RefCell;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Instant;

use super::api::{Api, StatePtr, message_text};
use super::handoff::Handoff;
use super::input;
use super::types::*;
use super::{EnergyPlusError, Engine, errfile};

const WEATHER_RUN_PERIOD: i32 = 3;
const ZONE_CONTROL: &str = "Zone Temperature Control";
const HEATING_SETPOINT: &str = "Heating Setpoint";
const COOLING_SETPOINT: &str = "Cooling Setpoint";
const ZONE_VARIABLES: [&str; 4] = [
    "Zone Mean Air Temperature",
    "Zone Air Relative Humidity",
    "Zone Thermostat Heating Setpoint Temperature",
    "Zone Thermostat Cooling Setpoint Temperature",
];
const SITE_VARIABLES: [&str; 2] = [
    "Site Outdoor Air Drybulb Temperature",
    "Site Outdoor Air Relative Humidity",
];
/// `Electricity:HVAC` and its split, in [`StepEnergy`] field order.
pub const METERS: [&str; 4] = [
    "Electricity:HVAC",
    "Heating:Electricity",
    "Cooling:Electricity",
    "Fans:Electricity",
];

/// What a controller decides at a step.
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
pub trait Controller: Send + 'static {
    /// Called once, before the first step, with the zones the run controls.
    fn start(&mut self, _zones: &[ZoneInfo]) {}
    /// The decision for the step `obs` opens.
    fn decide(&mut self, obs: &Observation) -> Decision;
}

impl<F: FnMut(&Observation) -> Decision + Send + 'static> Controller for F {
    fn decide(&mut self, obs: &Observation) -> Decision {
        self(obs)
    }
}

/// Runs a whole simulation with `controller` deciding every step, on a thread of its own;
/// returns the summary and the controller (with whatever it learned or recorded).
pub fn run<C: Controller>(
    engine: &Engine,
    spec: RunSpec,
    controller: C,
) -> Result<(RunSummary, C), EnergyPlusError> {
    let api = engine.api.clone();
    let thread = std::thread::Builder::new()
        .name("energyplus".into())
        .spawn(move || run_here(api, spec, controller))
        .map_err(|e| EnergyPlusError::Thread(e.to_string()))?;
    let (result, controller) = thread
        .join()
        .map_err(|_| EnergyPlusError::Thread("panicked outside the callbacks".into()))?;
    result.map(|summary| (summary, controller))
}

/// A simulation stepped from the caller's thread: [`Simulation::next_observation`], then
/// [`Simulation::actuate`] (or [`Simulation::hold`]), until it returns `None`.
pub struct Simulation {
    events: Arc<Handoff<Event>>,
    replies: Arc<Handoff<Decision>>,
    thread: Option<JoinHandle<Result<RunSummary, EnergyPlusError>>>,
    zones: Vec<ZoneInfo>,
    pending: Option<u64>,
}

enum Event {
    Started(Vec<ZoneInfo>),
    Step(Observation),
}

/// The controller inside the thread: forwards observations, waits for decisions.
struct Relay {
    events: Arc<Handoff<Event>>,
    replies: Arc<Handoff<Decision>>,
}

impl Drop for Relay {
    fn drop(&mut self) {
        // The run is over: the stepping side reads the end of the observations.
        self.events.close();
    }
}

impl Controller for Relay {
    fn start(&mut self, zones: &[ZoneInfo]) {
        let _ = self.events.send(Event::Started(zones.to_vec()));
    }
    fn decide(&mut self, obs: &Observation) -> Decision {
        if self.events.send(Event::Step(obs.clone())).is_err() {
            return Decision::Stop;
        }
        self.replies.recv().unwrap_or(Decision::Stop)
    }
}

impl Simulation {
    /// Starts the run and waits until the model is loaded and its zones are bound (so a bad
    /// model fails here), ready to give the first observation.
    pub fn start(engine: &Engine, spec: RunSpec) -> Result<Simulation, EnergyPlusError> {
        let events = Arc::new(Handoff::default());
        let replies = Arc::new(Handoff::default());
        let api = engine.api.clone();
        let relay = Relay {
            events: events.clone(),
            replies: replies.clone(),
        };
        let thread = std::thread::Builder::new()
            .name("energyplus".into())
            .spawn(move || run_here(api, spec, relay).0)
            .map_err(|e| EnergyPlusError::Thread(e.to_string()))?;
        let mut sim = Simulation {
            events,
            replies,
            thread: Some(thread),
            zones: Vec::new(),
            pending: None,
        };
        match sim.events.recv() {
            Some(Event::Started(zones)) => sim.zones = zones,
            // The relay always announces the zones first; anything else means the run ended.
            Some(Event::Step(_)) | None => {
                return Err(sim.join().err().unwrap_or(EnergyPlusError::Thread(
                    "the run ended before its first step (empty run period?)".into(),
                )));
            }
        }
        Ok(sim)
    }

    /// The controlled zones, in observation order.
    pub fn zones(&self) -> &[ZoneInfo] {
        &self.zones
    }

    /// The next step's observation, or `None` once the run is over (then call
    /// [`Simulation::finish`] for the summary or the error). A step left unanswered is held.
    pub fn next_observation(&mut self) -> Option<Observation> {
        if self.pending.is_some() {
            self.reply(Decision::Hold).ok()?;
        }
        match self.events.recv() {
            Some(Event::Step(obs)) => {
                self.pending = Some(obs.step);
                Some(obs)
            }
            _ => None,
        }
    }

    /// Applies per-zone set points for the pending step (`None` = the model's own schedule).
    pub fn actuate(&mut self, actuation: Actuation) -> Result<(), EnergyPlusError> {
        let step = self.pending.unwrap_or(0);
        if actuation.len() != self.zones.len() {
            return Err(EnergyPlusError::Actuation {
                step,
                reason: format!(
                    "{} commands for {} zones",
                    actuation.len(),
                    self.zones.len()
                ),
            });
        }
        validate(step, &actuation)?;
        self.reply(Decision::Act(actuation))
    }

    /// Keeps every actuator as it is for the pending step.
    pub fn hold(&mut self) -> Result<(), EnergyPlusError> {
        self.reply(Decision::Hold)
    }

    fn reply(&mut self, decision: Decision) -> Result<(), EnergyPlusError> {
        let Some(step) = self.pending.take() else {
            return Err(EnergyPlusError::Actuation {
                step: 0,
                reason: "no observation is pending: call next_observation first".into(),
            });
        };
        if self.replies.send(decision).is_err() {
            return Err(EnergyPlusError::Actuation {
                step,
                reason: "the run has ended".into(),
            });
        }
        Ok(())
    }

    /// Ends the run (stopping it early if it is still going) and returns its summary.
    pub fn finish(mut self) -> Result<RunSummary, EnergyPlusError> {
        if self.pending.is_some() {
            let _ = self.reply(Decision::Stop);
        }
        self.join()
    }

    fn join(&mut self) -> Result<RunSummary, EnergyPlusError> {
        self.replies.close(); // a relay waiting for a decision now reads Stop
        self.events.close();
        while self.events.try_recv().is_some() {}
        match self.thread.take() {
            Some(thread) => thread
                .join()
                .map_err(|_| EnergyPlusError::Thread("panicked outside the callbacks".into()))?,
            None => Err(EnergyPlusError::Thread("already finished".into())),
        }
    }
}

impl Drop for Simulation {
    fn drop(&mut self) {
        if self.thread.is_some() {
            // Unblocks the relay, so the thread stops the engine and ends.
            let _ = self.join();
        }
    }
}

fn validate(step: u64, actuation: &Actuation) -> Result<(), EnergyPlusError> {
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

// ----- the simulation thread ------------------------------------------------------------

trait Callbacks {
    fn begin(&mut self, state: StatePtr);
    fn end(&mut self, state: StatePtr);
    fn panicked(&mut self, state: StatePtr, message: String);
    fn into_any(self: Box<Self>) -> Box<dyn Any>;
}

thread_local! {
    static ACTIVE: RefCell<Option<Box<dyn Callbacks>>> = const { RefCell::new(None) };
    static SEVERE: RefCell<Vec<String>> = const { RefCell::new(Vec::new()) };
    static STARTING: RefCell<Option<MutexGuard<'static, ()>>> = const { RefCell::new(None) };
}

/// Held by one run at a time from `energyplus()` until its first environment begins.
/// EnergyPlus's start-up (command-line parsing and input processing) is not safe to run on two
/// threads at once: concurrent starts were seen to throw C++ exceptions out of `energyplus()`.
static START_UP: Mutex<()> = Mutex::new(());

extern "C" fn on_new_environment(_state: StatePtr) {
    let _ = catch_unwind(|| STARTING.with_borrow_mut(Option::take));
}

extern "C" fn on_begin(state: StatePtr) {
    guarded(state, |cb| cb.begin(state));
}

extern "C" fn on_end(state: StatePtr) {
    guarded(state, |cb| cb.end(state));
}

extern "C" fn on_stdout(message: *const std::ffi::c_char) {
    let _ = catch_unwind(|| tracing::trace!(target: "energyplus", "{}", message_text(message)));
}

extern "C" fn on_error(level: std::ffi::c_int, message: *const std::ffi::c_char) {
    let _ = catch_unwind(|| {
        let text = message_text(message);
        if level >= 3 {
            tracing::debug!(target: "energyplus", "{text}");
            SEVERE.with_borrow_mut(|s| s.push(text));
        } else {
            tracing::trace!(target: "energyplus", "{text}");
        }
    });
}

fn guarded(state: StatePtr, f: impl FnOnce(&mut dyn Callbacks)) {
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        ACTIVE.with(|active| {
            if let Ok(mut active) = active.try_borrow_mut()
                && let Some(cb) = active.as_mut()
            {
                f(cb.as_mut());
            }
        })
    }));
    if let Err(payload) = outcome {
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        let _ = catch_unwind(AssertUnwindSafe(|| {
            ACTIVE.with(|active| {
                if let Ok(mut active) = active.try_borrow_mut()
                    && let Some(cb) = active.as_mut()
                {
                    cb.panicked(state, message);
                }
            })
        }));
    }
}

/// Handles bound at the first step of the run period.
struct Bound {
    zones: Vec<ZoneInfo>,
    /// Per zone: the four [`ZONE_VARIABLES`].
    zone_vars: Vec<[i32; 4]>,
    /// Per zone: heating and cooling set-point actuators.
    actuators: Vec<[i32; 2]>,
    site_vars: [i32; 2],
    meters: [i32; 4],
}

struct Context<C> {
    api: Arc<Api>,
    spec: RunSpec,
    controller: C,
    bound: Option<Bound>,
    /// What each zone's actuators currently hold.
    applied: Vec<Option<Setpoints>>,
    step: u64,
    steps_per_hour: u32,
    last_energy: StepEnergy,
    total: StepEnergy,
    stopped_early: bool,
    error: Option<EnergyPlusError>,
}

impl<C: Controller> Context<C> {
    fn in_run_period(&self, state: StatePtr) -> bool {
        self.api.data_ready(state)
            && self.api.kind_of_sim(state) == WEATHER_RUN_PERIOD
            && !self.api.warming_up(state)
    }

    fn fail(&mut self, state: StatePtr, error: EnergyPlusError) {
        if self.error.is_none() {
            self.error = Some(error);
        }
        self.api.stop(state);
    }

    fn bind(&self, state: StatePtr) -> Result<Bound, EnergyPlusError> {
        let api = &self.api;
        let uncontrollable = |reason: String| EnergyPlusError::Uncontrollable {
            model: self.spec.model.clone(),
            reason,
        };
        let in_model = api.object_names(state, "Zone");
        let actuators_of = |zone: &str| {
            [HEATING_SETPOINT, COOLING_SETPOINT]
                .map(|control| api.actuator_handle(state, ZONE_CONTROL, control, zone))
        };
        // Each zone's handles are asked for once: EnergyPlus warns in its err file about an
        // actuator handle requested twice.
        let names: Vec<(String, [i32; 2])> = match &self.spec.zones {
            Some(wanted) => {
                let mut named = Vec::new();
                for zone in wanted {
                    if !in_model.iter().any(|z| z.eq_ignore_ascii_case(zone)) {
                        return Err(uncontrollable(format!(
                            "it has no zone named {zone:?}; its zones are: {}",
                            in_model.join(", ")
                        )));
                    }
                    let actuators = actuators_of(zone);
                    if actuators.contains(&-1) {
                        return Err(uncontrollable(format!(
                            "zone {zone:?} has no dual set-point thermostat (no '{ZONE_CONTROL}' \
                             actuators '{HEATING_SETPOINT}' and '{COOLING_SETPOINT}'); add a \
                             ZoneControl:Thermostat with ThermostatSetpoint:DualSetpoint"
                        )));
                    }
                    named.push((zone.clone(), actuators));
                }
                named
            }
            None => {
                let controllable: Vec<(String, [i32; 2])> = in_model
                    .iter()
                    .map(|z| (z.clone(), actuators_of(z)))
                    .filter(|(_, actuators)| !actuators.contains(&-1))
                    .collect();
                if controllable.is_empty() {
                    let offered: Vec<String> = api
                        .api_data(state)
                        .into_iter()
                        .filter(|p| p.what == "Actuator" && p.name == ZONE_CONTROL)
                        .map(|p| format!("{} / {}", p.key, p.kind))
                        .collect();
                    return Err(uncontrollable(format!(
                        "none of its {} zones ({}) has a dual set-point thermostat: EnergyPlus \
                         offers no '{ZONE_CONTROL}' actuators with both '{HEATING_SETPOINT}' and \
                         '{COOLING_SETPOINT}'{}; add ZoneControl:Thermostat with \
                         ThermostatSetpoint:DualSetpoint to the zones to control",
                        in_model.len(),
                        in_model.join(", "),
                        if offered.is_empty() {
                            String::new()
                        } else {
                            format!(" (it offers: {})", offered.join(", "))
                        }
                    )));
                }
                controllable
            }
        };
        let mut bound = Bound {
            zones: Vec::new(),
            zone_vars: Vec::new(),
            actuators: Vec::new(),
            site_vars: SITE_VARIABLES.map(|v| api.variable_handle(state, v, "Environment")),
            meters: METERS.map(|m| api.meter_handle(state, m)),
        };
        if let Some(i) = bound.site_vars.iter().position(|&h| h < 0) {
            return Err(uncontrollable(format!(
                "output variable {:?} is unavailable",
                SITE_VARIABLES[i]
            )));
        }
        if let Some(i) = bound.meters.iter().position(|&h| h < 0) {
            return Err(uncontrollable(format!(
                "meter {:?} is unavailable (the model needs electric HVAC equipment; note that \
                 EnergyPlus 25.2 cannot hand out whichever meter it created first)",
                METERS[i]
            )));
        }
        for (name, actuators) in names {
            let vars = ZONE_VARIABLES.map(|v| api.variable_handle(state, v, &name));
            if let Some(i) = vars.iter().position(|&h| h < 0) {
                let offered: Vec<String> = api
                    .api_data(state)
                    .into_iter()
                    .filter(|p| p.what == "OutputVariable" && p.key.eq_ignore_ascii_case(&name))
                    .map(|p| p.name)
                    .collect();
                return Err(uncontrollable(format!(
                    "output variable {:?} of zone {name:?} is unavailable (it offers: {})",
                    ZONE_VARIABLES[i],
                    offered.join(", ")
                )));
            }
            let area = api.internal_variable_handle(state, "Zone Floor Area", &name);
            let volume = api.internal_variable_handle(state, "Zone Air Volume", &name);
            bound.zones.push(ZoneInfo {
                floor_area_m2: if area >= 0 {
                    api.internal_variable(state, area)
                } else {
                    f64::NAN
                },
                volume_m3: if volume >= 0 {
                    api.internal_variable(state, volume)
                } else {
                    f64::NAN
                },
                name: name.clone(),
            });
            bound.zone_vars.push(vars);
            bound.actuators.push(actuators);
        }
        Ok(bound)
    }

    fn observe(&mut self, state: StatePtr) -> Option<Observation> {
        let bound = self.bound.as_ref()?;
        let api = &self.api;
        let clock = api.clock(state);
        let step_hours = 1.0 / f64::from(clock.steps_per_hour.max(1));
        let time = SimTime {
            month: clock.month,
            day: clock.day,
            day_of_week: clock.day_of_week,
            holiday: clock.holiday != 0,
            day_of_year: clock.day_of_year,
            hour_of_day: f64::from(clock.hour)
                + f64::from(clock.step_in_hour.saturating_sub(1)) * step_hours,
            step_hours,
        };
        let [t, rh] = bound.site_vars.map(|h| api.variable(state, h));
        let zones = bound
            .zone_vars
            .iter()
            .map(|&[t, rh, heat, cool]| ZoneReading {
                temperature_c: api.variable(state, t),
                rh_pct: api.variable(state, rh),
                heating_setpoint_c: api.variable(state, heat),
                cooling_setpoint_c: api.variable(state, cool),
            })
            .collect();
        Some(Observation {
            step: self.step,
            time,
            site: Site {
                outdoor_drybulb_c: t,
                outdoor_rh_pct: rh,
            },
            zones,
            last_step_energy: std::mem::take(&mut self.last_energy),
        })
    }

    fn apply(&mut self, state: StatePtr, actuation: &Actuation) -> Result<(), EnergyPlusError> {
        let Some(bound) = self.bound.as_ref() else {
            return Ok(());
        };
        if actuation.len() != bound.actuators.len() {
            return Err(EnergyPlusError::Actuation {
                step: self.step,
                reason: format!(
                    "{} commands for {} zones",
                    actuation.len(),
                    bound.actuators.len()
                ),
            });
        }
        validate(self.step, actuation)?;
        for ((command, handles), applied) in actuation
            .iter()
            .zip(&bound.actuators)
            .zip(self.applied.iter_mut())
        {
            if command == applied {
                continue;
            }
            match command {
                Some(sp) => {
                    self.api.set_actuator(state, handles[0], sp.heating_c);
                    self.api.set_actuator(state, handles[1], sp.cooling_c);
                }
                None => handles
                    .iter()
                    .for_each(|&h| self.api.reset_actuator(state, h)),
            }
            *applied = *command;
        }
        Ok(())
    }
}

impl<C: Controller> Callbacks for Context<C> {
    fn begin(&mut self, state: StatePtr) {
        if self.error.is_some() || self.stopped_early || !self.in_run_period(state) {
            return;
        }
        if self.bound.is_none() {
            match self.bind(state) {
                Ok(bound) => {
                    self.applied = vec![None; bound.zones.len()];
                    self.steps_per_hour = self.api.clock(state).steps_per_hour;
                    self.controller.start(&bound.zones);
                    self.bound = Some(bound);
                }
                Err(e) => return self.fail(state, e),
            }
        }
        let Some(obs) = self.observe(state) else {
            return;
        };
        match self.controller.decide(&obs) {
            Decision::Act(actuation) => {
                if let Err(e) = self.apply(state, &actuation) {
                    return self.fail(state, e);
                }
            }
            Decision::Hold => {}
            Decision::Stop => {
                self.stopped_early = true;
                self.api.stop(state);
            }
        }
        self.step += 1;
    }

    fn end(&mut self, state: StatePtr) {
        let Some(bound) = self.bound.as_ref() else {
            return;
        };
        if !self.in_run_period(state) {
            return;
        }
        let [hvac_j, heating_j, cooling_j, fans_j] = bound.meters.map(|h| self.api.meter(state, h));
        self.last_energy = StepEnergy {
            hvac_j,
            heating_j,
            cooling_j,
            fans_j,
        };
        self.total += self.last_energy;
    }

    fn panicked(&mut self, state: StatePtr, message: String) {
        let step = self.step;
        self.fail(state, EnergyPlusError::ControllerPanic { step, message });
    }

    fn into_any(self: Box<Self>) -> Box<dyn Any> {
        self
    }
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
fn run_here<C: Controller>(
    api: Arc<Api>,
    spec: RunSpec,
    controller: C,
) -> (Result<RunSummary, EnergyPlusError>, C) {
    if let Err(e) = check_inputs(&spec) {
        return (Err(e), controller);
    }
    let model = match expanded_model(&api, &spec) {
        Ok(model) => model,
        Err(e) => return (Err(e), controller),
    };
    let started = Instant::now();
    let state = api.new_state();
    api.set_console_output(state, false);
    api.set_root_directory(state, api.dir());
    api.register_messages(state, on_stdout, on_error);
    // Every zone's: the zones are only known once EnergyPlus has read the model.
    for variable in ZONE_VARIABLES {
        api.request_variable(state, variable, "*");
    }
    for variable in SITE_VARIABLES {
        api.request_variable(state, variable, "Environment");
    }
    api.register_step_callbacks(state, on_new_environment, on_begin, on_end);
    SEVERE.with_borrow_mut(Vec::clear);
    let context = Context {
        api: api.clone(),
        spec: spec.clone(),
        controller,
        bound: None,
        applied: Vec::new(),
        step: 0,
        steps_per_hour: 0,
        last_energy: StepEnergy::default(),
        total: StepEnergy::default(),
        stopped_early: false,
        error: None,
    };
    ACTIVE.with_borrow_mut(|active| *active = Some(Box::new(context)));

    let mut args = vec![
        "--output-directory".to_string(),
        spec.output_dir.display().to_string(),
        "--weather".to_string(),
        spec.weather.display().to_string(),
    ];
    args.push(model.display().to_string());
    let start_up = START_UP
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    STARTING.with_borrow_mut(|slot| *slot = Some(start_up));
    let exit = api.run(state, &args);
    STARTING.with_borrow_mut(Option::take); // a run that failed before its first environment

    let context = ACTIVE
        .with_borrow_mut(Option::take)
        .expect("the context set above");
    let context = *context
        .into_any()
        .downcast::<Context<C>>()
        .expect("the context is of this run's controller type");
    api.delete_state(state);
    let severe = SEVERE.with_borrow_mut(std::mem::take);
    let err_file = spec.output_dir.join("eplusout.err");
    let err_text = std::fs::read_to_string(&err_file).unwrap_or_default();

    let Context {
        controller,
        error,
        bound,
        step,
        steps_per_hour,
        total,
        stopped_early,
        ..
    } = context;
    if let Some(e) = error {
        return (Err(e), controller);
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
            controller,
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
            controller,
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
    (Ok(summary), controller)
}
