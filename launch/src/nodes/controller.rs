//! The controller node: gathers each step's site observation and zone states, asks the
//! controller (plain Rust behind `vavswarm_agents::controller::Controller`), and publishes one
//! command per zone. A step whose zone states do not all arrive in time is decided with the
//! last known state of the missing zones.

use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

use anyhow::{Result, bail};
use vavswarm_agents::controller::{
    Controller, ScheduleController, StepCollector, StepInputs, commands,
};
use vavswarm_proto::Topic;
use vavswarm_proto::v1::episode_control::Kind;

use crate::bus::Incoming;
use crate::swarm::SwarmFile;

const IDLE_EXIT: Duration = Duration::from_secs(600);

fn controller_of(kind: &str) -> Result<Box<dyn Controller>> {
    match kind {
        "schedule" => Ok(Box::new(ScheduleController::default())),
        other => bail!("controller.kind {other:?} has no controller node"),
    }
}

pub fn run(swarm: &SwarmFile, endpoint: &str) -> Result<()> {
    let mut controller = controller_of(&swarm.controller.kind)?;
    let (run_id, mut bus, tx, events) = super::join(swarm, endpoint)?;
    bus.subscribe(&bus.keys.key(&Topic::Site), tx.clone())?;
    bus.subscribe(&bus.keys.all_zones("state"), tx.clone())?;
    bus.subscribe(&bus.keys.key(&Topic::Episode), tx)?;
    bus.declare_alive("controller")?;

    let mut collector = StepCollector::new(&run_id);
    // Decide a step on partial inputs once this much of the zones' command wait has passed.
    let patience = swarm.timeouts.command() / 2;
    let mut oldest_open: Option<(u64, Instant)> = None;
    let mut last_heard = Instant::now();
    loop {
        let wait = oldest_open
            .map(|(_, since)| (since + patience).saturating_duration_since(Instant::now()))
            .unwrap_or(IDLE_EXIT);
        let event = match events.recv_timeout(wait) {
            Ok(event) => {
                last_heard = Instant::now();
                Some(event)
            }
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => return Ok(()),
        };
        let complete = match event {
            Some(Incoming::Site(site)) => {
                let step = site.header.as_ref().map(|h| h.step);
                let done = collector.add_site(site);
                if let (None, Some(step)) = (oldest_open, step) {
                    oldest_open = Some((step, Instant::now()));
                }
                done
            }
            Some(Incoming::State(key_zone, state)) if key_zone == state.zone => {
                collector.add_state(state)
            }
            Some(Incoming::Episode(e)) => match e.kind() {
                Kind::Start => {
                    controller.start_episode(e.header.map(|h| h.episode).unwrap_or(0));
                    None
                }
                Kind::Stop => return Ok(()),
                // A stop request is the plant's to act on; its STOP follows.
                Kind::Reset | Kind::Unspecified => None,
            },
            Some(_) => None,
            None => match oldest_open {
                Some((step, _)) => {
                    let partial = collector.take_partial(step);
                    if let Some((_, _, missing)) = &partial {
                        tracing::warn!(step, ?missing, "deciding without every zone's state");
                    }
                    partial.map(|(site, states, _)| (site, states))
                }
                None if last_heard.elapsed() >= IDLE_EXIT => return Ok(()),
                None => None,
            },
        };
        if let Some((site, states)) = complete {
            let head = site.header.clone().unwrap_or_default();
            let decisions = controller.decide(&StepInputs {
                site: &site,
                zones: &states,
            });
            for command in commands(&run_id, &head, &decisions, controller.name()) {
                bus.put(&Topic::ZoneCommand(command.zone), &command)?;
            }
            oldest_open = None;
        }
    }
}
