//! The swarm file: one declarative picture of a run (docs/swarm.md).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use vavswarm_agents::BuildingSchedule;
use vavswarm_gateway::config::DeviceConfig;
use vavswarm_gateway::gateway::GatewayConfig;
use vavswarm_gateway::points::{DeviceKind, PointMap, Role as PointRole};
use vavswarm_plant::scenario::Scenario;

use crate::Role;
use crate::controllers::{ControllerSpec, spec_from_table};
use vavswarm_security::Role as SecurityRole;
use vavswarm_security::acl::Identity;
use vavswarm_security::certs::Layout;
use vavswarm_security::zenoh_tls::TlsFiles;

/// A whole swarm: the scenario, the bus, the nodes and their timeouts.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwarmFile {
    /// A short name; the run id is `<name>-<unix time>` unless `run_id` is given.
    #[serde(default = "default_name")]
    pub name: String,
    /// The namespace of every key of this run (`vavswarm/<run_id>/...`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_id: Option<String>,
    #[serde(default)]
    pub scenario: Scenario,
    #[serde(default)]
    pub bus: BusConfig,
    #[serde(default)]
    pub timeouts: Timeouts,
    #[serde(default)]
    pub plant: PlantSection,
    #[serde(default)]
    pub zones: ZonesSection,
    #[serde(default)]
    pub controller: ControllerSection,
    #[serde(default)]
    pub recorder: RecorderSection,
    /// The site node, which paces the steps instead of the plant when the zones are field
    /// devices (`zones.source = "gateway"`).
    #[serde(default)]
    pub site: SiteSection,
    /// The hosts of a swarm that spans machines (`[[hosts]]`, the first the coordinator, where
    /// `vavswarm launch` runs; `vavswarm join FILE --host NAME` on each other); none: one host.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub hosts: Vec<Host>,
    /// Which host runs which node (default: the first host).
    #[serde(default, skip_serializing_if = "Placement::is_empty")]
    pub placement: Placement,
    /// TLS with mutual authentication and the access control by role between hosts
    /// (`[security]`, docs/multi-machine.md).
    #[serde(default, skip_serializing_if = "SecuritySection::is_off")]
    pub security: SecuritySection,
    /// `true`: every node journals what it acts on, and the plant keeps each record until the
    /// recorder has written it, so a node restarted after a crash carries on with nothing lost.
    /// `false` only to measure what that costs (`vavswarm bench swarm`): a restarted node then
    /// starts over, and records sent while the recorder was away are lost (the verdict says so).
    #[serde(default = "yes")]
    pub durable: bool,
    /// The controllers `vavswarm compare` runs, in table order (`[[compare]]`, each a named
    /// controller table); empty: the five kinds with their defaults.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub compare: Vec<NamedController>,
    /// Controllers run beside the commanding one, frozen, by one `shadows` node: each is given
    /// the same states and publishes what it would command on keys of its own, which no zone
    /// applies; the recorder writes them to `shadows.csv` (`[[shadow]]`, docs/swarm.md).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub shadow: Vec<ShadowController>,
}

fn default_name() -> String {
    "swarm".into()
}

/// How the swarm's nodes reach each other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum BusMode {
    /// Every node a client of one router the launcher starts: outside gateways and
    /// controllers join by connecting to it. The bus of a swarm across `[[hosts]]`.
    Router,
    /// Every node a zenoh peer linked to every other (a full mesh over loopback TCP ports the
    /// launcher hands out; no router hop, no scouting): the round about half as long. Outside sessions
    /// join as clients of the launcher's endpoint, as with the router. The default on one
    /// host.
    #[default]
    Mesh,
}

/// Where the zenoh router listens.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusConfig {
    /// Mesh or router; unset, the mesh on one host and routers across `[[hosts]]`
    /// ([`SwarmFile::bus_mode`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<BusMode>,
    /// Loopback address of the router the launcher starts.
    #[serde(default = "default_host")]
    pub host: String,
    /// TCP port; 0 picks a free one (below the kernel's ephemeral range, as the nodes').
    #[serde(default)]
    pub port: u16,
    /// Accept plain TCP between hosts (`[[hosts]]` with addresses that are not loopback).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub insecure: bool,
    /// zenoh's low-latency transport: a put is written to the socket by the thread that
    /// makes it, with no transmission task in between, which shortens the lock-step round
    /// (docs/benchmarks.md). Every session on the router must use the same setting, gateways
    /// included.
    #[serde(default = "default_low_latency")]
    pub low_latency: bool,
}

fn default_low_latency() -> bool {
    true
}

fn default_host() -> String {
    "127.0.0.1".into()
}

impl Default for BusConfig {
    fn default() -> Self {
        BusConfig {
            mode: None,
            host: default_host(),
            port: 0,
            insecure: false,
            low_latency: default_low_latency(),
        }
    }
}

/// How the lock-step's waits for another node end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Waits {
    /// A node is waited for as long as it is present (alive, or restarting under its
    /// supervisor): in a simulated run a slow node is not a dead one, so the records are the
    /// same however loaded the machines are. `stall_s` bounds a wait on a node that is alive
    /// but never answers.
    #[default]
    Presence,
    /// At wall-clock deadlines (`actuation_ms`, `command_ms`): for runs paced in real time.
    Deadline,
}

/// How long each node waits for the others.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timeouts {
    /// The plant waits this long for every node to be alive before the episode starts.
    #[serde(default = "default_startup")]
    pub startup_s: f64,
    /// How the waits below end (default: on a node's presence, not on the clock).
    #[serde(default)]
    pub waits: Waits,
    /// With `waits = "deadline"`, the plant's lock-step barrier: how long it waits for a
    /// zone's actuation before it holds the zone's previous set points.
    #[serde(default = "default_actuation")]
    pub actuation_ms: u64,
    /// With `waits = "deadline"`, how long a zone agent waits for its command after its
    /// sensors before it acts without.
    #[serde(default = "default_command")]
    pub command_ms: u64,
    /// With `waits = "presence"`, how long any wait on a node that is alive but does not
    /// answer lasts before the node is taken as missing for that step (and a warning says so).
    #[serde(default = "default_stall")]
    pub stall_s: f64,
    /// Steps without a command after which a zone follows its copy of the building schedule.
    #[serde(default = "default_fallback")]
    pub fallback_after_steps: u32,
}

fn default_startup() -> f64 {
    30.0
}
fn default_actuation() -> u64 {
    2000
}
fn default_command() -> u64 {
    500
}
fn default_fallback() -> u32 {
    3
}
fn default_stall() -> f64 {
    120.0
}

impl Default for Timeouts {
    fn default() -> Self {
        Timeouts {
            startup_s: default_startup(),
            waits: Waits::default(),
            actuation_ms: default_actuation(),
            command_ms: default_command(),
            fallback_after_steps: default_fallback(),
            stall_s: default_stall(),
        }
    }
}

impl Timeouts {
    pub fn startup(&self) -> Duration {
        Duration::from_secs_f64(self.startup_s)
    }
    pub fn actuation(&self) -> Duration {
        Duration::from_millis(self.actuation_ms)
    }
    pub fn command(&self) -> Duration {
        Duration::from_millis(self.command_ms)
    }

    /// How long the plant waits for a zone's actuation: the deadline, or the stall bound.
    pub fn actuation_wait(&self) -> Duration {
        match self.waits {
            Waits::Deadline => self.actuation(),
            Waits::Presence => Duration::from_secs_f64(self.stall_s),
        }
    }

    /// How long a zone waits for its command: the deadline, or the stall bound.
    pub fn command_wait(&self) -> Duration {
        match self.waits {
            Waits::Deadline => self.command(),
            Waits::Presence => Duration::from_secs_f64(self.stall_s),
        }
    }
}

/// When a node that died is started again.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", tag = "policy")]
pub enum Restart {
    /// A dead node stays dead.
    Never,
    /// Restarted when it exits with a failure (or is killed), at most `max_restarts` times,
    /// `backoff_ms` after it died (doubling each time).
    OnFailure {
        #[serde(default = "default_max_restarts")]
        max_restarts: u32,
        #[serde(default = "default_backoff")]
        backoff_ms: u64,
    },
}

fn default_max_restarts() -> u32 {
    3
}
fn default_backoff() -> u64 {
    200
}

impl Default for Restart {
    fn default() -> Self {
        Restart::OnFailure {
            max_restarts: default_max_restarts(),
            backoff_ms: default_backoff(),
        }
    }
}

/// The plant node's settings.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSection {
    /// `true`: step k waits for every zone's actuation of step k (lock-step); `false`: the
    /// plant runs free and applies whatever actuation has arrived.
    #[serde(default = "yes")]
    pub barrier: bool,
    /// A plant restarted after a crash re-runs the episode from its journal up to the step
    /// where it stopped, publishing nothing, then carries on.
    #[serde(default)]
    pub restart: Restart,
}

fn yes() -> bool {
    true
}

impl Default for PlantSection {
    fn default() -> Self {
        PlantSection {
            barrier: true,
            restart: Restart::default(),
        }
    }
}

/// A host of a swarm that spans machines: its name and where its router listens.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Host {
    /// 1-64 letters, digits, '-', '_' or '.'.
    pub name: String,
    /// The address its router listens on and the others link to (an IP address).
    pub address: std::net::IpAddr,
    /// Its router's TCP port.
    pub port: u16,
}

impl Host {
    /// Its router's zenoh endpoint over plain TCP.
    pub fn endpoint(&self) -> String {
        self.endpoint_over("tcp")
    }

    /// Its router's zenoh endpoint over `protocol` (`tcp`, `tls`).
    pub fn endpoint_over(&self, protocol: &str) -> String {
        let address = std::net::SocketAddr::new(self.address, self.port);
        format!("{protocol}/{address}")
    }
}

/// How a swarm across hosts secures its links (`[security]`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SecuritySection {
    /// The folder `vavswarm certs` made, relative to the swarm file; each host needs its own
    /// `<host>/` folder in it (the CA's certificate and one certificate and key per role).
    /// Set: every link, between hosts and from a node to its host's router, is TLS with
    /// mutual authentication, and nothing else is accepted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub certs: Option<PathBuf>,
    /// With `certs`: every router allows each role what its nodes do and nothing more,
    /// knowing each session by its certificate's common name (`<role>.<host>`). `false` to
    /// trial TLS alone.
    #[serde(default = "yes")]
    pub access_control: bool,
}

impl Default for SecuritySection {
    fn default() -> Self {
        SecuritySection {
            certs: None,
            access_control: true,
        }
    }
}

impl SecuritySection {
    fn is_off(&self) -> bool {
        *self == SecuritySection::default()
    }
}

/// Which host runs which node; a node not named runs on the first host.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub site: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shadows: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recorder: Option<String>,
    /// Zones one by one or in ranges: `{ "0-2" = "floor-1", "5" = "floor-2" }`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub zones: BTreeMap<String, String>,
}

impl Placement {
    fn is_empty(&self) -> bool {
        *self == Placement::default()
    }

    /// The zones a `zones` key names (`"3"` or `"0-2"`).
    fn zone_range(key: &str) -> Option<std::ops::RangeInclusive<u32>> {
        match key.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (a.trim().parse().ok()?, b.trim().parse().ok()?);
                (a <= b).then_some(a..=b)
            }
            None => {
                let z = key.trim().parse().ok()?;
                Some(z..=z)
            }
        }
    }
}

/// Where the zone agents' readings come from and where their set points go.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ZoneSource {
    /// The plant node's EnergyPlus (the default).
    #[default]
    Simulated,
    /// One field device per zone (`[[zones.devices]]`, BACnet/IP or Modbus TCP), and a site
    /// node instead of the plant.
    Gateway,
}

/// A field device as a swarm file holds it: the table as written (so the resolved swarm
/// file in the run folder reads back the same) and what it means.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "toml::Table", into = "toml::Table")]
pub struct Device {
    table: toml::Table,
    config: DeviceConfig,
}

impl TryFrom<toml::Table> for Device {
    type Error = String;
    fn try_from(table: toml::Table) -> Result<Self, String> {
        let config = DeviceConfig::deserialize(toml::Value::Table(table.clone()))
            .map_err(|e| e.message().trim_end().to_string())?;
        config.validate()?;
        Ok(Device { table, config })
    }
}

impl From<Device> for toml::Table {
    fn from(d: Device) -> toml::Table {
        d.table
    }
}

impl Device {
    /// The device's configuration.
    pub fn config(&self) -> &DeviceConfig {
        &self.config
    }

    /// Makes a relative `registry` path absolute against `base` (the swarm file's folder),
    /// so the resolved swarm file in the run folder names the same file.
    fn resolve_registry(&mut self, base: &Path) {
        let (DeviceConfig::Bacnet { registry, .. } | DeviceConfig::Modbus { registry, .. }) =
            &mut self.config;
        if let Some(path) = registry
            && path.is_relative()
        {
            *path = base.join(&*path);
            self.table.insert(
                "registry".into(),
                toml::Value::String(path.display().to_string()),
            );
        }
    }

    /// The validated point map of a device of `kind`.
    pub fn point_map(&self, kind: DeviceKind) -> Result<PointMap> {
        self.config
            .point_map(kind, Path::new("."))
            .map_err(|e| anyhow::anyhow!("{e}"))
    }
}

/// Where the site node's clock comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockSource {
    /// Local wall-clock time in `site.time_zone`, `site.speed` times as fast (the default).
    #[default]
    Wall,
    /// The site device's clock point (an emulator's simulated time, or a building's): a step
    /// begins each time it reaches the next step.
    Device,
}

/// A day of the week, as the swarm file names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Weekday {
    Mon,
    Tue,
    Wed,
    Thu,
    Fri,
    Sat,
    Sun,
}

impl Weekday {
    /// The wire contract's day of week (1 Sunday .. 7 Saturday).
    pub fn wire(self) -> u32 {
        match self {
            Weekday::Sun => 1,
            Weekday::Mon => 2,
            Weekday::Tue => 3,
            Weekday::Wed => 4,
            Weekday::Thu => 5,
            Weekday::Fri => 6,
            Weekday::Sat => 7,
        }
    }
}

/// The site node: the clock, the calendar and the outdoor conditions of a building whose
/// zones are field devices.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteSection {
    /// Wall-clock time (the default) or the site device's clock point.
    #[serde(default)]
    pub clock: ClockSource,
    /// With the wall clock: how many times faster than real time the steps go (1: a step
    /// every `60 / scenario.steps_per_hour` minutes). `vavswarm swarm --speed` overrides it.
    #[serde(default = "default_speed")]
    pub speed: f64,
    /// With the wall clock: the building's IANA time zone (`America/New_York`); the
    /// machine's own when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_zone: Option<String>,
    /// The building's work days (default Monday to Friday): any other day counts as a
    /// holiday in the calendar the controllers see.
    #[serde(default = "default_work_days")]
    pub work_days: Vec<Weekday>,
    /// Holidays, `YYYY-MM-DD`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub holidays: Vec<String>,
    /// Steps the episode lasts (wall clock; none: until stopped with Ctrl-C). With the
    /// device clock the episode ends at the end of `scenario.run_period`, or after this
    /// many steps if sooner.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<u64>,
    /// The site's field device: outdoor temperature and humidity, the HVAC energy meter and
    /// the clock, whichever it maps. Without an outdoor point the weather file's current hour
    /// is used (the records say so); without a meter the energy is unknown (never zero).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub device: Option<Device>,
}

fn default_speed() -> f64 {
    1.0
}

fn default_work_days() -> Vec<Weekday> {
    vec![
        Weekday::Mon,
        Weekday::Tue,
        Weekday::Wed,
        Weekday::Thu,
        Weekday::Fri,
    ]
}

impl Default for SiteSection {
    fn default() -> Self {
        SiteSection {
            clock: ClockSource::default(),
            speed: default_speed(),
            time_zone: None,
            work_days: default_work_days(),
            holidays: Vec::new(),
            steps: None,
            device: None,
        }
    }
}

impl SiteSection {
    /// The holidays as (year, month, day).
    pub fn holiday_dates(&self) -> Result<Vec<(i16, i8, i8)>> {
        self.holidays
            .iter()
            .enumerate()
            .map(|(i, text)| {
                let parse = || -> Option<(i16, i8, i8)> {
                    let mut parts = text.trim().splitn(3, '-');
                    let y = parts.next()?.parse().ok()?;
                    let m = parts.next()?.parse().ok()?;
                    let d = parts.next()?.parse().ok()?;
                    ((1..=12).contains(&m) && (1..=31).contains(&d)).then_some((y, m, d))
                };
                parse().with_context(|| {
                    format!("site.holidays[{i}]: {text:?} is not a date such as 2026-12-25")
                })
            })
            .collect()
    }
}

/// The zone agents: one template fanned out to `count` processes.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZonesSection {
    /// Zone processes; must equal the number of zones the plant controls (or of devices).
    #[serde(default = "default_zones")]
    pub count: u32,
    /// Simulated zones (the default) or field devices.
    #[serde(default)]
    pub source: ZoneSource,
    /// With `source = "gateway"`: one field device per zone, in zone order
    /// (`[[zones.devices]]`, each BACnet/IP or Modbus TCP with its point map;
    /// docs/gateways.md).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub devices: Vec<Device>,
    /// With `source = "gateway"`: how every zone's gateway polls, backs off and hands back.
    #[serde(default)]
    pub gateway: GatewayConfig,
    #[serde(default)]
    pub restart: Restart,
    /// The building's own schedule: what a zone follows when no controller commands it, and
    /// what `train`, `evaluate` and `compare` measure savings against (default: the case
    /// building's, 03:00-19:00 at 71/74 F on work days, 65/80 F otherwise).
    #[serde(default)]
    pub schedule: BuildingSchedule,
}

fn default_zones() -> u32 {
    6
}

impl Default for ZonesSection {
    fn default() -> Self {
        ZonesSection {
            count: default_zones(),
            source: ZoneSource::default(),
            devices: Vec::new(),
            gateway: GatewayConfig::default(),
            restart: Restart::default(),
            schedule: BuildingSchedule::default(),
        }
    }
}

/// The controller node: the controller's kind and settings (see [`ControllerSpec`]), and how
/// the node runs it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(try_from = "toml::Table")]
pub struct ControllerSection {
    #[serde(default)]
    pub restart: Restart,
    /// A checkpoint folder the controller starts from (resume training, or evaluate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint: Option<PathBuf>,
    /// Where the controller saves its checkpoint when the episode ends (learning
    /// controllers; default `<run folder>/checkpoint`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub save_to: Option<PathBuf>,
    /// The controller: `kind` and the kind's own fields.
    #[serde(flatten)]
    pub spec: ControllerSpec,
}

impl TryFrom<toml::Table> for ControllerSection {
    type Error = String;
    fn try_from(mut table: toml::Table) -> Result<Self, String> {
        let field = |e: toml::de::Error, name: &str| format!("controller.{name}: {}", e.message());
        let restart = match table.remove("restart") {
            Some(v) => Restart::deserialize(v).map_err(|e| field(e, "restart"))?,
            None => Restart::default(),
        };
        let path = |table: &mut toml::Table, name: &str| match table.remove(name) {
            Some(v) => PathBuf::deserialize(v)
                .map(Some)
                .map_err(|e| field(e, name)),
            None => Ok(None),
        };
        let checkpoint = path(&mut table, "checkpoint")?;
        let save_to = path(&mut table, "save_to")?;
        Ok(ControllerSection {
            restart,
            checkpoint,
            save_to,
            spec: spec_from_table(table, "controller")?,
        })
    }
}

impl ControllerSection {
    /// A section running `spec` with the default restart policy and no checkpoint.
    pub fn of(spec: ControllerSpec) -> Self {
        ControllerSection {
            spec,
            ..ControllerSection::default()
        }
    }

    /// Where the checkpoint goes at the end of the episode: `save_to`, or the run folder's
    /// `checkpoint`.
    pub fn save_to_in(&self, run_dir: &Path) -> PathBuf {
        self.save_to
            .clone()
            .unwrap_or_else(|| run_dir.join("checkpoint"))
    }
}

/// A controller with a name of its own, as `[[compare]]` lists them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "toml::Table")]
pub struct NamedController {
    /// The row's name in the comparison (and its run folder's): 1-64 letters, digits, '-',
    /// '_' or '.'.
    pub name: String,
    #[serde(flatten)]
    pub spec: ControllerSpec,
}

impl TryFrom<toml::Table> for NamedController {
    type Error = String;
    fn try_from(table: toml::Table) -> Result<Self, String> {
        NamedController::from_table(table, "compare")
    }
}

impl NamedController {
    /// Reads an entry of the array of tables `section` (`compare`, `shadow`).
    fn from_table(mut table: toml::Table, section: &str) -> Result<Self, String> {
        let name = match table.remove("name") {
            Some(toml::Value::String(name)) => name,
            Some(other) => return Err(format!("{section}: name {other} is not a string")),
            None => return Err(format!("{section}: every [[{section}]] entry needs a name")),
        };
        let spec = spec_from_table(table, &format!("{section} {name:?}"))?;
        Ok(NamedController { name, spec })
    }
}

/// A shadow controller, as `[[shadow]]` lists them: a named controller table (as
/// `[[compare]]`'s, its name the one of the keys it publishes on and of `shadows.csv`) and
/// the checkpoint it starts from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "toml::Table")]
pub struct ShadowController {
    /// A checkpoint folder it starts from (needed by an MPC, which cannot identify a model
    /// from commands it does not apply).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint: Option<PathBuf>,
    #[serde(flatten)]
    pub controller: NamedController,
}

impl TryFrom<toml::Table> for ShadowController {
    type Error = String;
    fn try_from(mut table: toml::Table) -> Result<Self, String> {
        let checkpoint = match table.remove("checkpoint") {
            Some(v) => Some(
                PathBuf::deserialize(v)
                    .map_err(|e| format!("shadow.checkpoint: {}", e.message()))?,
            ),
            None => None,
        };
        Ok(ShadowController {
            checkpoint,
            controller: NamedController::from_table(table, "shadow")?,
        })
    }
}

/// The recorder node's settings.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecorderSection {
    #[serde(default)]
    pub restart: Restart,
    /// Step records the plant keeps until the recorder says they are written: how far a
    /// recorder may fall behind, or how many steps it may be away, before records are lost
    /// (the run then says which, and fails).
    #[serde(default = "default_backlog")]
    pub backlog_steps: u32,
}

fn default_backlog() -> u32 {
    20_000
}

impl Default for RecorderSection {
    fn default() -> Self {
        RecorderSection {
            restart: Restart::default(),
            backlog_steps: default_backlog(),
        }
    }
}

/// That a controller's checkpoint folder, if `at` names one, holds a checkpoint of its kind.
fn check_checkpoint(at: &str, spec: &ControllerSpec, dir: Option<&Path>) -> Result<()> {
    let Some(dir) = dir else { return Ok(()) };
    let Some(file) = spec.checkpoint_file() else {
        bail!(
            "{at}.checkpoint is set but a {:?} controller has no checkpoint",
            spec.kind()
        );
    };
    if !dir.join(file).is_file() {
        bail!(
            "{at}.checkpoint: {} holds no {} checkpoint (no {file})",
            dir.display(),
            spec.kind()
        );
    }
    Ok(())
}

impl SwarmFile {
    /// Reads and validates a swarm file.
    pub fn load(path: &Path) -> Result<SwarmFile> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the swarm file {}", path.display()))?;
        let mut swarm: SwarmFile = toml::from_str(&text)
            .with_context(|| format!("{} is not a valid swarm file", path.display()))?;
        // Absolute, so that the copy in the run folder, which every node reads, names the same
        // files.
        swarm.resolve_relative_to(path)?;
        swarm
            .validate()
            .with_context(|| format!("{} is not a valid swarm file", path.display()))?;
        Ok(swarm)
    }

    /// Makes the file's relative paths (point registries, certificates) absolute from the
    /// folder of `path`, the file they were written in.
    pub fn resolve_relative_to(&mut self, path: &Path) -> Result<()> {
        let folder = path.parent().filter(|p| !p.as_os_str().is_empty());
        let base = std::path::absolute(folder.unwrap_or(Path::new(".")))
            .with_context(|| format!("cannot resolve the folder of {}", path.display()))?;
        self.resolve_registries(&base);
        if let Some(certs) = &mut self.security.certs
            && certs.is_relative()
        {
            *certs = base.join(&*certs);
        }
        Ok(())
    }

    /// Checks every field, naming the bad one.
    pub fn validate(&self) -> Result<()> {
        self.scenario.validate()?;
        if let Some(id) = &self.run_id
            && !vavswarm_proto::keys::valid_chunk(id)
        {
            bail!("run_id: {id:?} must be 1-64 letters, digits, '-', '_' or '.'");
        }
        if !vavswarm_proto::keys::valid_chunk(&self.name) {
            bail!(
                "name: {:?} must be 1-64 letters, digits, '-', '_' or '.'",
                self.name
            );
        }
        if self.zones.count == 0 || self.zones.count > 64 {
            bail!("zones.count: {} must be between 1 and 64", self.zones.count);
        }
        self.zones
            .schedule
            .validate()
            .map_err(|e| anyhow::anyhow!("zones.schedule: {e}"))?;
        self.validate_controllers()?;
        self.validate_gateways()?;
        let t = &self.timeouts;
        if !(t.startup_s > 0.0 && t.startup_s.is_finite()) {
            bail!(
                "timeouts.startup_s: {} must be a positive number of seconds",
                t.startup_s
            );
        }
        if t.actuation_ms == 0 {
            bail!("timeouts.actuation_ms must be positive");
        }
        if !(t.stall_s > 0.0 && t.stall_s.is_finite()) {
            bail!(
                "timeouts.stall_s: {} must be a positive number of seconds",
                t.stall_s
            );
        }
        if self.recorder.backlog_steps == 0 {
            bail!("recorder.backlog_steps must be at least 1");
        }
        if t.command_ms == 0 || t.command_ms >= t.actuation_ms {
            bail!(
                "timeouts.command_ms: {} must be positive and below timeouts.actuation_ms ({}), so a zone acts before the plant gives up on it",
                t.command_ms,
                t.actuation_ms
            );
        }
        self.validate_hosts()?;
        if self.bus.host != "127.0.0.1" && self.bus.host != "localhost" && self.bus.host != "::1" {
            bail!(
                "bus.host: {:?}: the launcher starts its router on loopback only",
                self.bus.host
            );
        }
        Ok(())
    }

    fn validate_hosts(&self) -> Result<()> {
        let p = &self.placement;
        if self.hosts.is_empty() {
            if !p.is_empty() {
                bail!(
                    "placement is set but there are no [[hosts]]: name the hosts, or leave placement out"
                );
            }
            if self.tls() {
                bail!(
                    "security.certs: TLS secures the links of a swarm across [[hosts]] (each host's certificates in its own folder); name the hosts, or leave [security] out on one host"
                );
            }
            return Ok(());
        }
        if self.bus.insecure && self.tls() {
            bail!(
                "bus.insecure: the file gives certificates (security.certs) and allows plain TCP too; keep one"
            );
        }
        if self.run_id.is_none() {
            bail!(
                "run_id: a swarm across hosts needs a run id every host shares; set run_id = \"...\" in the file"
            );
        }
        if self.bus.mode == Some(BusMode::Mesh) {
            bail!(
                "bus.mode: a swarm across hosts runs on routers (one a host); set mode = \"router\""
            );
        }
        let mut names = std::collections::BTreeSet::new();
        let mut endpoints = std::collections::BTreeSet::new();
        for (i, host) in self.hosts.iter().enumerate() {
            if !vavswarm_proto::keys::valid_chunk(&host.name) {
                bail!(
                    "hosts[{i}].name: {:?} must be 1-64 letters, digits, '-', '_' or '.'",
                    host.name
                );
            }
            if !names.insert(host.name.as_str()) {
                bail!("hosts[{i}].name: two hosts are named {:?}", host.name);
            }
            if host.port == 0 {
                bail!(
                    "hosts[{i}].port: give the port its router listens on (the others link to it)"
                );
            }
            if !endpoints.insert(host.endpoint()) {
                bail!(
                    "hosts[{i}]: {} is another host's address and port too",
                    host.endpoint()
                );
            }
            if !host.address.is_loopback() && !self.bus.insecure && !self.tls() {
                bail!(
                    "hosts[{i}].address: {} is not loopback, and the links between hosts would be plain TCP: give the certificates (security.certs, made by `vavswarm certs`), or set bus.insecure = true to accept plain TCP in so many words",
                    host.address
                );
            }
        }
        let known = |at: &str, name: &Option<String>| -> Result<()> {
            match name {
                Some(n) if !names.contains(n.as_str()) => bail!(
                    "placement.{at}: {n:?} is not one of the hosts ({})",
                    names.iter().copied().collect::<Vec<_>>().join(", ")
                ),
                _ => Ok(()),
            }
        };
        known("plant", &p.plant)?;
        known("site", &p.site)?;
        known("controller", &p.controller)?;
        known("shadows", &p.shadows)?;
        known("recorder", &p.recorder)?;
        let mut placed = vec![None; self.zones.count as usize];
        for (key, host) in &p.zones {
            known(&format!("zones.{key:?}"), &Some(host.clone()))?;
            let Some(range) = Placement::zone_range(key) else {
                bail!(
                    "placement.zones: {key:?} is not a zone (\"3\") or a range of zones (\"0-2\")"
                );
            };
            for z in range {
                let Some(slot) = placed.get_mut(z as usize) else {
                    bail!(
                        "placement.zones: {key:?} names zone {z}, but zones.count = {}",
                        self.zones.count
                    );
                };
                if slot.replace(key).is_some() {
                    bail!("placement.zones: zone {z} is placed twice ({key:?})");
                }
            }
        }
        // The coordinator writes the verdict from the plant's and the recorder's reports.
        let first = &self.hosts[0];
        for role in [self.stepper(), Role::Recorder] {
            if self.host_of(&role) != Some(first) {
                bail!(
                    "placement.{}: the {} runs on the first host ({:?}, where `vavswarm launch` runs and writes the verdict)",
                    role.name(),
                    role.name(),
                    first.name
                );
            }
        }
        Ok(())
    }

    /// The host that runs `role` (`None` in a one-host swarm).
    pub fn host_of(&self, role: &Role) -> Option<&Host> {
        let first = self.hosts.first()?;
        let p = &self.placement;
        let name = match role {
            Role::Plant => p.plant.as_ref(),
            Role::Site => p.site.as_ref(),
            Role::Controller => p.controller.as_ref(),
            Role::Shadows => p.shadows.as_ref(),
            Role::Recorder => p.recorder.as_ref(),
            Role::Zone(z) => p.zones.iter().find_map(|(key, host)| {
                Placement::zone_range(key)
                    .is_some_and(|r| r.contains(z))
                    .then_some(host)
            }),
        };
        Some(
            name.and_then(|n| self.hosts.iter().find(|h| &h.name == n))
                .unwrap_or(first),
        )
    }

    /// Whether the links are TLS (`security.certs` given).
    pub fn tls(&self) -> bool {
        self.security.certs.is_some()
    }

    /// The endpoint `host`'s router listens on: TLS when the swarm has certificates.
    pub fn router_endpoint(&self, host: &Host) -> String {
        host.endpoint_over(if self.tls() { "tls" } else { "tcp" })
    }

    /// The TLS files `role` uses on `host`, when the swarm has certificates.
    pub fn tls_files(&self, host: &Host, role: SecurityRole) -> Option<TlsFiles> {
        let certs = self.security.certs.as_ref()?;
        Some(TlsFiles::in_layout(&Layout::new(certs), &host.name, role))
    }

    /// Who may do what on every router, when the access control is on: each host's router,
    /// and each node by its role on the host it is placed on.
    pub fn identities(&self) -> Option<Vec<Identity>> {
        if !(self.tls() && self.security.access_control) {
            return None;
        }
        let mut identities: std::collections::BTreeSet<Identity> = self
            .hosts
            .iter()
            .map(|h| Identity::certificate(SecurityRole::Router, &h.name))
            .collect();
        for role in self.roles() {
            if let Some(host) = self.host_of(&role) {
                identities.insert(Identity::certificate(role.security_role(), &host.name));
            }
        }
        Some(identities.into_iter().collect())
    }

    /// A node's name, with its host where the swarm has hosts (for messages).
    pub fn node_label(&self, node: &str) -> String {
        let role = self.roles().into_iter().find(|r| r.name() == node);
        match role.as_ref().and_then(|r| self.host_of(r)) {
            Some(host) => format!("{node} (on host {}, {})", host.name, host.address),
            None => node.to_string(),
        }
    }

    /// Whether the zones are field devices (and a site node paces the steps).
    pub fn has_site(&self) -> bool {
        self.zones.source == ZoneSource::Gateway
    }

    fn validate_gateways(&self) -> Result<()> {
        let site = &self.site;
        if !(site.speed > 0.0 && site.speed.is_finite()) {
            bail!("site.speed: {} must be a positive number", site.speed);
        }
        if let Some(tz) = &site.time_zone {
            jiff::tz::TimeZone::get(tz).map_err(|e| {
                anyhow::anyhow!("site.time_zone: {tz:?} is not a known time zone ({e})")
            })?;
        }
        site.holiday_dates()?;
        if site.work_days.is_empty() {
            bail!("site.work_days: name at least one day, e.g. [\"mon\", \"tue\"]");
        }
        if site.steps == Some(0) {
            bail!("site.steps must be at least 1");
        }
        if !self.has_site() {
            if !self.zones.devices.is_empty() {
                bail!(
                    "zones.devices is set but zones.source is \"simulated\": set zones.source = \"gateway\" to use the devices"
                );
            }
            return Ok(());
        }
        self.zones
            .gateway
            .validate()
            .map_err(|e| anyhow::anyhow!("zones.gateway.{e}"))?;
        let devices = self.zones.devices.len();
        if devices != self.zones.count as usize {
            bail!(
                "zones.devices: {devices} devices for zones.count = {} zones; give one [[zones.devices]] per zone, in zone order",
                self.zones.count
            );
        }
        for (i, device) in self.zones.devices.iter().enumerate() {
            let map = device
                .point_map(DeviceKind::Zone)
                .with_context(|| format!("zones.devices[{i}]"))?;
            for role in [PointRole::ZoneTemperature, PointRole::ZoneHumidity] {
                if map.get(role).is_none() {
                    bail!("zones.devices[{i}]: the point map has no {role} point");
                }
            }
        }
        let site_map = match &site.device {
            Some(device) => Some(device.point_map(DeviceKind::Site).context("site.device")?),
            None => None,
        };
        if site.clock == ClockSource::Device
            && site_map
                .as_ref()
                .is_none_or(|m| m.get(PointRole::Clock).is_none())
        {
            bail!("site.clock = \"device\" needs a site.device whose point map has a clock point");
        }
        if self.timeouts.waits != Waits::Deadline {
            bail!(
                "timeouts.waits: a site paced by a clock needs waits = \"deadline\" (a field device's zone is not waited for while it is away)"
            );
        }
        Ok(())
    }

    /// Makes the devices' relative registry paths absolute against `base`, the folder of the
    /// swarm file they were written in.
    pub fn resolve_registries(&mut self, base: &Path) {
        for device in self
            .zones
            .devices
            .iter_mut()
            .chain(self.site.device.as_mut())
        {
            device.resolve_registry(base);
        }
    }

    fn validate_controllers(&self) -> Result<()> {
        let c = &self.controller;
        let zones = self.zones.count as usize;
        let days = self.scenario.run_period.days();
        c.spec
            .validate("controller", zones, days, c.checkpoint.is_some())?;
        // Across hosts, the checkpoint is on the controller's host only: that host's launcher
        // checks it (`check_checkpoints`).
        if self.hosts.is_empty() {
            check_checkpoint("controller", &c.spec, c.checkpoint.as_deref())?;
        }
        let mut names = std::collections::BTreeSet::new();
        for entry in &self.compare {
            if !vavswarm_proto::keys::valid_chunk(&entry.name) {
                bail!(
                    "compare: name {:?} must be 1-64 letters, digits, '-', '_' or '.'",
                    entry.name
                );
            }
            if !names.insert(entry.name.as_str()) {
                bail!("compare: two entries are named {:?}", entry.name);
            }
            entry
                .spec
                .validate(&format!("compare {:?}", entry.name), zones, days, false)?;
        }
        self.validate_shadows()
    }

    fn validate_shadows(&self) -> Result<()> {
        let zones = self.zones.count as usize;
        let days = self.scenario.run_period.days();
        let mut names = std::collections::BTreeSet::new();
        for (i, entry) in self.shadow.iter().enumerate() {
            let (shadow, checkpoint) = (&entry.controller, entry.checkpoint.as_deref());
            let at = format!("shadow[{i}]");
            if !vavswarm_proto::keys::valid_chunk(&shadow.name) {
                bail!(
                    "{at}.name: {:?} must be 1-64 letters, digits, '-', '_' or '.'",
                    shadow.name
                );
            }
            if !names.insert(shadow.name.as_str()) {
                bail!(
                    "{at}.name: two [[shadow]] entries are named {:?}",
                    shadow.name
                );
            }
            if shadow.spec == ControllerSpec::None {
                bail!("{at}.kind: a shadow needs a controller; \"none\" commands nothing");
            }
            if let Some(learning) = shadow.spec.learning()
                && learning.shadow_needs_checkpoint
                && checkpoint.is_none()
            {
                let kind = shadow.spec.kind();
                bail!(
                    "{at}.checkpoint: an {kind} shadow needs a model to control with (a folder holding {}, e.g. the checkpoint of a `vavswarm train` of the {kind}): a shadow cannot identify one from commands no zone applies",
                    learning.checkpoint_file
                );
            }
            shadow
                .spec
                .validate(&at, zones, days, checkpoint.is_some())?;
            if self.hosts.is_empty() {
                check_checkpoint(&at, &shadow.spec, checkpoint)?;
            }
        }
        Ok(())
    }

    /// Checks the checkpoints the nodes of `roles` (a host's) read: across hosts, each is
    /// needed only where its node runs.
    pub fn check_checkpoints(&self, roles: &[Role]) -> Result<()> {
        if roles.contains(&Role::Controller) {
            let c = &self.controller;
            check_checkpoint("controller", &c.spec, c.checkpoint.as_deref())?;
        }
        if roles.contains(&Role::Shadows) {
            for (i, entry) in self.shadow.iter().enumerate() {
                let at = format!("shadow[{i}]");
                check_checkpoint(&at, &entry.controller.spec, entry.checkpoint.as_deref())?;
            }
        }
        Ok(())
    }

    /// The run id: the given one, or `<name>-<unix time>`.
    pub fn resolve_run_id(&mut self) -> String {
        if self.run_id.is_none() {
            let stamp = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0);
            self.run_id = Some(format!("{}-{stamp}", self.name));
        }
        self.run_id.clone().unwrap_or_default()
    }

    /// Every node of the swarm, in the order the launcher starts them: the recorder, the
    /// controller (unless there is none), the shadows (if any), the zones, and the plant last,
    /// which waits for the others.
    pub fn roles(&self) -> Vec<Role> {
        let mut roles = vec![Role::Recorder];
        if self.controller.spec != ControllerSpec::None {
            roles.push(Role::Controller);
        }
        if !self.shadow.is_empty() {
            roles.push(Role::Shadows);
        }
        roles.extend((0..self.zones.count).map(Role::Zone));
        roles.push(self.stepper());
        roles
    }

    /// The bus the swarm runs on: `bus.mode`, or unset the mesh on one host and routers
    /// across `[[hosts]]` (a mesh spans one host only).
    pub fn bus_mode(&self) -> BusMode {
        self.bus.mode.unwrap_or(if self.hosts.is_empty() {
            BusMode::default()
        } else {
            BusMode::Router
        })
    }

    /// The node that paces the steps: the plant, or the site with gateway zones.
    pub fn stepper(&self) -> Role {
        if self.has_site() {
            Role::Site
        } else {
            Role::Plant
        }
    }

    /// The names of the nodes the plant (or the site) waits for (all but itself).
    pub fn expected_nodes(&self) -> Vec<String> {
        let stepper = self.stepper();
        self.roles()
            .iter()
            .filter(|r| **r != stepper)
            .map(Role::name)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_swarm_file_is_valid() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/swarms");
        let mut files = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                SwarmFile::load(&path).unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
                files += 1;
            }
        }
        assert!(files >= 3, "{files} swarm files in {}", dir.display());
    }

    #[test]
    fn a_swarm_file_written_out_reads_back_the_same() {
        let text = "[controller]\nkind = \"dqn\"\ntraining = false\n[controller.reward]\neta_t = 20.0\n\
                    [[compare]]\nname = \"ours\"\nkind = \"dqn\"\n[compare.learner]\nseed = 3\n\
                    [[compare]]\nname = \"pid\"\nkind = \"pid\"\n";
        let swarm: SwarmFile = toml::from_str(text).unwrap();
        swarm.validate().unwrap();
        let written = toml::to_string_pretty(&swarm).unwrap();
        let back: SwarmFile = toml::from_str(&written).unwrap_or_else(|e| panic!("{e}\n{written}"));
        assert_eq!(back.controller, swarm.controller);
        assert_eq!(back.compare, swarm.compare);
        assert_eq!(back.compare.len(), 2);
        assert!(
            matches!(&back.controller.spec, ControllerSpec::Dqn(c) if c.reward.eta_t == 20.0 && !c.training)
        );
    }

    #[test]
    fn shadows_read_back_and_run_in_one_node_the_plant_does_not_wait_on() {
        let text = "[[shadow]]\nname = \"pid\"\nkind = \"pid\"\n\
                    [[shadow]]\nname = \"dqn-frozen\"\nkind = \"dqn\"\n[shadow.learner]\nseed = 3\n";
        let swarm: SwarmFile = toml::from_str(text).unwrap();
        swarm.validate().unwrap();
        let written = toml::to_string_pretty(&swarm).unwrap();
        let back: SwarmFile = toml::from_str(&written).unwrap_or_else(|e| panic!("{e}\n{written}"));
        assert_eq!(back.shadow, swarm.shadow);
        let names: Vec<&str> = back
            .shadow
            .iter()
            .map(|s| s.controller.name.as_str())
            .collect();
        assert_eq!(names, ["pid", "dqn-frozen"]);
        assert!(
            matches!(&back.shadow[1].controller.spec, ControllerSpec::Dqn(c) if c.learner.seed == 3)
        );
        let roles = swarm.roles();
        assert_eq!(
            roles[..3],
            [Role::Recorder, Role::Controller, Role::Shadows]
        );
        assert_eq!(roles.iter().filter(|r| **r == Role::Shadows).count(), 1);
        assert!(swarm.expected_nodes().contains(&"shadows".to_string()));
        let alone: SwarmFile = toml::from_str("").unwrap();
        assert!(!alone.roles().contains(&Role::Shadows));
    }

    #[test]
    fn a_frozen_shadow_learns_nothing() {
        for kind in crate::controllers::KINDS {
            let mut spec = ControllerSpec::of_kind(kind).unwrap();
            spec.set_training(true);
            spec.freeze();
            match &spec {
                ControllerSpec::Dqn(c) => assert!(!c.training),
                ControllerSpec::Maddpg(c) => assert!(!c.training),
                ControllerSpec::Mpc(c) => assert_eq!(c.refit_every_days, 0.0),
                _ => assert_eq!(spec, ControllerSpec::of_kind(kind).unwrap()),
            }
        }
    }

    #[test]
    fn the_bus_is_the_mesh_on_one_host_and_routers_across_hosts() {
        let one: SwarmFile = toml::from_str("").unwrap();
        assert_eq!(one.bus_mode(), BusMode::Mesh);
        let router: SwarmFile = toml::from_str("[bus]\nmode = \"router\"\n").unwrap();
        assert_eq!(router.bus_mode(), BusMode::Router);
        let hosts = "run_id = \"r-1\"\n[[hosts]]\nname = \"a\"\naddress = \"127.0.0.1\"\nport = 17447\n\
                     [[hosts]]\nname = \"b\"\naddress = \"127.0.0.2\"\nport = 17448\n";
        let across: SwarmFile = toml::from_str(hosts).unwrap();
        across.validate().unwrap();
        assert_eq!(across.bus_mode(), BusMode::Router);
        let meshed: SwarmFile =
            toml::from_str(&format!("{hosts}[bus]\nmode = \"mesh\"\n")).unwrap();
        let err = meshed.validate().unwrap_err().to_string();
        assert!(err.contains("bus.mode"), "{err}");
    }

    #[test]
    fn an_empty_file_is_the_baseline_swarm() {
        let swarm: SwarmFile = toml::from_str("").unwrap();
        swarm.validate().unwrap();
        assert_eq!(swarm.zones.count, 6);
        assert_eq!(swarm.controller.spec, ControllerSpec::default());
        assert_eq!(swarm.expected_nodes().len(), 8);
    }

    const TWO_HOSTS: &str = "run_id = \"r1\"\n\
        [[hosts]]\nname = \"ws\"\naddress = \"10.0.0.1\"\nport = 7447\n\
        [[hosts]]\nname = \"floor1\"\naddress = \"10.0.0.2\"\nport = 7447\n\
        [placement]\ncontroller = \"floor1\"\nzones = { \"3-5\" = \"floor1\" }\n";

    #[test]
    fn with_certificates_every_router_listens_on_tls_and_knows_each_node_by_role_and_host() {
        let text = format!("{TWO_HOSTS}[security]\ncerts = \"/pki\"\n");
        let swarm: SwarmFile = toml::from_str(&text).unwrap();
        swarm.validate().unwrap();
        let floor1 = &swarm.hosts[1];
        assert_eq!(swarm.router_endpoint(floor1), "tls/10.0.0.2:7447");
        let files = swarm.tls_files(floor1, SecurityRole::Zone).unwrap();
        assert_eq!(files.certificate, Path::new("/pki/floor1/zone.pem"));
        assert_eq!(files.root_ca, Path::new("/pki/floor1/ca.pem"));
        let names: Vec<String> = swarm
            .identities()
            .unwrap()
            .into_iter()
            .map(|i| i.common_name.unwrap())
            .collect();
        for name in [
            "router.ws",
            "router.floor1",
            "plant.ws",
            "recorder.ws",
            "zone.ws",
            "zone.floor1",
            "controller.floor1",
        ] {
            assert!(names.contains(&name.to_string()), "{name} in {names:?}");
        }
        // Nothing placed there, nothing allowed: no controller on ws, no plant on floor1.
        assert!(!names.contains(&"controller.ws".to_string()));
        assert!(!names.contains(&"plant.floor1".to_string()));
        // Plain TCP between hosts needs insecure = true in so many words.
        let plain: SwarmFile = toml::from_str(TWO_HOSTS).unwrap();
        let err = format!("{:#}", plain.validate().unwrap_err());
        assert!(
            err.contains("hosts[0].address") && err.contains("security.certs"),
            "{err}"
        );
        assert_eq!(plain.router_endpoint(&plain.hosts[0]), "tcp/10.0.0.1:7447");
        assert!(plain.identities().is_none());
        let tls_alone: SwarmFile = toml::from_str(&format!(
            "{TWO_HOSTS}[security]\ncerts = \"/pki\"\naccess_control = false\n"
        ))
        .unwrap();
        assert!(tls_alone.identities().is_none());
        // The controller's checkpoint is looked for on its host only.
        let text = format!(
            "{TWO_HOSTS}[bus]\ninsecure = true\n[controller]\nkind = \"dqn\"\ntraining = false\ncheckpoint = \"/no/such/folder\"\n"
        );
        let swarm: SwarmFile = toml::from_str(&text).unwrap();
        swarm.validate().unwrap();
        swarm
            .check_checkpoints(&[Role::Plant, Role::Zone(0)])
            .unwrap();
        let err = format!(
            "{:#}",
            swarm.check_checkpoints(&[Role::Controller]).unwrap_err()
        );
        assert!(err.contains("controller.checkpoint"), "{err}");
    }

    #[test]
    fn bad_fields_are_named() {
        let bad = |text: &str, field: &str| {
            let err = match toml::from_str::<SwarmFile>(text) {
                Err(e) => e.to_string(),
                Ok(s) => format!("{:#}", s.validate().unwrap_err()),
            };
            assert!(err.contains(field), "{text:?} -> {err}");
        };
        bad("[zones]\ncount = 0\n", "zones.count");
        bad("[controller]\nkind = \"dqn9\"\n", "controller.kind");
        bad(
            "[timeouts]\ncommand_ms = 5000\nactuation_ms = 100\n",
            "timeouts.command_ms",
        );
        bad("[zones]\ncont = 6\n", "cont");
        bad("[security]\ncerts = \"pki\"\n", "security.certs");
        bad(
            &format!("{TWO_HOSTS}[bus]\ninsecure = true\n[security]\ncerts = \"pki\"\n"),
            "bus.insecure",
        );
        bad("run_id = \"a/b\"\n", "run_id");
        bad("[zones.restart]\npolicy = \"sometimes\"\n", "sometimes");
        bad("[scenario]\nsteps_per_hour = 7\n", "steps_per_hour");
        bad(
            "[controller]\noccupied_from_h = 18.0\noccupied_to_h = 8.0\n",
            "controller: occupied_from_h",
        );
        bad(
            "[controller]\nsetback = { heating_f = 80.0, cooling_f = 60.0 }\n",
            "controller: setback",
        );
        bad(
            "[zones.schedule]\noccupied_from_h = 18.0\noccupied_to_h = 8.0\n",
            "zones.schedule: occupied_from_h",
        );
        bad("[controller]\nkind = \"pid\"\ngain = 1.0\n", "gain");
        bad(
            "[controller]\nkind = \"dqn\"\n[controller.learner]\ngama = 0.9\n",
            "gama",
        );
        bad(
            "[zones]\ncount = 4\n[controller]\nkind = \"dqn\"\n",
            "controller.zones: 6",
        );
        bad("[[compare]]\nkind = \"pid\"\n", "needs a name");
        bad(
            "[[shadow]]\nkind = \"pid\"\n",
            "every [[shadow]] entry needs a name",
        );
        bad(
            "[[shadow]]\nname = \"a/b\"\nkind = \"pid\"\n",
            "shadow[0].name",
        );
        bad(
            "[[shadow]]\nname = \"a\"\n[[shadow]]\nname = \"a\"\nkind = \"pid\"\n",
            "shadow[1].name: two [[shadow]] entries",
        );
        bad(
            "[[shadow]]\nname = \"off\"\nkind = \"none\"\n",
            "shadow[0].kind",
        );
        bad(
            "[[shadow]]\nname = \"m\"\nkind = \"mpc\"\n",
            "shadow[0].checkpoint",
        );
        bad(
            "[[shadow]]\nname = \"m\"\nkind = \"mpc\"\ncheckpoint = \"/nowhere\"\n",
            "shadow[0].checkpoint: /nowhere holds no mpc checkpoint",
        );
        bad(
            "[[shadow]]\nname = \"p\"\nkind = \"pid\"\ncheckpoint = \"/nowhere\"\n",
            "shadow[0].checkpoint is set",
        );
        bad(
            "[[shadow]]\nname = \"p\"\nkind = \"pid\"\ngain = 1\n",
            "gain",
        );
        bad(
            "[[compare]]\nname = \"a\"\nkind = \"pid\"\n[[compare]]\nname = \"a\"\nkind = \"dqn\"\n",
            "two entries are named",
        );
        // An MPC whose identification outlasts the run would end with no model.
        let short = "[scenario]\nrun_period = { begin = \"01-02\", end = \"01-05\" }\n";
        bad(
            &format!("{short}[controller]\nkind = \"mpc\"\n"),
            "controller.identification_days: 14 days",
        );
        let fits = format!(
            "{short}[controller]\nkind = \"mpc\"\nidentification_days = 2.0\nholdout_days = 0.5\n"
        );
        toml::from_str::<SwarmFile>(&fits)
            .unwrap()
            .validate()
            .unwrap();
    }
}
