//! The zone's side of a step: the zone agent as the swarm file configures it (the agent
//! itself, sensors and commands in, state and actuation out, is `vavswarm_agents::ZoneAgent`).

use vavswarm_agents::{ZoneAgent, ZoneAgentConfig};
use vavswarm_swarm::SwarmFile;

/// Zone `zone`'s agent as the swarm file configures it (its fall-back: the file's schedule).
pub(crate) fn agent_of(swarm: &SwarmFile, run_id: &str, zone: u32) -> ZoneAgent {
    ZoneAgent::new(ZoneAgentConfig {
        run_id: run_id.to_string(),
        zone,
        fallback_after_steps: swarm.timeouts.fallback_after_steps,
        schedule: swarm.zones.schedule,
    })
}
