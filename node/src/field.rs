//! A gateway zone's field device, as its zone node drives it: polled every
//! `zones.gateway.poll_interval_ms` (each poll's readings published for the site node, the
//! heartbeat toggled while this node is alive), written with each actuation of the zone agent
//! (only inside the safe band, only on change, read back), handed back when the controller
//! is lost (`on_controller_lost`) and when the node stops. The protocol logic is
//! `vavswarm_gateway::Gateway`; this file only schedules it and moves its results to the bus.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use vavswarm_gateway::device::AnyDevice;
use vavswarm_gateway::gateway::{
    ControllerLost, Gateway, GatewayCounters, PollReport, Setpoints, WriteOutcome,
};
use vavswarm_gateway::points::{DeviceKind, Role as PointRole};
use vavswarm_proto::Topic;
use vavswarm_proto::v1::{Mode, ZoneActuation, ZoneReading};

use crate::bus::Bus;
use vavswarm_run::Quantiles;
use vavswarm_swarm::FieldDevice;

/// Zone `zone`'s field device and its gateway.
pub(crate) struct FieldZone {
    zone: u32,
    run_id: String,
    gateway: Gateway<AnyDevice>,
    rt: tokio::runtime::Runtime,
    next_poll: Instant,
    /// The set points last asked of the device and whether they were written (or handed back).
    wanted: Option<Setpoints>,
    written: bool,
    /// The controller was reported lost and the device's slots given back.
    handed_back: bool,
    /// Each poll that reached the device (request to decoded readings), and each write of a
    /// changed command (request to read-back), µs.
    poll_us: Vec<f64>,
    write_us: Vec<f64>,
}

/// What the node writes at the end (`zone-<i>/gateway.json`).
#[derive(Debug, serde::Serialize)]
struct GatewayReport<'a> {
    zone: u32,
    online_at_end: bool,
    counters: &'a GatewayCounters,
    /// Command slots still held after the hand-back (empty when it succeeded).
    still_held: Vec<String>,
    /// A poll that reached the device, and a write of a changed command with its read-back,
    /// µs: p50, p99 and how many.
    poll_us: Quantiles,
    write_us: Quantiles,
    /// Each point's writes over the run (the heartbeat's included), by point name.
    writes_by_point: &'a std::collections::BTreeMap<String, u64>,
}

impl FieldZone {
    /// The gateway of zone `zone`'s device.
    pub(crate) fn of(field: &FieldDevice, run_id: &str, zone: u32) -> Result<FieldZone> {
        let device = &field.device;
        let map = device
            .point_map(DeviceKind::Zone)
            .with_context(|| format!("zones.devices[{zone}]"))?;
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .context("cannot start the gateway's I/O runtime")?;
        Ok(FieldZone {
            zone,
            run_id: run_id.to_string(),
            gateway: Gateway::new(device.config().device(), map, field.gateway),
            rt,
            next_poll: Instant::now(),
            wanted: None,
            written: false,
            handed_back: false,
            poll_us: Vec::new(),
            write_us: Vec::new(),
        })
    }

    /// Polls the device, toggles the heartbeat, retries a write that did not go through, and
    /// publishes what it read (or that it is offline).
    pub(crate) fn poll(&mut self, bus: &Bus) -> Result<()> {
        self.next_poll = Instant::now() + self.gateway.config().poll_interval();
        let was_online = self.gateway.is_online();
        let started = Instant::now();
        let polled = self.rt.block_on(self.gateway.poll());
        if matches!(polled, PollReport::Polled { .. }) {
            self.poll_us.push(started.elapsed().as_secs_f64() * 1e6);
        }
        let online = self.gateway.is_online();
        if online != was_online {
            if online {
                tracing::info!(zone = self.zone, "the field device answers");
            } else {
                tracing::warn!(
                    zone = self.zone,
                    "the field device does not answer: the zone is offline"
                );
            }
        }
        if online {
            if let Err(e) = self.rt.block_on(self.gateway.heartbeat()) {
                tracing::debug!(zone = self.zone, %e, "heartbeat not written");
            }
            // A device that came back is given the set points in force again.
            if !self.written
                && let Some(wanted) = self.wanted
            {
                self.write(wanted);
            }
        }
        let value = |role| {
            self.gateway
                .fresh(role, self.gateway.config().poll_interval() * 3)
                .unwrap_or(f64::NAN)
        };
        let temperature_c = value(PointRole::ZoneTemperature);
        let rh_pct = value(PointRole::ZoneHumidity);
        let counters = self.gateway.counters();
        // A device that answers but whose temperature or humidity was rejected is no zone to
        // control this step: offline too, for the site.
        let usable = online && temperature_c.is_finite() && rh_pct.is_finite();
        let reading = ZoneReading {
            run_id: self.run_id.clone(),
            zone: self.zone,
            online: usable,
            temperature_c,
            rh_pct,
            heating_setpoint_c: value(PointRole::HeatingSetpoint),
            cooling_setpoint_c: value(PointRole::CoolingSetpoint),
            rejected: counters.rejected.total(),
            polls: counters.polls,
        };
        bus.put(&Topic::ZoneReading(self.zone), &reading)
    }

    fn write(&mut self, setpoints: Setpoints) {
        self.wanted = Some(setpoints);
        let started = Instant::now();
        match self.rt.block_on(self.gateway.command(setpoints)) {
            Ok(outcomes) => {
                // Put off (too soon after the last write, or over the day's budget): tried
                // again at the next poll.
                self.written = !outcomes.contains(&WriteOutcome::Deferred);
                if outcomes.iter().any(|o| *o != WriteOutcome::Unchanged) {
                    self.write_us.push(started.elapsed().as_secs_f64() * 1e6);
                }
            }
            Err(e) => {
                self.written = false;
                tracing::warn!(zone = self.zone, %e, "set points not written");
            }
        }
    }

    /// Carries the zone agent's actuation to the device: its set points; or, once the agent
    /// follows its fall-back schedule (no controller), what `on_controller_lost` says:
    /// hand the device back to its own program (the default), or write the schedule.
    pub(crate) fn apply(&mut self, actuation: &ZoneActuation) {
        let setpoints = Setpoints {
            heating_c: actuation.heating_setpoint_c,
            cooling_c: actuation.cooling_setpoint_c,
        };
        let lost = actuation.mode == Mode::Fallback as i32;
        if lost && self.gateway.config().on_controller_lost == ControllerLost::Relinquish {
            self.wanted = None;
            if !self.handed_back {
                match self.rt.block_on(self.gateway.controller_lost(setpoints)) {
                    Ok(()) => {
                        self.handed_back = true;
                        tracing::info!(
                            zone = self.zone,
                            "no controller: the device is handed back to its own program"
                        );
                    }
                    Err(e) => tracing::warn!(zone = self.zone, %e, "hand-back failed"),
                }
            }
            return;
        }
        self.handed_back = false;
        self.write(setpoints);
    }

    /// Gives back every command slot this node wrote and writes `gateway.json` into
    /// `node_dir`.
    pub(crate) fn stop(&mut self, node_dir: &Path) -> Result<()> {
        let still_held = match self.rt.block_on(self.gateway.relinquish_all()) {
            Ok(()) => Vec::new(),
            Err(e) => {
                tracing::error!(zone = self.zone, %e, "command slots not given back");
                e.pending.iter().map(|r| r.name().to_string()).collect()
            }
        };
        let report = GatewayReport {
            zone: self.zone,
            online_at_end: self.gateway.is_online(),
            counters: self.gateway.counters(),
            still_held,
            poll_us: Quantiles::of(&mut self.poll_us),
            write_us: Quantiles::of(&mut self.write_us),
            writes_by_point: self.gateway.writes_by_point(),
        };
        vavswarm_run::write_json(&node_dir.join("gateway.json"), &report)
    }

    /// How long until the next poll.
    pub(crate) fn until_due(&self) -> Duration {
        self.next_poll.saturating_duration_since(Instant::now())
    }
}
