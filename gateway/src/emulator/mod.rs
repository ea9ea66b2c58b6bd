//! Emulated field devices: a zone's VAV controller and the site's device, each a shared state
//! served as a BACnet/IP device ([`BacnetServer`]) and/or a Modbus TCP server
//! ([`ModbusServer`]) on the address it is given.
//!
//! The emulator (or a test) sets the readings after each EnergyPlus step
//! ([`EmulatedZone::set_readings`]), the building schedule as the set points' relinquish
//! defaults ([`EmulatedZone::set_schedule`]), and reads the set points in force before the
//! next step ([`EmulatedZone::effective_setpoints`]). [`EmulatedZone::inject`] makes a point
//! misbehave; stopping a server and starting it again makes the device disappear and return.
//!
//! The register layout and object list are in `docs/gateways.md`; [`zone_bacnet_points`],
//! [`zone_modbus_points`], [`site_bacnet_points`] and [`site_modbus_points`] are the point
//! maps a gateway uses to talk to them.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

use crate::points::{
    BacnetPoint, DataType, Flag, ModbusPoint, ObjectType, RawInt, RegisterKind, Role, Units,
    WordOrder,
};

mod bacnet;
mod modbus;

pub use bacnet::BacnetServer;
pub use modbus::ModbusServer;

/// What an injected fault makes a point do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PointFault {
    /// Show this number, in the point's own units, encoded the way the device encodes
    /// values (NaN, 1e9, 72 on a °C point...).
    Value(f64),
    /// Show "no value": the register's sentinel (0x8000, 0xFFFF, NaN in float registers) or
    /// BACnet NULL.
    NoValue,
    /// Answer every request for the point with an error (Modbus exception 4, server device
    /// failure; BACnet error device/operational-problem).
    ErrorReply,
}

/// A commandable value: 16 priority slots over a relinquish default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Commandable {
    /// Slot 1 (highest priority) to 16; `None` is NULL.
    pub slots: [Option<f64>; 16],
    /// The value when every slot is NULL.
    pub relinquish_default: f64,
}

impl Commandable {
    /// All slots NULL over `relinquish_default`.
    pub fn new(relinquish_default: f64) -> Self {
        Commandable {
            slots: [None; 16],
            relinquish_default,
        }
    }

    /// The value of the highest-priority non-NULL slot, else the relinquish default.
    pub fn effective(&self) -> f64 {
        self.slots
            .iter()
            .flatten()
            .next()
            .copied()
            .unwrap_or(self.relinquish_default)
    }

    /// The active priority (1–16), if any slot is set.
    pub fn active_priority(&self) -> Option<u8> {
        self.slots
            .iter()
            .position(Option::is_some)
            .and_then(|i| u8::try_from(i + 1).ok())
    }

    /// Sets (or with `None` relinquishes) a slot, 1–16; other priorities are ignored.
    pub fn command(&mut self, priority: u8, value: Option<f64>) {
        if let Some(slot) = usize::from(priority)
            .checked_sub(1)
            .and_then(|i| self.slots.get_mut(i))
        {
            *slot = value;
        }
    }
}

/// The heartbeat as the device saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Heartbeat {
    /// The point's value.
    pub value: bool,
    /// Times it changed.
    pub changes: u64,
    /// When it last changed.
    pub last_change: Option<Instant>,
}

/// What a point serves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Served {
    /// A value in wire units.
    Value(f64),
    /// A fault value, already in the point's units.
    Raw(f64),
    /// No value.
    NoValue,
    /// An error reply.
    Error,
}

/// A write the device turned down.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Refusal {
    /// The point cannot be written.
    ReadOnly,
    /// The value is outside what the device accepts.
    OutOfRange,
    /// The device is failing.
    Failing,
}

#[derive(Debug, Default)]
pub(crate) struct State {
    readings: BTreeMap<Role, f64>,
    commandable: BTreeMap<Role, Commandable>,
    heartbeat: Option<Heartbeat>,
    faults: BTreeMap<Role, PointFault>,
    silent: bool,
    requests: u64,
    writes: BTreeMap<Role, u64>,
}

impl State {
    pub(crate) fn silent(&self) -> bool {
        self.silent
    }

    pub(crate) fn count_request(&mut self) {
        self.requests = self.requests.saturating_add(1);
    }

    pub(crate) fn serve(&self, role: Role) -> Served {
        match self.faults.get(&role) {
            Some(PointFault::Value(v)) => return Served::Raw(*v),
            Some(PointFault::NoValue) => return Served::NoValue,
            Some(PointFault::ErrorReply) => return Served::Error,
            None => {}
        }
        if let Some(c) = self.commandable.get(&role) {
            return Served::Value(c.effective());
        }
        if let Some(h) = &self.heartbeat
            && role == Role::Heartbeat
        {
            return Served::Value(f64::from(u8::from(h.value)));
        }
        match self.readings.get(&role) {
            Some(v) => Served::Value(*v),
            None => Served::NoValue,
        }
    }

    pub(crate) fn commandable(&self, role: Role) -> Option<&Commandable> {
        self.commandable.get(&role)
    }

    /// A network write of a role (wire units; `None` relinquishes) at a priority.
    pub(crate) fn write(
        &mut self,
        role: Role,
        priority: u8,
        value: Option<f64>,
    ) -> Result<(), Refusal> {
        if self.faults.get(&role) == Some(&PointFault::ErrorReply) {
            return Err(Refusal::Failing);
        }
        if let Some(c) = self.commandable.get_mut(&role) {
            if let Some(v) = value {
                let (lo, hi) = role.valid_range();
                if !(lo..=hi).contains(&v) {
                    return Err(Refusal::OutOfRange);
                }
            }
            c.command(priority, value);
        } else if role == Role::Heartbeat
            && let Some(h) = self.heartbeat.as_mut()
        {
            // A relinquish of a non-commandable point changes nothing.
            if let Some(v) = value {
                let next = v != 0.0;
                if next != h.value {
                    h.value = next;
                    h.changes += 1;
                    h.last_change = Some(Instant::now());
                }
            }
        } else {
            return Err(Refusal::ReadOnly);
        }
        *self.writes.entry(role).or_default() += 1;
        Ok(())
    }
}

/// A device's shared state, which its servers read and write.
#[derive(Debug, Clone, Default)]
pub struct Emulated {
    state: Arc<Mutex<State>>,
}

impl Emulated {
    pub(crate) fn lock(&self) -> MutexGuard<'_, State> {
        // A panic elsewhere while holding the lock leaves plain numbers behind; keep serving.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Makes a point misbehave until [`Emulated::clear`].
    pub fn inject(&self, role: Role, fault: PointFault) {
        self.lock().faults.insert(role, fault);
    }

    /// Ends a point's fault.
    pub fn clear(&self, role: Role) {
        self.lock().faults.remove(&role);
    }

    /// Ends every fault.
    pub fn clear_all(&self) {
        let mut s = self.lock();
        s.faults.clear();
        s.silent = false;
    }

    /// Modbus requests go unanswered while set (the client times out). A BACnet device
    /// stops answering when its server is stopped.
    pub fn set_silent(&self, silent: bool) {
        self.lock().silent = silent;
    }

    /// Requests served so far, both protocols.
    pub fn requests(&self) -> u64 {
        self.lock().requests
    }

    /// Network writes the device accepted for a role.
    pub fn writes(&self, role: Role) -> u64 {
        self.lock().writes.get(&role).copied().unwrap_or(0)
    }

    /// The reading a role shows (before any injected fault).
    pub fn reading(&self, role: Role) -> Option<f64> {
        self.lock().readings.get(&role).copied()
    }

    /// The priority array of a commandable role.
    pub fn priority_array(&self, role: Role) -> Option<[Option<f64>; 16]> {
        self.lock().commandable.get(&role).map(|c| c.slots)
    }

    fn set_reading(&self, role: Role, value: f64) {
        self.lock().readings.insert(role, value);
    }
}

/// Initial conditions of an emulated zone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZoneInit {
    /// Zone temperature, °C.
    pub temperature_c: f64,
    /// Zone humidity, %RH.
    pub rh_pct: f64,
    /// HVAC power, W.
    pub power_w: f64,
    /// The schedule's heating set point (relinquish default), °C.
    pub heating_c: f64,
    /// The schedule's cooling set point (relinquish default), °C.
    pub cooling_c: f64,
}

impl Default for ZoneInit {
    fn default() -> Self {
        ZoneInit {
            temperature_c: 22.0,
            rh_pct: 45.0,
            power_w: 0.0,
            heating_c: crate::band::f_to_c(65.0),
            cooling_c: crate::band::f_to_c(80.0),
        }
    }
}

/// An emulated zone controller: temperature, humidity and power (read-only), heating and
/// cooling set points (commandable), a heartbeat (writable).
#[derive(Debug, Clone)]
pub struct EmulatedZone {
    device: Emulated,
}

impl EmulatedZone {
    /// A zone in the given state.
    pub fn new(init: ZoneInit) -> Self {
        let device = Emulated::default();
        {
            let mut s = device.lock();
            s.readings.insert(Role::ZoneTemperature, init.temperature_c);
            s.readings.insert(Role::ZoneHumidity, init.rh_pct);
            s.readings.insert(Role::Power, init.power_w);
            s.commandable
                .insert(Role::HeatingSetpoint, Commandable::new(init.heating_c));
            s.commandable
                .insert(Role::CoolingSetpoint, Commandable::new(init.cooling_c));
            s.heartbeat = Some(Heartbeat {
                value: false,
                changes: 0,
                last_change: None,
            });
        }
        EmulatedZone { device }
    }

    /// The shared state, for the servers and fault injection.
    pub fn device(&self) -> &Emulated {
        &self.device
    }

    /// The readings after an EnergyPlus step.
    pub fn set_readings(&self, temperature_c: f64, rh_pct: f64, power_w: f64) {
        let mut s = self.device.lock();
        s.readings.insert(Role::ZoneTemperature, temperature_c);
        s.readings.insert(Role::ZoneHumidity, rh_pct);
        s.readings.insert(Role::Power, power_w);
    }

    /// The building schedule's set points: the relinquish defaults.
    pub fn set_schedule(&self, heating_c: f64, cooling_c: f64) {
        let mut s = self.device.lock();
        if let Some(c) = s.commandable.get_mut(&Role::HeatingSetpoint) {
            c.relinquish_default = heating_c;
        }
        if let Some(c) = s.commandable.get_mut(&Role::CoolingSetpoint) {
            c.relinquish_default = cooling_c;
        }
    }

    /// The set points in force (heating, cooling), °C.
    pub fn effective_setpoints(&self) -> (f64, f64) {
        let s = self.device.lock();
        let get = |r| {
            s.commandable
                .get(&r)
                .map(Commandable::effective)
                .unwrap_or(f64::NAN)
        };
        (get(Role::HeatingSetpoint), get(Role::CoolingSetpoint))
    }

    /// A set point's priority array and relinquish default.
    pub fn commandable(&self, role: Role) -> Option<Commandable> {
        self.device.lock().commandable(role).copied()
    }

    /// The heartbeat as the device saw it.
    pub fn heartbeat(&self) -> Heartbeat {
        self.device.lock().heartbeat.unwrap_or(Heartbeat {
            value: false,
            changes: 0,
            last_change: None,
        })
    }

    /// See [`Emulated::inject`].
    pub fn inject(&self, role: Role, fault: PointFault) {
        self.device.inject(role, fault);
    }
}

/// Initial conditions of an emulated site device.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SiteInit {
    /// Outdoor dry-bulb, °C.
    pub outdoor_c: f64,
    /// Outdoor humidity, %RH.
    pub outdoor_rh_pct: f64,
    /// Cumulative HVAC energy, J.
    pub energy_j: f64,
    /// The simulated clock, hours since 1 January 00:00.
    pub sim_hours: f64,
}

/// An emulated site device: outdoor conditions, the HVAC energy meter and the simulated
/// clock, all read-only.
#[derive(Debug, Clone)]
pub struct EmulatedSite {
    device: Emulated,
}

impl EmulatedSite {
    /// A site device in the given state.
    pub fn new(init: SiteInit) -> Self {
        let site = EmulatedSite {
            device: Emulated::default(),
        };
        site.set(init);
        site
    }

    /// The shared state, for the servers and fault injection.
    pub fn device(&self) -> &Emulated {
        &self.device
    }

    /// The readings after an EnergyPlus step.
    pub fn set(&self, now: SiteInit) {
        self.device
            .set_reading(Role::OutdoorTemperature, now.outdoor_c);
        self.device
            .set_reading(Role::OutdoorHumidity, now.outdoor_rh_pct);
        self.device.set_reading(Role::EnergyMeter, now.energy_j);
        self.device.set_reading(Role::Clock, now.sim_hours);
    }

    /// See [`Emulated::inject`].
    pub fn inject(&self, role: Role, fault: PointFault) {
        self.device.inject(role, fault);
    }
}

fn bacnet_point(
    name: &str,
    role: Role,
    object_type: ObjectType,
    instance: u32,
    units: Units,
    priority: Option<u8>,
) -> BacnetPoint {
    BacnetPoint {
        name: name.into(),
        reference: None,
        role,
        object_type,
        instance,
        property: None,
        priority,
        writable: Some(Flag(role.is_command())),
        units: Some(units),
        unit_details: None,
        default: None,
        notes: None,
    }
}

/// The emulated zone's BACnet objects as a gateway's point map, set points written at
/// `priority`.
pub fn zone_bacnet_points(priority: u8) -> Vec<BacnetPoint> {
    vec![
        bacnet_point(
            "zone-temperature",
            Role::ZoneTemperature,
            ObjectType::AnalogInput,
            1,
            Units::DegreesCelsius,
            None,
        ),
        bacnet_point(
            "zone-humidity",
            Role::ZoneHumidity,
            ObjectType::AnalogInput,
            2,
            Units::PercentRelativeHumidity,
            None,
        ),
        bacnet_point(
            "hvac-power",
            Role::Power,
            ObjectType::AnalogInput,
            3,
            Units::Watts,
            None,
        ),
        bacnet_point(
            "heating-setpoint",
            Role::HeatingSetpoint,
            ObjectType::AnalogValue,
            1,
            Units::DegreesCelsius,
            Some(priority),
        ),
        bacnet_point(
            "cooling-setpoint",
            Role::CoolingSetpoint,
            ObjectType::AnalogValue,
            2,
            Units::DegreesCelsius,
            Some(priority),
        ),
        bacnet_point(
            "heartbeat",
            Role::Heartbeat,
            ObjectType::BinaryValue,
            1,
            Units::NoUnits,
            None,
        ),
    ]
}

/// The emulated site device's BACnet objects as a gateway's point map.
pub fn site_bacnet_points() -> Vec<BacnetPoint> {
    vec![
        bacnet_point(
            "outdoor-temperature",
            Role::OutdoorTemperature,
            ObjectType::AnalogInput,
            1,
            Units::DegreesCelsius,
            None,
        ),
        bacnet_point(
            "outdoor-humidity",
            Role::OutdoorHumidity,
            ObjectType::AnalogInput,
            2,
            Units::PercentRelativeHumidity,
            None,
        ),
        bacnet_point(
            "hvac-energy",
            Role::EnergyMeter,
            ObjectType::LargeAnalogValue,
            1,
            Units::Joules,
            None,
        ),
        bacnet_point(
            "clock",
            Role::Clock,
            ObjectType::LargeAnalogValue,
            2,
            Units::Hours,
            None,
        ),
    ]
}

#[allow(clippy::too_many_arguments)]
fn modbus_point(
    name: &str,
    role: Role,
    register: RegisterKind,
    address: u16,
    data_type: DataType,
    scale: f64,
    units: Units,
    release_raw: Option<i128>,
) -> ModbusPoint {
    ModbusPoint {
        name: name.into(),
        reference: None,
        role,
        register,
        address,
        data_type: Some(data_type),
        word_order: (data_type.words() > 1).then_some(WordOrder::Abcd),
        scale: (scale != 1.0).then_some(scale),
        offset: None,
        units: Some(units),
        writable: Some(Flag(role.is_command())),
        default: None,
        release_raw: release_raw.map(RawInt),
        sentinels: None,
        notes: None,
    }
}

/// The raw value that releases an emulated zone's 16-bit set-point register (the i16
/// "no value", 0x8000).
pub const RELEASE_RAW: i128 = -0x8000;

/// The raw value that releases an emulated zone's float set-point registers (a quiet NaN;
/// any NaN releases them).
pub const RELEASE_NAN: i128 = 0x7FC0_0000;

/// Every register of the emulated zone's Modbus layout (both the scaled 16-bit and the float
/// copies), as points. [`zone_modbus_points`] is the map a gateway uses.
pub fn zone_modbus_layout() -> Vec<ModbusPoint> {
    use DataType::*;
    use RegisterKind::*;
    use Role::*;
    use Units::*;
    vec![
        modbus_point(
            "zone-temperature",
            ZoneTemperature,
            Input,
            0,
            I16,
            0.01,
            DegreesCelsius,
            None,
        ),
        modbus_point(
            "zone-humidity",
            ZoneHumidity,
            Input,
            1,
            U16,
            0.01,
            PercentRelativeHumidity,
            None,
        ),
        modbus_point("hvac-power", Power, Input, 2, U32, 1.0, Watts, None),
        modbus_point(
            "zone-temperature-f32",
            ZoneTemperature,
            Input,
            100,
            F32,
            1.0,
            DegreesCelsius,
            None,
        ),
        modbus_point(
            "zone-humidity-f32",
            ZoneHumidity,
            Input,
            102,
            F32,
            1.0,
            PercentRelativeHumidity,
            None,
        ),
        modbus_point("hvac-power-f32", Power, Input, 104, F32, 1.0, Watts, None),
        modbus_point(
            "heating-setpoint",
            HeatingSetpoint,
            Holding,
            0,
            I16,
            0.01,
            DegreesCelsius,
            Some(RELEASE_RAW),
        ),
        modbus_point(
            "cooling-setpoint",
            CoolingSetpoint,
            Holding,
            1,
            I16,
            0.01,
            DegreesCelsius,
            Some(RELEASE_RAW),
        ),
        modbus_point(
            "heating-setpoint-f32",
            HeatingSetpoint,
            Holding,
            100,
            F32,
            1.0,
            DegreesCelsius,
            Some(RELEASE_NAN),
        ),
        modbus_point(
            "cooling-setpoint-f32",
            CoolingSetpoint,
            Holding,
            102,
            F32,
            1.0,
            DegreesCelsius,
            Some(RELEASE_NAN),
        ),
        modbus_point("heartbeat", Heartbeat, Coil, 0, Bool, 1.0, NoUnits, None),
    ]
}

/// The emulated zone's Modbus registers as a gateway's point map: float readings, the
/// scaled 16-bit set points (released with 0x8000), the heartbeat coil.
pub fn zone_modbus_points() -> Vec<ModbusPoint> {
    let keep = [
        "zone-temperature-f32",
        "zone-humidity-f32",
        "hvac-power-f32",
        "heating-setpoint",
        "cooling-setpoint",
        "heartbeat",
    ];
    zone_modbus_layout()
        .into_iter()
        .filter(|p| keep.contains(&p.name.as_str()))
        .collect()
}

/// The emulated site device's Modbus layout, which is also a gateway's point map.
pub fn site_modbus_points() -> Vec<ModbusPoint> {
    use DataType::*;
    use RegisterKind::*;
    use Role::*;
    use Units::*;
    vec![
        modbus_point(
            "outdoor-temperature",
            OutdoorTemperature,
            Input,
            0,
            F32,
            1.0,
            DegreesCelsius,
            None,
        ),
        modbus_point(
            "outdoor-humidity",
            OutdoorHumidity,
            Input,
            2,
            F32,
            1.0,
            PercentRelativeHumidity,
            None,
        ),
        modbus_point("hvac-energy", EnergyMeter, Input, 4, F64, 1.0, Joules, None),
        modbus_point("clock", Clock, Input, 8, F64, 1.0, Hours, None),
    ]
}

#[cfg(test)]
mod tests;
