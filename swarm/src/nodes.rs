//! Each node's own settings, derived once from the swarm file: what a zone agent, the
//! controller, the shadows, the recorder, the plant and the site need, and nothing else. The
//! node loops take these, never the whole file; the in-process run derives the same ones.

use std::time::Duration;

use anyhow::{Context, Result};
use vavswarm_agents::{KpiConfig, RewardConfig, ZoneAgentConfig};
use vavswarm_gateway::gateway::GatewayConfig;
use vavswarm_plant::model::FloorPlan;
use vavswarm_plant::scenario::Scenario;

use crate::controllers::ControllerSpec;
use crate::file::{
    ClockSource, ControllerSection, Device, ShadowController, SiteSection, SwarmFile, Timeouts,
};
use crate::topology::Role;

/// What every node needs to join its run's bus and keep its journal.
#[derive(Debug, Clone)]
pub struct NodeBus {
    pub run_id: String,
    /// The bus's low-latency transport (every session of a run must agree on it).
    pub low_latency: bool,
    /// How long to wait for the bus and for the other nodes at the start
    /// (`timeouts.startup_s`).
    pub startup: Duration,
    /// Whether the node journals what it is given, to carry on after a restart.
    pub durable: bool,
    /// The zones the swarm starts.
    pub zones: u32,
}

/// A zone agent's settings.
#[derive(Debug, Clone)]
pub struct ZoneNodeConfig {
    pub bus: NodeBus,
    pub zone: u32,
    pub timeouts: Timeouts,
    /// The agent itself: its run, zone, fall-back schedule and when to fall back.
    pub agent: ZoneAgentConfig,
    /// Whether a controller commands the zones (`controller.kind` is not "none").
    pub controller_expected: bool,
    /// The zone's field device, for a gateway zone.
    pub field: Option<FieldDevice>,
}

/// A gateway zone's device and how it is polled and written.
#[derive(Debug, Clone)]
pub struct FieldDevice {
    pub device: Device,
    pub gateway: GatewayConfig,
}

/// The settings of a node that gathers each step's zone states (the controller, the shadows).
#[derive(Debug, Clone)]
pub struct Gathering {
    pub zones: u32,
    pub timeouts: Timeouts,
}

/// The commanding controller's settings.
#[derive(Debug, Clone)]
pub struct ControllerNodeConfig {
    pub bus: NodeBus,
    pub gathering: Gathering,
    pub controller: ControllerSection,
}

/// The shadow controllers' node's settings.
#[derive(Debug, Clone)]
pub struct ShadowsNodeConfig {
    pub bus: NodeBus,
    pub gathering: Gathering,
    pub shadows: Vec<ShadowController>,
}

/// The recorder's settings.
#[derive(Debug, Clone)]
pub struct RecorderNodeConfig {
    pub bus: NodeBus,
    /// The node that paces the steps and sends the records (plant or site).
    pub stepper: Role,
    /// The shadows' names, in the file's order (none: no `shadows.csv`).
    pub shadows: Vec<String>,
    /// How many steps of records the stepper keeps for it.
    pub backlog_steps: u32,
    /// The steps the episode is to have (0: until stopped): a STOP never announces more.
    pub planned_steps: u64,
    /// The building's KPI settings (its floor area and zone names).
    pub kpis: KpiConfig,
    /// The paper's reward, as the commanding controller's kind weighs it.
    pub reward: RewardConfig,
}

/// The plant's settings (and the part of the site's that paces the steps).
#[derive(Debug, Clone)]
pub struct PlantNodeConfig {
    pub bus: NodeBus,
    pub timeouts: Timeouts,
    pub scenario: Scenario,
    /// `plant.barrier`: lock-step, or run free.
    pub barrier: bool,
    pub backlog_steps: u32,
    /// The steps the episode is to have (0: until stopped).
    pub planned_steps: u64,
    /// The nodes to wait for at the start, each with how a message names it (with its host,
    /// across hosts).
    pub expected: Vec<(String, String)>,
}

/// The site node's settings: the plant's, the site's and the zones' gateway settings.
#[derive(Debug, Clone)]
pub struct SiteNodeConfig {
    pub plant: PlantNodeConfig,
    pub site: SiteSection,
    pub gateway: GatewayConfig,
}

impl SwarmFile {
    fn node_bus(&self) -> Result<NodeBus> {
        Ok(NodeBus {
            run_id: self
                .run_id
                .clone()
                .context("the swarm file has no run id")?,
            low_latency: self.bus.low_latency,
            startup: self.timeouts.startup(),
            durable: self.durable,
            zones: self.zones.count,
        })
    }

    fn gathering(&self) -> Gathering {
        Gathering {
            zones: self.zones.count,
            timeouts: self.timeouts.clone(),
        }
    }

    /// Zone `zone`'s agent settings.
    pub fn zone_node(&self, zone: u32) -> Result<ZoneNodeConfig> {
        let bus = self.node_bus()?;
        let field = match self.has_site() {
            true => Some(self.field_device(zone)?),
            false => None,
        };
        Ok(ZoneNodeConfig {
            agent: self.zone_agent(&bus.run_id, zone),
            bus,
            zone,
            timeouts: self.timeouts.clone(),
            controller_expected: self.controller.spec != ControllerSpec::None,
            field,
        })
    }

    /// Zone `zone`'s field device and its gateway settings (a gateway zone's).
    pub fn field_device(&self, zone: u32) -> Result<FieldDevice> {
        let device = self
            .zones
            .devices
            .get(zone as usize)
            .with_context(|| format!("zones.devices has no device for zone {zone}"))?;
        Ok(FieldDevice {
            device: device.clone(),
            gateway: self.zones.gateway,
        })
    }

    /// Zone `zone`'s agent as the file configures it (its fall-back: the file's schedule).
    pub fn zone_agent(&self, run_id: &str, zone: u32) -> ZoneAgentConfig {
        ZoneAgentConfig {
            run_id: run_id.to_string(),
            zone,
            fallback_after_steps: self.timeouts.fallback_after_steps,
            schedule: self.zones.schedule,
        }
    }

    /// The commanding controller's settings.
    pub fn controller_node(&self) -> Result<ControllerNodeConfig> {
        Ok(ControllerNodeConfig {
            bus: self.node_bus()?,
            gathering: self.gathering(),
            controller: self.controller.clone(),
        })
    }

    /// The shadows node's settings.
    pub fn shadows_node(&self) -> Result<ShadowsNodeConfig> {
        Ok(ShadowsNodeConfig {
            bus: self.node_bus()?,
            gathering: self.gathering(),
            shadows: self.shadow.clone(),
        })
    }

    /// The recorder's settings.
    pub fn recorder_node(&self) -> Result<RecorderNodeConfig> {
        Ok(RecorderNodeConfig {
            bus: self.node_bus()?,
            stepper: self.stepper(),
            shadows: self
                .shadow
                .iter()
                .map(|s| s.controller.name.clone())
                .collect(),
            backlog_steps: self.recorder.backlog_steps,
            planned_steps: self.planned_steps(),
            kpis: self.kpi_config(),
            reward: self.controller.spec.reward(),
        })
    }

    /// The steps the episode will have, where known (0: until stopped): the run period's, or
    /// with gateway zones, the site's (`site.steps`, within the run period on the device's
    /// clock; on the wall clock, until stopped unless `site.steps` is set).
    pub fn planned_steps(&self) -> u64 {
        let run_period = u64::from(self.scenario.run_period.days())
            * 24
            * u64::from(self.scenario.steps_per_hour);
        if !self.has_site() {
            return run_period;
        }
        match (self.site.clock, self.site.steps) {
            (ClockSource::Device, Some(n)) => n.min(run_period),
            (ClockSource::Device, None) => run_period,
            (ClockSource::Wall, n) => n.unwrap_or(0),
        }
    }

    /// The KPI settings of the swarm's building: its floor plan's area and zone names, or
    /// numbered zones of unknown area where the plan cannot be read.
    pub fn kpi_config(&self) -> KpiConfig {
        let plan = FloorPlan::builtin(&self.scenario.plan)
            .or_else(|_| FloorPlan::load(&self.scenario.plan))
            .ok();
        let (floor_area_m2, zone_names) = match &plan {
            Some(plan) => (
                plan.total_area(),
                plan.zones.iter().map(|z| z.name.clone()).collect(),
            ),
            None => (
                f64::NAN,
                (0..self.zones.count).map(|i| format!("zone {i}")).collect(),
            ),
        };
        KpiConfig {
            floor_area_m2,
            zone_names,
            ..KpiConfig::default()
        }
    }

    /// The plant's settings.
    pub fn plant_node(&self) -> Result<PlantNodeConfig> {
        Ok(PlantNodeConfig {
            bus: self.node_bus()?,
            timeouts: self.timeouts.clone(),
            scenario: self.scenario.clone(),
            barrier: self.plant.barrier,
            backlog_steps: self.recorder.backlog_steps,
            planned_steps: self.planned_steps(),
            expected: self
                .expected_nodes()
                .into_iter()
                .map(|node| {
                    let label = self.node_label(&node);
                    (node, label)
                })
                .collect(),
        })
    }

    /// The site node's settings.
    pub fn site_node(&self) -> Result<SiteNodeConfig> {
        Ok(SiteNodeConfig {
            plant: self.plant_node()?,
            site: self.site.clone(),
            gateway: self.zones.gateway,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped(name: &str) -> SwarmFile {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../examples/swarms")
            .join(name);
        let mut swarm = SwarmFile::load(&path).unwrap();
        swarm.resolve_run_id();
        swarm
    }

    #[test]
    fn each_node_gets_its_own_part_of_the_file() {
        let swarm = shipped("baseline-plan-a-january-week.toml");
        let zone = swarm.zone_node(4).unwrap();
        assert_eq!((zone.zone, zone.agent.zone), (4, 4));
        assert_eq!(zone.agent.run_id, zone.bus.run_id);
        assert!(zone.field.is_none(), "a simulated zone has no device");
        assert_eq!(zone.bus.zones, swarm.zones.count);
        let plant = swarm.plant_node().unwrap();
        let waited: Vec<&str> = plant.expected.iter().map(|(n, _)| n.as_str()).collect();
        assert!(waited.contains(&"zone-5") && waited.contains(&"recorder"));
        assert!(
            !waited.contains(&"plant"),
            "the plant does not wait for itself"
        );
        let recorder = swarm.recorder_node().unwrap();
        assert_eq!(recorder.stepper, Role::Plant);
        assert_eq!(recorder.kpis.zone_names.len(), swarm.zones.count as usize);
        assert!(recorder.kpis.floor_area_m2 > 0.0);
    }

    #[test]
    fn a_file_without_a_run_id_gives_no_node_settings() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../examples/swarms/baseline-plan-a-january-week.toml");
        let mut swarm = SwarmFile::load(&path).unwrap();
        swarm.run_id = None;
        let e = swarm.zone_node(0).unwrap_err().to_string();
        assert!(e.contains("no run id"), "{e}");
    }
}
