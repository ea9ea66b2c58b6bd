//! `vavswarm emulate FILE`: a building on the network. The swarm file's scenario runs in
//! EnergyPlus, paced in real or accelerated time, and each zone is served as a field device
//! at the address its `[[zones.devices]]` entry gives (BACnet/IP or Modbus TCP, the emulated
//! device layout of docs/gateways.md): temperature and humidity read-only, commandable set
//! points whose relinquish default is the building's own schedule, a heartbeat. The site
//! device (`site.device`) serves the outdoor conditions, the HVAC energy meter and the
//! simulated clock. The same swarm file then runs against it: hardware-in-the-loop without
//! hardware.
//!
//! Each step the emulator publishes the readings and the clock, waits out the step's wall
//! time (`step / speed`), then applies the set points in force on each device (the highest
//! priority written, else the schedule) for the step. By default the first step waits until
//! every device has been polled once, so a swarm started after the emulator misses nothing.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use vavswarm_agents::BuildingSchedule;
use vavswarm_gateway::config::DeviceConfig;
use vavswarm_gateway::emulator::{
    BacnetServer, Emulated, EmulatedSite, EmulatedZone, ModbusServer, SiteInit, ZoneInit,
    site_bacnet_points, site_modbus_points, zone_bacnet_points, zone_modbus_layout,
};
use vavswarm_plant::energyplus::{
    self, Decision, Engine, Observation, StepHandler, ZoneInfo, ZoneSetpoints,
};
use vavswarm_proto::paper::f_to_c;

use vavswarm_swarm::{Device, SwarmFile};

/// `vavswarm emulate`: serve a simulated building as field devices.
#[derive(Args, Debug)]
pub struct EmulateArgs {
    /// The swarm file: its scenario is simulated, its `[[zones.devices]]` and `site.device`
    /// addresses are where the devices are served.
    pub swarm: PathBuf,
    /// How many times faster than real time (1: a 5-minute step takes 5 minutes).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Start stepping at once instead of waiting for every device to be polled.
    #[arg(long)]
    pub no_wait: bool,
    /// Seconds to keep serving after the last step (the swarm reads the final meter and clock).
    #[arg(long, default_value_t = 30.0)]
    pub linger_s: f64,
    /// Where to write `emulator.json` and EnergyPlus's output (default: a folder under runs/).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// How an emulator runs.
#[derive(Debug, Clone)]
pub struct EmulatorOptions {
    pub speed: f64,
    /// Hold the first step until every device has been polled once (at most this long).
    pub wait_for_clients: Option<Duration>,
    pub out_dir: PathBuf,
}

/// What `emulator.json` says.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct EmulatorReport {
    pub steps: u64,
    pub zones: Vec<ZoneInfo>,
    /// EnergyPlus's HVAC electricity over the run, J: the meter's final reading.
    pub hvac_energy_j: f64,
    pub speed: f64,
    /// Steps whose wall time ran over (EnergyPlus slower than the pace asked for).
    pub late_steps: u64,
    /// Seconds from the first step to the last.
    pub seconds: f64,
}

/// Where and how one device is served.
enum Served {
    Bacnet(Option<Box<BacnetServer>>),
    Modbus(Option<ModbusServer>),
}

/// One served device: its state, how it is served, and where.
struct ServedDevice {
    state: Emulated,
    config: DeviceConfig,
    served: Served,
    kind: DeviceSort,
    instance: u32,
}

#[derive(Clone, Copy)]
enum DeviceSort {
    Zone,
    Site,
}

impl ServedDevice {
    async fn start(&mut self) -> Result<()> {
        match &self.config {
            DeviceConfig::Bacnet { address, .. } => {
                let layout = match self.kind {
                    DeviceSort::Zone => zone_bacnet_points(8),
                    DeviceSort::Site => site_bacnet_points(),
                };
                let server = BacnetServer::start(&self.state, &layout, self.instance, *address)
                    .await
                    .with_context(|| format!("cannot serve the device at {address}"))?;
                self.served = Served::Bacnet(Some(Box::new(server)));
            }
            DeviceConfig::Modbus { address, .. } => {
                let layout = match self.kind {
                    DeviceSort::Zone => zone_modbus_layout(),
                    DeviceSort::Site => site_modbus_points(),
                };
                let server = ModbusServer::start(&self.state, &layout, *address)
                    .await
                    .with_context(|| format!("cannot serve the device at {address}"))?;
                self.served = Served::Modbus(Some(server));
            }
        }
        Ok(())
    }

    async fn stop(&mut self) {
        match &mut self.served {
            Served::Bacnet(server) => {
                if let Some(s) = server.take() {
                    s.stop().await;
                }
            }
            Served::Modbus(server) => {
                if let Some(s) = server.take() {
                    s.stop().await;
                }
            }
        }
    }

    fn address(&self) -> SocketAddr {
        match &self.config {
            DeviceConfig::Bacnet { address, .. } => SocketAddr::V4(*address),
            DeviceConfig::Modbus { address, .. } => *address,
        }
    }
}

/// A running emulator: its devices can be stopped and started again (a device that
/// disappears), their states read and faulted; [`Emulator::wait`] returns when the run ends.
pub struct Emulator {
    rt: tokio::runtime::Runtime,
    zones: Vec<EmulatedZone>,
    site: Option<EmulatedSite>,
    devices: Arc<Mutex<Vec<ServedDevice>>>,
    run: Option<std::thread::JoinHandle<Result<EmulatorReport>>>,
}

/// The EnergyPlus side: readings out to the devices, set points in from them, paced.
struct Pacer {
    zones: Vec<EmulatedZone>,
    site: Option<EmulatedSite>,
    devices: Vec<Emulated>,
    schedule: BuildingSchedule,
    period: Duration,
    wait_for_clients: Option<Duration>,
    next: Option<Instant>,
    first: Option<Instant>,
    energy_j: f64,
    late_steps: u64,
}

impl StepHandler for Pacer {
    fn decide(&mut self, obs: &Observation) -> Decision {
        self.energy_j += obs.last_step_energy.hvac_j;
        let band = self
            .schedule
            .band(obs.time.is_workday(), obs.time.hour_of_day);
        let (heating_c, cooling_c) = (f_to_c(band.heating_f), f_to_c(band.cooling_f));
        for (zone, reading) in self.zones.iter().zip(&obs.zones) {
            zone.set_readings(reading.temperature_c, reading.rh_pct, f64::NAN);
            zone.set_schedule(heating_c, cooling_c);
        }
        let sim_hours = (f64::from(obs.time.day_of_year) - 1.0) * 24.0 + obs.time.hour_of_day;
        if let Some(site) = &self.site {
            site.set(SiteInit {
                outdoor_c: obs.site.outdoor_drybulb_c,
                outdoor_rh_pct: obs.site.outdoor_rh_pct,
                energy_j: self.energy_j,
                sim_hours,
            });
        }
        if obs.step == 0
            && let Some(limit) = self.wait_for_clients
        {
            let since = Instant::now();
            while self.devices.iter().any(|d| d.requests() == 0) && since.elapsed() < limit {
                std::thread::sleep(Duration::from_millis(10));
            }
            if self.devices.iter().any(|d| d.requests() == 0) {
                tracing::warn!(
                    "not every device was polled within {} s; starting anyway",
                    limit.as_secs()
                );
            } else {
                tracing::info!("every device has been polled: the clock starts");
            }
        }
        let now = Instant::now();
        self.first.get_or_insert(now);
        let end = self.next.unwrap_or(now) + self.period;
        if end > now {
            std::thread::sleep(end - now);
        } else {
            self.late_steps += 1;
        }
        self.next = Some(end.max(now));
        let setpoints = self
            .zones
            .iter()
            .map(|zone| {
                let (heating_c, cooling_c) = zone.effective_setpoints();
                Some(ZoneSetpoints {
                    heating_c,
                    cooling_c,
                })
            })
            .collect();
        Decision::Act(setpoints)
    }
}

fn served(device: &Device, state: &Emulated, kind: DeviceSort, instance: u32) -> ServedDevice {
    ServedDevice {
        state: state.clone(),
        config: device.config().clone(),
        served: Served::Bacnet(None),
        kind,
        instance,
    }
}

impl Emulator {
    /// Serves `swarm`'s devices and starts its scenario in EnergyPlus.
    pub fn start(swarm: &SwarmFile, options: EmulatorOptions) -> Result<Emulator> {
        if !swarm.has_site() || swarm.zones.devices.is_empty() {
            bail!(
                "the swarm file's zones are simulated: set zones.source = \"gateway\" with one [[zones.devices]] per zone, at the addresses to serve them on"
            );
        }
        if !(options.speed > 0.0 && options.speed.is_finite()) {
            bail!("--speed {} must be a positive number", options.speed);
        }
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()
            .context("cannot start the emulator's I/O runtime")?;
        let schedule = swarm.zones.schedule;
        let initial = ZoneInit {
            heating_c: f_to_c(schedule.setback.heating_f),
            cooling_c: f_to_c(schedule.setback.cooling_f),
            ..ZoneInit::default()
        };
        let zones: Vec<EmulatedZone> = swarm
            .zones
            .devices
            .iter()
            .map(|_| EmulatedZone::new(initial))
            .collect();
        let site = swarm
            .site
            .device
            .as_ref()
            .map(|_| EmulatedSite::new(SiteInit::default()));
        let mut devices = Vec::new();
        for (i, (device, zone)) in swarm.zones.devices.iter().zip(&zones).enumerate() {
            devices.push(served(
                device,
                zone.device(),
                DeviceSort::Zone,
                1000 + i as u32,
            ));
        }
        if let (Some(device), Some(site)) = (&swarm.site.device, &site) {
            devices.push(served(device, site.device(), DeviceSort::Site, 999));
        }
        rt.block_on(async {
            for d in &mut devices {
                d.start().await?;
            }
            anyhow::Ok(())
        })?;
        for d in &devices {
            tracing::info!(address = %d.address(), "serving");
        }
        let states: Vec<Emulated> = devices.iter().map(|d| d.state.clone()).collect();
        let devices = Arc::new(Mutex::new(devices));

        let engine = Engine::find_or_provision()?;
        let prepared = swarm.scenario.prepare(&engine)?;
        let spec = prepared.run_spec(options.out_dir.join("energyplus"));
        let step_s = 3600.0 / f64::from(swarm.scenario.steps_per_hour);
        let pacer = Pacer {
            zones: zones.clone(),
            site: site.clone(),
            devices: states,
            schedule,
            period: Duration::from_secs_f64(step_s / options.speed),
            wait_for_clients: options.wait_for_clients,
            next: None,
            first: None,
            energy_j: 0.0,
            late_steps: 0,
        };
        let expected = swarm.zones.count as usize;
        let end_h = f64::from(swarm.scenario.run_period.end.day_of_year()) * 24.0;
        let site_at_end = site.clone();
        let speed = options.speed;
        let out_dir = options.out_dir.clone();
        let run = std::thread::Builder::new()
            .name("emulator".into())
            .spawn(move || -> Result<EmulatorReport> {
                let (summary, pacer) = energyplus::run(&engine, spec, pacer)?;
                if summary.zones.len() != expected {
                    bail!(
                        "the model has {} controllable zones but the swarm file gives {expected} devices",
                        summary.zones.len()
                    );
                }
                // The clock's end and the meter's total: what the site node closes on.
                if let Some(site) = &site_at_end {
                    site.set(SiteInit {
                        outdoor_c: f64::NAN,
                        outdoor_rh_pct: f64::NAN,
                        energy_j: summary.energy.hvac_j,
                        sim_hours: end_h,
                    });
                }
                let report = EmulatorReport {
                    steps: summary.steps,
                    zones: summary.zones,
                    hvac_energy_j: summary.energy.hvac_j,
                    speed,
                    late_steps: pacer.late_steps,
                    seconds: pacer.first.map_or(0.0, |t| t.elapsed().as_secs_f64()),
                };
                vavswarm_run::write_json(&out_dir.join("emulator.json"), &report)?;
                Ok(report)
            })
            .context("cannot start the emulator's thread")?;
        Ok(Emulator {
            rt,
            zones,
            site,
            devices,
            run: Some(run),
        })
    }

    /// Zone `i`'s emulated device (readings, priority arrays, fault injection).
    pub fn zone(&self, i: usize) -> Option<&EmulatedZone> {
        self.zones.get(i)
    }

    /// The site device, if the swarm file has one.
    pub fn site(&self) -> Option<&EmulatedSite> {
        self.site.as_ref()
    }

    /// Stops serving zone `i`'s device: it disappears from the network.
    pub fn stop_zone(&self, i: usize) {
        let mut devices = self.devices.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(d) = devices.get_mut(i) {
            self.rt.block_on(d.stop());
        }
    }

    /// Serves zone `i`'s device again, on the same address.
    pub fn start_zone(&self, i: usize) -> Result<()> {
        let mut devices = self.devices.lock().unwrap_or_else(|p| p.into_inner());
        match devices.get_mut(i) {
            Some(d) => self.rt.block_on(d.start()),
            None => bail!("no zone device {i}"),
        }
    }

    /// Waits for the simulation to end; the devices are still served.
    pub fn wait(&mut self) -> Result<EmulatorReport> {
        let run = self
            .run
            .take()
            .context("the emulator was already waited for")?;
        run.join()
            .map_err(|_| anyhow::anyhow!("the emulator's thread panicked"))?
    }

    /// Stops serving every device (a simulation still running ends on its own).
    pub fn shutdown(self) {
        let mut devices = self.devices.lock().unwrap_or_else(|p| p.into_inner());
        self.rt.block_on(async {
            for d in devices.iter_mut() {
                d.stop().await;
            }
        });
    }
}

/// `vavswarm emulate`.
pub fn run(args: &EmulateArgs) -> Result<()> {
    let swarm = SwarmFile::load(&args.swarm)?;
    let out_dir = args.out.clone().unwrap_or_else(|| {
        let stamp = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        Path::new("runs").join(format!("emulate-{}-{stamp}", swarm.name))
    });
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("cannot create {}", out_dir.display()))?;
    let mut emulator = Emulator::start(
        &swarm,
        EmulatorOptions {
            speed: args.speed,
            wait_for_clients: (!args.no_wait)
                .then(|| swarm.timeouts.startup().max(Duration::from_secs(600))),
            out_dir: out_dir.clone(),
        },
    )?;
    eprintln!(
        "vavswarm emulate: serving {} zone devices{} at {}x; {}",
        swarm.zones.devices.len(),
        if emulator.site().is_some() {
            " and the site device"
        } else {
            ""
        },
        args.speed,
        if args.no_wait {
            "stepping now"
        } else {
            "the clock starts when every device has been polled"
        }
    );
    let report = emulator.wait()?;
    eprintln!(
        "vavswarm emulate: {} steps, {:.1} MJ of HVAC electricity ({} late); serving {} s more",
        report.steps,
        report.hvac_energy_j / 1e6,
        report.late_steps,
        args.linger_s
    );
    std::thread::sleep(Duration::from_secs_f64(args.linger_s.max(0.0)));
    emulator.shutdown();
    Ok(())
}

/// The point maps of the emulated devices, as shipped in `examples/swarms/points/`.
pub(crate) const POINT_MAPS: [(&str, &str); 3] = [
    (
        "emulated-zone-bacnet.csv",
        include_str!("../../examples/swarms/points/emulated-zone-bacnet.csv"),
    ),
    (
        "emulated-site-bacnet.csv",
        include_str!("../../examples/swarms/points/emulated-site-bacnet.csv"),
    ),
    (
        "emulated-zone-modbus.csv",
        include_str!("../../examples/swarms/points/emulated-zone-modbus.csv"),
    ),
];

/// Writes `POINT_MAPS` into `dir`.
pub fn write_point_maps(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    for (name, text) in POINT_MAPS {
        let path = dir.join(name);
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// A swarm file for an accelerated run against the emulator on loopback: one January day of
/// plan A, its six zones as `protocol` ("bacnet" or "modbus") devices on free ports with the
/// emulated devices' maps in `points` (see [`write_point_maps`]), a BACnet site device whose
/// clock the site follows, short polls and time-outs; `controller` is the `[controller]`
/// table's body and `extra` is appended.
pub fn loopback_swarm(
    name: &str,
    protocol: &str,
    points: &Path,
    controller: &str,
    extra: &str,
) -> Result<String> {
    // Below the ephemeral range, as the swarm's own ports (`bus::free_listen_ports` says why).
    let ports = vavswarm_node::bus::free_listen_ports("127.0.0.1", 7)?;
    let (site_port, zone_ports) = (ports[0], &ports[1..]);
    let map = |file: &str| points.join(file).display().to_string();
    let mut text = format!(
        "name = \"{name}\"\n\
         [scenario]\nplan = \"plan-a\"\nvariant = \"open\"\nlocation = \"greenville\"\n\
         run_period = {{ begin = \"01-04\", end = \"01-04\" }}\n\
         [timeouts]\nwaits = \"deadline\"\nactuation_ms = 120\ncommand_ms = 60\nstartup_s = 60\n\
         [controller]\n{controller}\n\
         [site]\nclock = \"device\"\n\
         [site.device]\nprotocol = \"bacnet\"\naddress = \"127.0.0.1:{site_port}\"\nregistry = \"{}\"\n\
         [zones]\ncount = 6\nsource = \"gateway\"\n\
         [zones.gateway]\npoll_interval_ms = 25\nheartbeat_interval_ms = 500\nbackoff_initial_ms = 100\nbackoff_max_ms = 400\n",
        map("emulated-site-bacnet.csv")
    );
    let zone_map = map(&format!("emulated-zone-{protocol}.csv"));
    for port in zone_ports {
        text.push_str(&format!(
            "[[zones.devices]]\nprotocol = \"{protocol}\"\naddress = \"127.0.0.1:{port}\"\ntimeout_ms = 300\nregistry = \"{zone_map}\"\n"
        ));
    }
    text.push_str(extra);
    Ok(text)
}
