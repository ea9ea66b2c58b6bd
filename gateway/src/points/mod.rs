//! Point maps: which point of a field device plays which role, and how to address and read it.
//!
//! A map is written either inline in a swarm file (TOML, the snake_case keys) or as a
//! registry CSV in the manner of VOLTTRON's (the column headers, VOLTTRON's own where they mean
//! the same thing). Both deserialize into [`BacnetPoint`] / [`ModbusPoint`]; [`PointMap::bacnet`]
//! and [`PointMap::modbus`] validate them into a [`PointMap`], or list every problem with the
//! point, the field and (for a CSV) the line.

use std::fmt;
use std::io::Read;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::band;

mod check;
mod registry;
mod spec;

pub use check::{At, PointMapError, Problem};
use check::{Checker, Origin, check_bacnet, check_modbus, finish};
pub(crate) use check::{bacnet_point_unchecked, modbus_point_unchecked};
use registry::read_csv;
pub use spec::{
    BacnetPoint, DataType, Flag, ModbusPoint, ObjectType, PropertyId, RawInt, RegisterKind,
    Sentinels, WordOrder,
};

/// What a point means to the gateway.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// The zone's air temperature (read).
    ZoneTemperature,
    /// The zone's relative humidity (read).
    ZoneHumidity,
    /// The heating set point (written by the gateway, read back).
    #[serde(alias = "heating_set_point")]
    HeatingSetpoint,
    /// The cooling set point (written by the gateway, read back).
    #[serde(alias = "cooling_set_point")]
    CoolingSetpoint,
    /// An occupied/unoccupied command (written; 1 occupied, 0 unoccupied), for controllers
    /// that take a mode instead of set points.
    OccupiedMode,
    /// A status or alarm word of the controller (read, passed on as a number).
    Status,
    /// A point the gateway toggles while its supervisor is alive (written).
    Heartbeat,
    /// The zone's HVAC electric power (read).
    Power,
    /// Site: outdoor dry-bulb temperature (read).
    OutdoorTemperature,
    /// Site: outdoor relative humidity (read).
    OutdoorHumidity,
    /// Site: a cumulative HVAC energy meter (read).
    EnergyMeter,
    /// Site: the (simulated) clock, hours since 1 January 00:00 (read).
    Clock,
}

/// The physical quantity a role carries, which fixes the units its point may declare.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// °C on the wire.
    Temperature,
    /// %RH on the wire.
    Humidity,
    /// W on the wire.
    Power,
    /// J on the wire.
    Energy,
    /// Hours on the wire.
    Time,
    /// A number without units (modes, status words, heartbeats).
    Dimensionless,
}

/// Whether a device is a zone's controller or the site's (outdoor conditions, meter, clock).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeviceKind {
    /// A zone's VAV controller.
    Zone,
    /// The site's device: weather, energy meter, clock.
    Site,
}

impl Role {
    /// Every role, in a fixed order.
    pub const ALL: [Role; 12] = [
        Role::ZoneTemperature,
        Role::ZoneHumidity,
        Role::HeatingSetpoint,
        Role::CoolingSetpoint,
        Role::OccupiedMode,
        Role::Status,
        Role::Heartbeat,
        Role::Power,
        Role::OutdoorTemperature,
        Role::OutdoorHumidity,
        Role::EnergyMeter,
        Role::Clock,
    ];

    /// The role's name as the point maps spell it.
    pub fn name(self) -> &'static str {
        match self {
            Role::ZoneTemperature => "zone_temperature",
            Role::ZoneHumidity => "zone_humidity",
            Role::HeatingSetpoint => "heating_setpoint",
            Role::CoolingSetpoint => "cooling_setpoint",
            Role::OccupiedMode => "occupied_mode",
            Role::Status => "status",
            Role::Heartbeat => "heartbeat",
            Role::Power => "power",
            Role::OutdoorTemperature => "outdoor_temperature",
            Role::OutdoorHumidity => "outdoor_humidity",
            Role::EnergyMeter => "energy_meter",
            Role::Clock => "clock",
        }
    }

    /// The quantity the role carries.
    pub fn quantity(self) -> Quantity {
        match self {
            Role::ZoneTemperature
            | Role::HeatingSetpoint
            | Role::CoolingSetpoint
            | Role::OutdoorTemperature => Quantity::Temperature,
            Role::ZoneHumidity | Role::OutdoorHumidity => Quantity::Humidity,
            Role::Power => Quantity::Power,
            Role::EnergyMeter => Quantity::Energy,
            Role::Clock => Quantity::Time,
            Role::OccupiedMode | Role::Status | Role::Heartbeat => Quantity::Dimensionless,
        }
    }

    /// Whether the gateway writes this role (else it only reads it).
    pub fn is_command(self) -> bool {
        matches!(
            self,
            Role::HeatingSetpoint | Role::CoolingSetpoint | Role::OccupiedMode | Role::Heartbeat
        )
    }

    /// Whether a write of this role takes a command slot the gateway must give back
    /// (set points and the occupied mode; a heartbeat is the supervisor's own point).
    pub fn is_handed_back(self) -> bool {
        matches!(
            self,
            Role::HeatingSetpoint | Role::CoolingSetpoint | Role::OccupiedMode
        )
    }

    /// Which kind of device carries this role.
    pub fn device_kind(self) -> DeviceKind {
        match self {
            Role::OutdoorTemperature | Role::OutdoorHumidity | Role::EnergyMeter | Role::Clock => {
                DeviceKind::Site
            }
            _ => DeviceKind::Zone,
        }
    }

    /// The plausible range of a reading in the wire contract's units (°C, %RH, W, J, hours);
    /// anything outside is rejected. The zone's own temperatures are held to 0–50 °C, which
    /// also catches a °F reading on a point declared °C (60–90 °F reads as 60–90).
    pub fn valid_range(self) -> (f64, f64) {
        match self {
            Role::ZoneTemperature | Role::HeatingSetpoint | Role::CoolingSetpoint => (0.0, 50.0),
            Role::OutdoorTemperature => (-60.0, 60.0),
            Role::ZoneHumidity | Role::OutdoorHumidity => (0.0, 100.0),
            Role::Power => (0.0, 1.0e7),
            Role::EnergyMeter => (0.0, 1.0e16),
            // Hours since 1 January of the run's first year: a run of many years stays inside.
            Role::Clock => (0.0, 1.0e6),
            Role::OccupiedMode | Role::Status | Role::Heartbeat => (-1.0e9, 1.0e9),
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Engineering units a point may declare. Readings are converted to the wire contract's
/// units: °C, %RH, W, J, hours.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Units {
    /// °C.
    #[serde(alias = "°C", alias = "degC", alias = "C", alias = "celsius")]
    #[serde(alias = "degreesCelsius")]
    DegreesCelsius,
    /// °F.
    #[serde(alias = "°F", alias = "degF", alias = "F", alias = "fahrenheit")]
    #[serde(alias = "degreesFahrenheit")]
    DegreesFahrenheit,
    /// K.
    #[serde(alias = "K", alias = "degreesKelvin", alias = "kelvin")]
    Kelvin,
    /// %RH.
    #[serde(alias = "%RH", alias = "%", alias = "percent", alias = "percent_rh")]
    #[serde(alias = "percentRelativeHumidity")]
    PercentRelativeHumidity,
    /// Relative humidity as a fraction, 0–1.
    #[serde(alias = "fraction")]
    Ratio,
    /// W.
    #[serde(alias = "W", alias = "watts")]
    Watts,
    /// kW.
    #[serde(alias = "kW", alias = "kilowatts")]
    Kilowatts,
    /// Wh.
    #[serde(alias = "Wh", alias = "wattHours")]
    WattHours,
    /// kWh.
    #[serde(alias = "kWh", alias = "kilowattHours")]
    KilowattHours,
    /// J.
    #[serde(alias = "J")]
    Joules,
    /// kJ.
    #[serde(alias = "kJ", alias = "kilojoules")]
    Kilojoules,
    /// MJ.
    #[serde(alias = "MJ", alias = "megajoules")]
    Megajoules,
    /// Hours.
    #[serde(alias = "h", alias = "hours")]
    Hours,
    /// A number without units.
    #[serde(alias = "none", alias = "noUnits", alias = "-")]
    NoUnits,
}

impl Units {
    /// Every unit, in a fixed order.
    pub const ALL: [Units; 14] = [
        Units::DegreesCelsius,
        Units::DegreesFahrenheit,
        Units::Kelvin,
        Units::PercentRelativeHumidity,
        Units::Ratio,
        Units::Watts,
        Units::Kilowatts,
        Units::WattHours,
        Units::KilowattHours,
        Units::Joules,
        Units::Kilojoules,
        Units::Megajoules,
        Units::Hours,
        Units::NoUnits,
    ];

    /// The quantity these units measure.
    pub fn quantity(self) -> Quantity {
        match self {
            Units::DegreesCelsius | Units::DegreesFahrenheit | Units::Kelvin => {
                Quantity::Temperature
            }
            Units::PercentRelativeHumidity | Units::Ratio => Quantity::Humidity,
            Units::Watts | Units::Kilowatts => Quantity::Power,
            Units::WattHours
            | Units::KilowattHours
            | Units::Joules
            | Units::Kilojoules
            | Units::Megajoules => Quantity::Energy,
            Units::Hours => Quantity::Time,
            Units::NoUnits => Quantity::Dimensionless,
        }
    }

    /// The short symbol, for messages and docs.
    pub fn symbol(self) -> &'static str {
        match self {
            Units::DegreesCelsius => "°C",
            Units::DegreesFahrenheit => "°F",
            Units::Kelvin => "K",
            Units::PercentRelativeHumidity => "%RH",
            Units::Ratio => "fraction",
            Units::Watts => "W",
            Units::Kilowatts => "kW",
            Units::WattHours => "Wh",
            Units::KilowattHours => "kWh",
            Units::Joules => "J",
            Units::Kilojoules => "kJ",
            Units::Megajoules => "MJ",
            Units::Hours => "h",
            Units::NoUnits => "no units",
        }
    }

    /// A value in these units → the wire contract's units for its quantity.
    pub fn to_wire(self, v: f64) -> f64 {
        match self {
            Units::DegreesCelsius
            | Units::PercentRelativeHumidity
            | Units::Watts
            | Units::Joules
            | Units::Hours
            | Units::NoUnits => v,
            Units::DegreesFahrenheit => band::f_to_c(v),
            Units::Kelvin => v - 273.15,
            Units::Ratio => v * 100.0,
            Units::Kilowatts | Units::Kilojoules => v * 1.0e3,
            Units::WattHours => v * 3600.0,
            Units::KilowattHours => v * 3.6e6,
            Units::Megajoules => v * 1.0e6,
        }
    }

    /// A value in the wire contract's units → these units (the inverse of [`Units::to_wire`]).
    pub fn from_wire(self, v: f64) -> f64 {
        match self {
            Units::DegreesCelsius
            | Units::PercentRelativeHumidity
            | Units::Watts
            | Units::Joules
            | Units::Hours
            | Units::NoUnits => v,
            Units::DegreesFahrenheit => band::c_to_f(v),
            Units::Kelvin => v + 273.15,
            Units::Ratio => v / 100.0,
            Units::Kilowatts | Units::Kilojoules => v / 1.0e3,
            Units::WattHours => v / 3600.0,
            Units::KilowattHours => v / 3.6e6,
            Units::Megajoules => v / 1.0e6,
        }
    }

    /// The units the wire contract uses for a quantity.
    pub fn wire(quantity: Quantity) -> Units {
        match quantity {
            Quantity::Temperature => Units::DegreesCelsius,
            Quantity::Humidity => Units::PercentRelativeHumidity,
            Quantity::Power => Units::Watts,
            Quantity::Energy => Units::Joules,
            Quantity::Time => Units::Hours,
            Quantity::Dimensionless => Units::NoUnits,
        }
    }
}

impl fmt::Display for Units {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.symbol())
    }
}

// ---------------------------------------------------------------------------------------------
// Validated maps
// ---------------------------------------------------------------------------------------------

/// How to reach a validated BACnet point.
#[derive(Debug, Clone, PartialEq)]
pub struct BacnetAddress {
    /// The object's type.
    pub object_type: ObjectType,
    /// The object's instance.
    pub instance: u32,
    /// The property.
    pub property: PropertyId,
    /// The write priority, when the point is written at one.
    pub priority: Option<u8>,
}

/// How to reach and read a validated Modbus point.
#[derive(Debug, Clone, PartialEq)]
pub struct ModbusAddress {
    /// The table.
    pub register: RegisterKind,
    /// The 0-based address.
    pub address: u16,
    /// The data type.
    pub data_type: DataType,
    /// The word order.
    pub word_order: WordOrder,
    /// engineering = raw × scale + offset.
    pub scale: f64,
    /// See `scale`.
    pub offset: f64,
    /// The raw value that releases the point, if the device has one.
    pub release_raw: Option<i128>,
    /// Raw values that mean "no value".
    pub sentinels: Vec<i128>,
}

/// Where a validated point lives.
#[derive(Debug, Clone, PartialEq)]
pub enum PointAddress {
    /// A BACnet object's property.
    Bacnet(BacnetAddress),
    /// Modbus registers or a bit.
    Modbus(ModbusAddress),
}

/// A validated point.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// The point's name.
    pub name: String,
    /// What it means.
    pub role: Role,
    /// The units of the device's value.
    pub units: Units,
    /// Whether the gateway writes it.
    pub writable: bool,
    /// The value for revert, in the point's units.
    pub default: Option<f64>,
    /// Where it lives.
    pub address: PointAddress,
}

impl Point {
    /// The BACnet address, for a BACnet point.
    pub fn bacnet(&self) -> Option<&BacnetAddress> {
        match &self.address {
            PointAddress::Bacnet(a) => Some(a),
            PointAddress::Modbus(_) => None,
        }
    }

    /// The Modbus address, for a Modbus point.
    pub fn modbus(&self) -> Option<&ModbusAddress> {
        match &self.address {
            PointAddress::Modbus(a) => Some(a),
            PointAddress::Bacnet(_) => None,
        }
    }
}

/// Which protocol a map's points speak.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Protocol {
    /// BACnet/IP.
    Bacnet,
    /// Modbus TCP.
    Modbus,
}

/// A validated point map: one device's points, at most one per role.
#[derive(Debug, Clone, PartialEq)]
pub struct PointMap {
    kind: DeviceKind,
    protocol: Protocol,
    points: Vec<Point>,
}

impl PointMap {
    /// The device kind the map was validated for.
    pub fn kind(&self) -> DeviceKind {
        self.kind
    }

    /// The protocol of its points.
    pub fn protocol(&self) -> Protocol {
        self.protocol
    }

    /// The points, in the order given.
    pub fn points(&self) -> &[Point] {
        &self.points
    }

    /// The point of a role, if mapped.
    pub fn get(&self, role: Role) -> Option<&Point> {
        self.points.iter().find(|p| p.role == role)
    }

    /// Validates BACnet points (from a swarm file or a registry) for a device kind.
    pub fn bacnet(kind: DeviceKind, points: &[BacnetPoint]) -> Result<PointMap, PointMapError> {
        Self::bacnet_at(kind, points, &Origin::Inline)
    }

    /// Validates Modbus points (from a swarm file or a registry) for a device kind.
    pub fn modbus(kind: DeviceKind, points: &[ModbusPoint]) -> Result<PointMap, PointMapError> {
        Self::modbus_at(kind, points, &Origin::Inline)
    }

    /// Reads and validates a registry CSV file of the given protocol.
    pub fn from_registry_file(
        kind: DeviceKind,
        protocol: Protocol,
        path: &Path,
    ) -> Result<PointMap, PointMapError> {
        let file = std::fs::File::open(path).map_err(|e| PointMapError {
            file: Some(path.display().to_string()),
            problems: vec![Problem {
                at: At::File,
                point: None,
                field: None,
                message: format!("cannot read the registry: {e}"),
            }],
        })?;
        Self::from_registry_reader(kind, protocol, file, Some(path.display().to_string()))
    }

    /// Reads and validates a registry CSV from a reader; `source` names it in messages.
    pub fn from_registry_reader(
        kind: DeviceKind,
        protocol: Protocol,
        reader: impl Read,
        source: Option<String>,
    ) -> Result<PointMap, PointMapError> {
        let with_source = |mut e: PointMapError| {
            e.file = source.clone();
            e
        };
        match protocol {
            Protocol::Bacnet => {
                let (points, lines) = read_csv::<BacnetPoint>(reader).map_err(with_source)?;
                Self::bacnet_at(kind, &points, &Origin::Csv(lines)).map_err(with_source)
            }
            Protocol::Modbus => {
                let (points, lines) = read_csv::<ModbusPoint>(reader).map_err(with_source)?;
                Self::modbus_at(kind, &points, &Origin::Csv(lines)).map_err(with_source)
            }
        }
    }

    fn bacnet_at(
        kind: DeviceKind,
        points: &[BacnetPoint],
        origin: &Origin,
    ) -> Result<PointMap, PointMapError> {
        let mut problems = Vec::new();
        let mut valid = Vec::new();
        for (i, p) in points.iter().enumerate() {
            let mut check = Checker::new(origin.at(i), &p.name, Protocol::Bacnet, &mut problems);
            if let Some(point) = check_bacnet(p, &mut check) {
                valid.push((i, point));
            }
        }
        let roles: Vec<Role> = points.iter().map(|p| p.role).collect();
        finish(kind, Protocol::Bacnet, valid, &roles, origin, problems)
    }

    fn modbus_at(
        kind: DeviceKind,
        points: &[ModbusPoint],
        origin: &Origin,
    ) -> Result<PointMap, PointMapError> {
        let mut problems = Vec::new();
        let mut valid = Vec::new();
        for (i, p) in points.iter().enumerate() {
            let mut check = Checker::new(origin.at(i), &p.name, Protocol::Modbus, &mut problems);
            if let Some(point) = check_modbus(p, &mut check) {
                valid.push((i, point));
            }
        }
        let roles: Vec<Role> = points.iter().map(|p| p.role).collect();
        finish(kind, Protocol::Modbus, valid, &roles, origin, problems)
    }
}

#[cfg(test)]
mod tests;
