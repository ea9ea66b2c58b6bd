//! The zone gateway's logic, protocol-agnostic: polling, validated readings with their age,
//! safe writes with read-back, priority hand-back, heartbeat, offline detection with back-off,
//! and the counters of all of it.
//!
//! [`Gateway`] runs no loop of its own: the node that owns it calls [`Gateway::poll`] every
//! [`GatewayConfig::poll_interval`], [`Gateway::command`] when the zone agent actuates,
//! [`Gateway::heartbeat`] while its supervisor is alive, [`Gateway::controller_lost`] when the
//! controller falls silent, and [`Gateway::relinquish_all`] when it stops.

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::band;
use crate::codec::{self, RawValue, RejectCounts, Rejection};
use crate::device::{DeviceError, FieldDevice};
use crate::points::{DeviceKind, Point, PointMap, Role};

/// What a gateway does when its controller falls silent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerLost {
    /// Give every command slot back: the device's own program takes over (the default).
    #[default]
    Relinquish,
    /// Keep commanding, with the building schedule's set points the caller passes.
    FollowSchedule,
}

/// The longest back-off [`GatewayConfig::validate`] accepts, ms (a day).
pub const MAX_BACKOFF_MS: u64 = 86_400_000;

/// How a gateway behaves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GatewayConfig {
    /// How often the owner should poll, ms.
    #[serde(default = "GatewayConfig::default_poll_ms")]
    pub poll_interval_ms: u64,
    /// The first wait before reconnecting to a device that stopped answering, ms.
    #[serde(default = "GatewayConfig::default_backoff_initial_ms")]
    pub backoff_initial_ms: u64,
    /// The longest wait between reconnection attempts, ms (the wait doubles up to it).
    #[serde(default = "GatewayConfig::default_backoff_max_ms")]
    pub backoff_max_ms: u64,
    /// What to do when the controller falls silent.
    #[serde(default)]
    pub on_controller_lost: ControllerLost,
    /// The heartbeat is toggled at most this often, ms (a device's EEPROM or flash wears
    /// with every write: after every 10 s poll it was 8,640 writes a day).
    #[serde(default = "GatewayConfig::default_heartbeat_ms")]
    pub heartbeat_interval_ms: u64,
    /// A set point read back within this many °C of what was written counts as written (a
    /// device that rounds to 0.5 °F is off by at most 0.14 °C): it is not written again
    /// every step.
    #[serde(default = "GatewayConfig::default_readback_tolerance_c")]
    pub readback_tolerance_c: f64,
    /// The shortest time between two writes of one point, ms (0: none); a command that comes
    /// sooner is written once the time has passed.
    #[serde(default)]
    pub min_write_interval_ms: u64,
    /// The most writes of one point in any 24 hours; a command over the budget is not
    /// written (counted, and tried again at the next poll once the budget allows).
    #[serde(default = "GatewayConfig::default_writes_per_day")]
    pub max_writes_per_point_per_day: u32,
}

impl GatewayConfig {
    fn default_poll_ms() -> u64 {
        10_000
    }
    fn default_backoff_initial_ms() -> u64 {
        1_000
    }
    fn default_backoff_max_ms() -> u64 {
        60_000
    }
    fn default_heartbeat_ms() -> u64 {
        60_000
    }
    fn default_readback_tolerance_c() -> f64 {
        0.15
    }
    fn default_writes_per_day() -> u32 {
        1_000
    }

    /// The poll interval.
    pub fn poll_interval(&self) -> Duration {
        Duration::from_millis(self.poll_interval_ms)
    }

    /// Checks the values, naming the bad field.
    pub fn validate(&self) -> Result<(), String> {
        if self.poll_interval_ms == 0 {
            return Err("poll_interval_ms must be above 0".into());
        }
        if self.backoff_initial_ms == 0 {
            return Err("backoff_initial_ms must be above 0".into());
        }
        if self.backoff_max_ms > MAX_BACKOFF_MS {
            return Err(format!(
                "backoff_max_ms ({}) is above a day ({MAX_BACKOFF_MS}); a device that came back \
                 would wait that long to be seen",
                self.backoff_max_ms
            ));
        }
        if !(self.readback_tolerance_c.is_finite()
            && (0.0..=1.0).contains(&self.readback_tolerance_c))
        {
            return Err(format!(
                "readback_tolerance_c ({}) must be between 0 and 1 °C",
                self.readback_tolerance_c
            ));
        }
        if self.max_writes_per_point_per_day == 0 {
            return Err("max_writes_per_point_per_day must be above 0".into());
        }
        if self.backoff_max_ms < self.backoff_initial_ms {
            return Err(format!(
                "backoff_max_ms ({}) must be at least backoff_initial_ms ({})",
                self.backoff_max_ms, self.backoff_initial_ms
            ));
        }
        Ok(())
    }
}

impl Default for GatewayConfig {
    fn default() -> Self {
        GatewayConfig {
            poll_interval_ms: Self::default_poll_ms(),
            backoff_initial_ms: Self::default_backoff_initial_ms(),
            backoff_max_ms: Self::default_backoff_max_ms(),
            on_controller_lost: ControllerLost::default(),
            heartbeat_interval_ms: Self::default_heartbeat_ms(),
            readback_tolerance_c: Self::default_readback_tolerance_c(),
            min_write_interval_ms: 0,
            max_writes_per_point_per_day: Self::default_writes_per_day(),
        }
    }
}

/// Heating and cooling set points, °C: the wire contract's own message, the one a controller's
/// `ZoneCommand` carries.
pub use vavswarm_proto::v1::Setpoints;

/// A validated reading and when it was taken.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// The value, in the wire contract's units (°C, %RH, W, J, hours).
    pub value: f64,
    /// When it was read.
    pub at: Instant,
}

impl Reading {
    /// How old the reading is.
    pub fn age(&self) -> Duration {
        self.at.elapsed()
    }
}

/// Whether the device answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Link {
    /// It answered the last request.
    Online,
    /// It did not (or has not been reached yet).
    Offline,
}

/// Everything a gateway counts, for the records.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct GatewayCounters {
    /// Polls that reached the device.
    pub polls: u64,
    /// Polls skipped while waiting to reconnect.
    pub polls_waiting: u64,
    /// Readings accepted.
    pub readings_accepted: u64,
    /// Readings rejected, by reason.
    pub rejected: RejectCounts,
    /// Writes the device acknowledged.
    pub writes: u64,
    /// Writes skipped because the value had not changed.
    pub writes_unchanged: u64,
    /// Writes whose read-back showed the value in force.
    pub writes_verified: u64,
    /// Writes held in their slot but overridden by a higher priority.
    pub writes_overridden: u64,
    /// Writes whose read-back did not show them.
    pub verify_failures: u64,
    /// Writes the device answered with an error.
    pub write_errors: u64,
    /// Commands refused before any write: outside the safe band, or not a sane pair.
    pub refused_outside_band: u64,
    /// Commands refused because the point cannot hold them.
    pub refused_unencodable: u64,
    /// Commands that arrived while the device was offline (not written).
    pub commands_while_offline: u64,
    /// Command slots given back.
    pub relinquishes: u64,
    /// Hand-backs the device answered with an error.
    pub relinquish_errors: u64,
    /// Heartbeat writes.
    pub heartbeats: u64,
    /// Writes read back within `readback_tolerance_c` of the value, not exactly (a device
    /// that rounds): taken as written.
    #[serde(default)]
    pub writes_verified_within_tolerance: u64,
    /// Writes put off because the point was written less than `min_write_interval_ms` before.
    #[serde(default)]
    pub writes_deferred_interval: u64,
    /// Writes put off because the point had used its daily budget.
    #[serde(default)]
    pub writes_deferred_budget: u64,
    /// Times the device went from online to offline.
    pub went_offline: u64,
    /// Reconnection attempts.
    pub reconnect_attempts: u64,
    /// Times the device came (back) online.
    pub came_online: u64,
    /// Times the controller was reported lost.
    pub controller_lost: u64,
}

/// What a poll did.
#[derive(Debug, Clone, PartialEq)]
pub enum PollReport {
    /// The device answered: readings accepted and those rejected.
    Polled {
        /// Roles whose reading was accepted.
        accepted: Vec<Role>,
        /// Roles whose reading was rejected, and why.
        rejected: Vec<(Role, Rejection)>,
    },
    /// The device did not answer; the gateway is offline.
    Unreachable(DeviceError),
    /// Offline, waiting before the next reconnection attempt.
    Waiting {
        /// Time left.
        retry_in: Duration,
    },
}

/// A command that was not (completely) carried out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandError {
    /// The map has no point for the command.
    #[error("the point map has no {0} point to command")]
    NotMapped(Role),
    /// Outside the safe band or not a sane pair: nothing was written.
    #[error("refused {setpoints:?}: {why}; nothing was written")]
    Refused {
        /// The command.
        setpoints: Setpoints,
        /// Why.
        why: String,
    },
    /// The value does not fit the point: nothing was written for it.
    #[error("refused {value} for the {role} point: {why}")]
    Unencodable {
        /// The role.
        role: Role,
        /// The value, wire units.
        value: f64,
        /// Why.
        why: String,
    },
    /// The device is offline: nothing was written.
    #[error("the device is offline; the command was not written")]
    Offline,
    /// The device answered a write with an error.
    #[error("writing the {role} point failed: {error}")]
    Device {
        /// The role.
        role: Role,
        /// The device's answer.
        error: DeviceError,
    },
}

/// Command slots that could not be given back.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("could not relinquish {}: {}", .pending.iter().map(|r| r.name()).collect::<Vec<_>>().join(", "), .errors.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; "))]
pub struct RelinquishError {
    /// The roles still held.
    pub pending: Vec<Role>,
    /// What went wrong.
    pub errors: Vec<DeviceError>,
}

/// What a write did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WriteOutcome {
    /// The same value was already written: nothing sent.
    Unchanged,
    /// Written, and the device shows it in force.
    Verified,
    /// Written and held in its slot, but a higher priority is in force.
    Overridden,
    /// Written, but the read-back does not show it (it is written again next time).
    NotVerified,
    /// Not written yet: too soon after the point's last write, or over its daily budget
    /// (write it again later).
    Deferred,
}

/// The gateway of one device.
#[derive(Debug)]
pub struct Gateway<D> {
    device: D,
    map: PointMap,
    config: GatewayConfig,
    link: Link,
    /// When offline: the next attempt and the current wait.
    retry: Option<(Instant, Duration)>,
    ever_online: bool,
    latest: BTreeMap<Role, Reading>,
    /// The raw value last written per role, so an unchanged command is not sent again.
    last_written: BTreeMap<Role, RawValue>,
    /// Roles whose command slot we hold and must give back.
    held: BTreeSet<Role>,
    heartbeat: bool,
    /// When the heartbeat was last toggled.
    last_heartbeat: Option<Instant>,
    /// Each point's writes in the last 24 hours (for the budget and the interval).
    recent_writes: BTreeMap<Role, std::collections::VecDeque<Instant>>,
    /// Each point's writes since the gateway started, by point name.
    writes_by_point: BTreeMap<String, u64>,
    counters: GatewayCounters,
}

impl<D: FieldDevice> Gateway<D> {
    /// A gateway of `device` with the points of `map`. It is offline until its first poll.
    pub fn new(device: D, map: PointMap, config: GatewayConfig) -> Self {
        Gateway {
            device,
            map,
            config,
            link: Link::Offline,
            retry: None,
            ever_online: false,
            latest: BTreeMap::new(),
            last_written: BTreeMap::new(),
            held: BTreeSet::new(),
            heartbeat: false,
            last_heartbeat: None,
            recent_writes: BTreeMap::new(),
            writes_by_point: BTreeMap::new(),
            counters: GatewayCounters::default(),
        }
    }

    /// Each point's writes since the gateway started (the heartbeat's included, hand-backs
    /// not).
    pub fn writes_by_point(&self) -> &BTreeMap<String, u64> {
        &self.writes_by_point
    }

    /// Whether `role` may be written now: not sooner than `min_write_interval_ms` after its
    /// last write, and within its budget for the last 24 hours (counted when not).
    fn write_allowed(&mut self, role: Role) -> bool {
        const DAY: Duration = Duration::from_secs(86_400);
        let recent = self.recent_writes.entry(role).or_default();
        while recent.front().is_some_and(|t| t.elapsed() >= DAY) {
            recent.pop_front();
        }
        let interval = Duration::from_millis(self.config.min_write_interval_ms);
        if recent.back().is_some_and(|t| t.elapsed() < interval) {
            self.counters.writes_deferred_interval += 1;
            return false;
        }
        if recent.len() >= self.config.max_writes_per_point_per_day as usize {
            if self.counters.writes_deferred_budget == 0 {
                tracing::warn!(
                    point = ?role,
                    budget = self.config.max_writes_per_point_per_day,
                    "a point used its write budget for 24 hours: its commands wait"
                );
            }
            self.counters.writes_deferred_budget += 1;
            return false;
        }
        true
    }

    /// Notes a write of `point` that the device took: counted, and (a command point) kept
    /// for its interval and budget.
    fn wrote(&mut self, point: &Point) {
        if point.role != Role::Heartbeat {
            self.recent_writes
                .entry(point.role)
                .or_default()
                .push_back(Instant::now());
        }
        *self.writes_by_point.entry(point.name.clone()).or_default() += 1;
    }

    /// The point map.
    pub fn map(&self) -> &PointMap {
        &self.map
    }

    /// The configuration.
    pub fn config(&self) -> &GatewayConfig {
        &self.config
    }

    /// The device client.
    pub fn device_mut(&mut self) -> &mut D {
        &mut self.device
    }

    /// Whether the device answered the last request.
    pub fn link(&self) -> Link {
        self.link
    }

    /// Whether the device is online.
    pub fn is_online(&self) -> bool {
        self.link == Link::Online
    }

    /// The current wait between reconnection attempts, when offline after a failure.
    pub fn backoff(&self) -> Option<Duration> {
        self.retry.map(|(_, b)| b)
    }

    /// The counters.
    pub fn counters(&self) -> &GatewayCounters {
        &self.counters
    }

    /// The latest accepted reading of a role.
    pub fn reading(&self, role: Role) -> Option<Reading> {
        self.latest.get(&role).copied()
    }

    /// The latest accepted reading of a role, if not older than `max_age`.
    pub fn fresh(&self, role: Role, max_age: Duration) -> Option<f64> {
        self.reading(role)
            .filter(|r| r.age() <= max_age)
            .map(|r| r.value)
    }

    /// The roles whose command slot the gateway holds.
    pub fn held(&self) -> impl Iterator<Item = Role> + '_ {
        self.held.iter().copied()
    }

    fn went_unreachable(&mut self, error: &DeviceError) {
        let now = Instant::now();
        let initial = Duration::from_millis(self.config.backoff_initial_ms);
        let max = Duration::from_millis(self.config.backoff_max_ms);
        let wait = match self.retry {
            Some((_, b)) => (b * 2).min(max),
            None => initial,
        };
        // An unvalidated, absurd back-off must not overflow the clock.
        let at = now.checked_add(wait).unwrap_or(now);
        self.retry = Some((at, wait));
        if self.link == Link::Online {
            self.counters.went_offline += 1;
            tracing::warn!(%error, retry_in = ?wait, "field device offline");
        } else {
            tracing::debug!(%error, retry_in = ?wait, "field device still offline");
        }
        self.link = Link::Offline;
    }

    fn answered(&mut self) {
        if self.link == Link::Offline {
            self.counters.came_online += 1;
            if self.ever_online {
                tracing::info!("field device back online");
            }
            // The device may have restarted and lost what we wrote: write the next
            // command even if it is the same.
            self.last_written.clear();
        }
        self.link = Link::Online;
        self.retry = None;
        self.ever_online = true;
    }

    /// Outcome of a device call: an unreachable device turns the gateway offline.
    fn note<T>(&mut self, r: &Result<T, DeviceError>) {
        match r {
            Err(e) if e.is_unreachable() => self.went_unreachable(e),
            _ => self.answered(),
        }
    }

    /// Reads every point but the heartbeat, validates, keeps the accepted readings. While
    /// offline, it waits out the back-off first, then tries to reconnect.
    pub async fn poll(&mut self) -> PollReport {
        if self.link == Link::Offline {
            if let Some((at, _)) = self.retry {
                let now = Instant::now();
                if now < at {
                    self.counters.polls_waiting += 1;
                    return PollReport::Waiting { retry_in: at - now };
                }
                self.counters.reconnect_attempts += 1;
            }
            let connected = self.device.connect().await;
            if let Err(e) = connected {
                self.went_unreachable(&e);
                return PollReport::Unreachable(e);
            }
        }
        let points: Vec<Point> = self
            .map
            .points()
            .iter()
            .filter(|p| p.role != Role::Heartbeat)
            .cloned()
            .collect();
        let refs: Vec<&Point> = points.iter().collect();
        let results = self.device.read_all(&refs).await;
        self.note(&results);
        let results = match results {
            Err(e) => return PollReport::Unreachable(e),
            Ok(r) => r,
        };
        self.counters.polls += 1;
        let now = Instant::now();
        let mut accepted = Vec::new();
        let mut rejected = Vec::new();
        for (point, result) in points.iter().zip(results) {
            let decoded = match result {
                Ok(raw) => codec::decode(point, &raw),
                Err(e) => Err(Rejection::DeviceError(e.to_string())),
            };
            match decoded {
                Ok(value) => {
                    self.latest.insert(point.role, Reading { value, at: now });
                    self.counters.readings_accepted += 1;
                    accepted.push(point.role);
                }
                Err(why) => {
                    tracing::debug!(point = %point.name, role = %point.role, %why, "reading rejected");
                    self.counters.rejected.add(why.reason());
                    rejected.push((point.role, why));
                }
            }
        }
        PollReport::Polled { accepted, rejected }
    }

    /// Writes set points: refused whole, before any write, unless both lie inside the safe
    /// band (60–90 °F) with heating ≤ cooling, also after rounding to what the points hold;
    /// each is written only when it changed, then read back.
    pub async fn command(
        &mut self,
        setpoints: Setpoints,
    ) -> Result<[WriteOutcome; 2], CommandError> {
        let heat = self
            .map
            .get(Role::HeatingSetpoint)
            .cloned()
            .ok_or(CommandError::NotMapped(Role::HeatingSetpoint))?;
        let cool = self
            .map
            .get(Role::CoolingSetpoint)
            .cloned()
            .ok_or(CommandError::NotMapped(Role::CoolingSetpoint))?;
        let Setpoints {
            heating_c: h,
            cooling_c: c,
        } = setpoints;
        let refuse = |gw: &mut Self, why: String| {
            gw.counters.refused_outside_band += 1;
            tracing::warn!(?setpoints, %why, "command refused");
            CommandError::Refused { setpoints, why }
        };
        if !band::in_safe_band(h) || !band::in_safe_band(c) {
            let (lo, hi) = band::safe_band_c();
            return Err(refuse(
                self,
                format!("outside the safe band {lo:.2}–{hi:.2} °C (60–90 °F)"),
            ));
        }
        if h > c {
            return Err(refuse(
                self,
                "the heating set point lies above the cooling set point".into(),
            ));
        }
        let raw_h = self.encode_setpoint(&heat, h)?;
        let raw_c = self.encode_setpoint(&cool, c)?;
        if self.link == Link::Offline {
            self.counters.commands_while_offline += 1;
            return Err(CommandError::Offline);
        }
        // Raising the heating set point above the cooling one in force would pass through an
        // inverted pair: write cooling first then.
        let cooling_now = self.reading(Role::CoolingSetpoint).map(|r| r.value);
        let cooling_first = cooling_now.is_some_and(|now| h > now);
        let mut outcomes = [WriteOutcome::Unchanged; 2];
        let order: [(usize, &Point, RawValue); 2] = if cooling_first {
            [(1, &cool, raw_c), (0, &heat, raw_h)]
        } else {
            [(0, &heat, raw_h), (1, &cool, raw_c)]
        };
        for (slot, point, raw) in order {
            outcomes[slot] = self.write_point(point, raw).await?;
        }
        Ok(outcomes)
    }

    /// Encodes a set point and checks that what the point will hold (after rounding to its
    /// resolution) still lies inside the safe band.
    fn encode_setpoint(&mut self, point: &Point, value: f64) -> Result<RawValue, CommandError> {
        let raw = self.encode(point, value)?;
        match codec::decode(point, &raw) {
            Ok(held) if band::in_safe_band(held) => Ok(raw),
            Ok(held) => {
                self.counters.refused_outside_band += 1;
                Err(CommandError::Unencodable {
                    role: point.role,
                    value,
                    why: format!(
                        "the point holds it as {held} °C, outside the safe band at its resolution"
                    ),
                })
            }
            Err(why) => {
                self.counters.refused_unencodable += 1;
                Err(CommandError::Unencodable {
                    role: point.role,
                    value,
                    why: why.to_string(),
                })
            }
        }
    }

    fn encode(&mut self, point: &Point, value: f64) -> Result<RawValue, CommandError> {
        codec::encode(point, value).map_err(|e| {
            self.counters.refused_unencodable += 1;
            CommandError::Unencodable {
                role: point.role,
                value,
                why: e.to_string(),
            }
        })
    }

    /// Writes the occupied mode (true: occupied).
    pub async fn command_occupied(&mut self, occupied: bool) -> Result<WriteOutcome, CommandError> {
        let point = self
            .map
            .get(Role::OccupiedMode)
            .cloned()
            .ok_or(CommandError::NotMapped(Role::OccupiedMode))?;
        let raw = self.encode(&point, f64::from(u8::from(occupied)))?;
        if self.link == Link::Offline {
            self.counters.commands_while_offline += 1;
            return Err(CommandError::Offline);
        }
        self.write_point(&point, raw).await
    }

    async fn write_point(
        &mut self,
        point: &Point,
        raw: RawValue,
    ) -> Result<WriteOutcome, CommandError> {
        let role = point.role;
        if self.last_written.get(&role) == Some(&raw) {
            self.counters.writes_unchanged += 1;
            return Ok(WriteOutcome::Unchanged);
        }
        if !self.write_allowed(role) {
            return Ok(WriteOutcome::Deferred);
        }
        let written = self.device.write(point, &raw).await;
        self.note(&written);
        match written {
            Err(e) if e.is_unreachable() => return Err(CommandError::Offline),
            Err(error) => {
                self.counters.write_errors += 1;
                tracing::warn!(point = %point.name, %error, "write refused by the device");
                return Err(CommandError::Device { role, error });
            }
            Ok(()) => {}
        }
        self.wrote(point);
        self.counters.writes += 1;
        if role.is_handed_back() {
            self.held.insert(role);
        }
        self.last_written.insert(role, raw.clone());
        let outcome = self.verify(point, &raw).await;
        match outcome {
            WriteOutcome::Verified => self.counters.writes_verified += 1,
            WriteOutcome::Overridden => self.counters.writes_overridden += 1,
            WriteOutcome::NotVerified | WriteOutcome::Unchanged | WriteOutcome::Deferred => {
                self.counters.verify_failures += 1;
                self.last_written.remove(&role);
                tracing::warn!(point = %point.name, "write not seen on read-back");
            }
        }
        Ok(outcome)
    }

    async fn verify(&mut self, point: &Point, raw: &RawValue) -> WriteOutcome {
        let back = self.device.read(point).await;
        self.note(&back);
        if back.as_ref().is_ok_and(|b| b == raw) {
            return WriteOutcome::Verified;
        }
        // A device that rounds what it is given: the value it holds, within the tolerance.
        if matches!(point.role, Role::HeatingSetpoint | Role::CoolingSetpoint)
            && let Ok(b) = &back
            && let (Ok(held), Ok(sent)) = (codec::decode(point, b), codec::decode(point, raw))
            && (held - sent).abs() <= self.config.readback_tolerance_c
        {
            self.counters.writes_verified_within_tolerance += 1;
            return WriteOutcome::Verified;
        }
        if self.link == Link::Offline {
            return WriteOutcome::NotVerified;
        }
        let slot = self.device.read_command_slot(point).await;
        self.note(&slot);
        match slot {
            Ok(Some(v)) if &v == raw => WriteOutcome::Overridden,
            _ => WriteOutcome::NotVerified,
        }
    }

    /// Toggles the heartbeat point, if mapped; call it while the supervisor is alive.
    pub async fn heartbeat(&mut self) -> Result<(), CommandError> {
        let Some(point) = self.map.get(Role::Heartbeat).cloned() else {
            return Ok(());
        };
        if self.link == Link::Offline {
            return Err(CommandError::Offline);
        }
        let interval = Duration::from_millis(self.config.heartbeat_interval_ms);
        if self.last_heartbeat.is_some_and(|t| t.elapsed() < interval) {
            return Ok(());
        }
        let next = !self.heartbeat;
        let raw = self.encode(&point, f64::from(u8::from(next)))?;
        let written = self.device.write(&point, &raw).await;
        self.note(&written);
        match written {
            Err(e) if e.is_unreachable() => Err(CommandError::Offline),
            Err(error) => Err(CommandError::Device {
                role: Role::Heartbeat,
                error,
            }),
            Ok(()) => {
                self.heartbeat = next;
                self.last_heartbeat = Some(Instant::now());
                self.wrote(&point);
                self.counters.heartbeats += 1;
                if point.bacnet().is_some_and(|a| a.priority.is_some()) {
                    self.held.insert(Role::Heartbeat);
                }
                Ok(())
            }
        }
    }

    /// The controller fell silent: relinquish (the default) or follow the schedule's set
    /// points, as configured.
    pub async fn controller_lost(&mut self, schedule: Setpoints) -> Result<(), GatewayError> {
        self.counters.controller_lost += 1;
        match self.config.on_controller_lost {
            ControllerLost::Relinquish => {
                if self.held.is_empty() {
                    return Ok(());
                }
                self.relinquish_all()
                    .await
                    .map_err(GatewayError::Relinquish)
            }
            ControllerLost::FollowSchedule => self
                .command(schedule)
                .await
                .map(|_| ())
                .map_err(GatewayError::Command),
        }
    }

    /// Gives back every command slot the gateway wrote (BACnet: NULL at its priority;
    /// Modbus: the point's release value or default). Tried even while offline: the device
    /// may be back. Slots that could not be given back stay held (call again).
    pub async fn relinquish_all(&mut self) -> Result<(), RelinquishError> {
        let roles: Vec<Role> = self.held.iter().copied().collect();
        let mut errors = Vec::new();
        for role in roles {
            let Some(point) = self.map.get(role).cloned() else {
                self.held.remove(&role);
                continue;
            };
            let r = self.device.relinquish(&point).await;
            self.note(&r);
            match r {
                Ok(()) => {
                    self.held.remove(&role);
                    self.last_written.remove(&role);
                    self.counters.relinquishes += 1;
                }
                Err(e) => {
                    let unreachable = e.is_unreachable();
                    if !unreachable {
                        self.counters.relinquish_errors += 1;
                    }
                    tracing::warn!(point = %point.name, error = %e, "could not relinquish");
                    errors.push(e);
                    if unreachable {
                        break;
                    }
                }
            }
        }
        if self.held.is_empty() {
            Ok(())
        } else {
            Err(RelinquishError {
                pending: self.held.iter().copied().collect(),
                errors,
            })
        }
    }

    /// Gives back every command slot of the map, whether or not this gateway wrote it: what
    /// a supervisor does for a zone whose node ended without handing its device back (killed
    /// outright), and what `vavswarm relinquish` does after a crash of the whole machine.
    pub async fn relinquish_every_command(&mut self) -> Result<(), RelinquishError> {
        let commands: Vec<Role> = self
            .map
            .points()
            .iter()
            .filter(|p| {
                p.role.is_handed_back()
                    // A heartbeat has a slot to give back only at a BACnet priority.
                    || p.role == Role::Heartbeat && p.bacnet().is_some_and(|a| a.priority.is_some())
            })
            .map(|p| p.role)
            .collect();
        self.held.extend(commands);
        self.relinquish_all().await
    }

    /// Whether the map is a zone's (else the site's).
    pub fn kind(&self) -> DeviceKind {
        self.map.kind()
    }
}

/// A gateway operation that failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GatewayError {
    /// A command failed.
    #[error(transparent)]
    Command(#[from] CommandError),
    /// A hand-back failed.
    #[error(transparent)]
    Relinquish(#[from] RelinquishError),
}

#[cfg(test)]
mod tests;
