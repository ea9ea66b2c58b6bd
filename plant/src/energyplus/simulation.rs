//! A simulation stepped from the caller's thread: the run's [`StepHandler`] on the simulation
//! thread forwards each observation and waits for the caller's decision.

use std::sync::Arc;
use std::thread::JoinHandle;

use super::handoff::Handoff;
use super::run::{Decision, StepHandler, run_here, validate};
use super::types::*;
use super::{EnergyPlusError, Engine};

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

/// The step handler inside the thread: forwards observations, waits for decisions.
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

impl StepHandler for Relay {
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
        validate(step, &actuation, self.zones.len())?;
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
