//! The shadows node: every `[[shadow]]` controller of the swarm file, frozen, in one process.
//! It gathers each step's site and zone states as the controller node does (the same
//! [`StepGatherer`]), has each shadow decide, and publishes each shadow's commands on
//! `zone/<i>/shadow/<name>`, which no zone subscribes to: the recorder alone keeps them, beside
//! the commanding controller's. Nobody waits for it (the plant's barrier is the zones'), so a
//! slow shadow costs the swarm nothing but a core.
//!
//! It keeps no journal: restarted after a crash, its shadows start again from their
//! checkpoints at the next step (a PID's integrators, say, from zero).

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use vavswarm_agents::{Controller, StepInputs, commands};
use vavswarm_proto::Topic;
use vavswarm_proto::v1::episode_control::Kind;

use crate::controller::{Gathered, StepGatherer};
use vavswarm_run::Quantiles;
use vavswarm_run::write_json;
use vavswarm_swarm::{Role, ShadowController, ShadowsNodeConfig};

/// One shadow: its name, kind, controller and decide times (µs).
struct Shadow {
    name: String,
    kind: &'static str,
    controller: Box<dyn Controller>,
    decide_us: Vec<f64>,
}

/// The swarm file's shadows, frozen, each from its checkpoint if it names one.
fn shadows_of(shadows: &[ShadowController]) -> Result<Vec<Shadow>> {
    shadows
        .iter()
        .map(|entry| {
            let shadow = &entry.controller;
            let mut spec = shadow.spec.clone();
            spec.freeze();
            let controller = spec
                .build(entry.checkpoint.as_deref())
                .with_context(|| format!("cannot build shadow {:?}", shadow.name))?
                .with_context(|| format!("shadow {:?} has no controller", shadow.name))?;
            Ok(Shadow {
                name: shadow.name.clone(),
                kind: spec.kind(),
                controller,
                decide_us: Vec::new(),
            })
        })
        .collect()
}

/// `shadows.json`: each shadow's kind, decide times and own report.
fn finish(run_dir: &Path, shadows: &mut [Shadow]) -> Result<()> {
    let report: serde_json::Map<String, serde_json::Value> = shadows
        .iter_mut()
        .map(|s| {
            let entry = serde_json::json!({
                "kind": s.kind,
                "name": s.controller.name(),
                "decide_us": Quantiles::of(&mut s.decide_us),
                "controller": s.controller.report(),
            });
            (s.name.clone(), entry)
        })
        .collect();
    write_json(&run_dir.join("shadows.json"), &report)
}

pub(crate) fn run(node: &ShadowsNodeConfig, run_dir: &Path, link: &super::Link) -> Result<()> {
    let mut shadows = shadows_of(&node.shadows)?;
    let (run_id, mut bus, tx, events) = super::join(&node.bus, link)?;
    let mut gatherer = StepGatherer::new(&node.gathering, &run_id, false);
    bus.subscribe(&bus.keys.key(&Topic::Site), tx.clone())?;
    bus.subscribe(&bus.keys.all_zones("state"), tx.clone())?;
    bus.subscribe(&bus.keys.key(&Topic::Episode), tx.clone())?;
    bus.watch_alive(tx)?;
    bus.declare_publishers(shadows.iter().flat_map(|shadow| {
        (0..node.bus.zones).map(|zone| Topic::ZoneShadow(zone, shadow.name.clone()))
    }))?;
    bus.declare_alive(&Role::Shadows.name())?;
    tracing::info!(
        shadows = shadows.len(),
        "shadows frozen: their commands are published, never applied"
    );
    loop {
        let (site, states) = match gatherer.next(&events, |_, _| Ok(false))? {
            Gathered::Step(step) => step,
            Gathered::Done => return Ok(()),
            Gathered::Episode(e) => match e.kind() {
                Kind::Start => {
                    let episode = e.header.map(|h| h.episode).unwrap_or(0);
                    for shadow in &mut shadows {
                        shadow.controller.start_episode(episode);
                    }
                    continue;
                }
                Kind::Stop => return finish(run_dir, &mut shadows),
                Kind::Reset | Kind::Unspecified => continue,
            },
        };
        let head = site.header.clone().unwrap_or_default();
        let inputs = StepInputs {
            site: &site,
            zones: &states,
        };
        for shadow in &mut shadows {
            let started = Instant::now();
            let decisions = shadow.controller.decide(&inputs);
            let sent = commands(&run_id, &head, &decisions, shadow.controller.name());
            for command in &sent {
                bus.put(
                    &Topic::ZoneShadow(command.zone, shadow.name.clone()),
                    command,
                )?;
            }
            shadow.controller.after_decision();
            shadow.decide_us.push(started.elapsed().as_secs_f64() * 1e6);
        }
    }
}
