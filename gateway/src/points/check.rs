//! Validation: each point on its own, then the map as a whole, every problem with the point,
//! the field and the CSV line.

use std::collections::BTreeMap;
use std::fmt;

use super::*;
use crate::band;

fn one_point<P>(
    p: &P,
    name: &str,
    protocol: Protocol,
    check: fn(&P, &mut Checker<'_>) -> Option<Point>,
) -> Result<Point, String> {
    let mut problems = Vec::new();
    let point = check(p, &mut Checker::new(At::Map, name, protocol, &mut problems));
    point.ok_or_else(|| {
        problems
            .iter()
            .map(Problem::to_string)
            .collect::<Vec<_>>()
            .join("; ")
    })
}

/// One BACnet point checked on its own (no map-level checks), for device layouts that map a
/// role more than once.
pub(crate) fn bacnet_point_unchecked(p: &BacnetPoint) -> Result<Point, String> {
    one_point(p, &p.name, Protocol::Bacnet, check_bacnet)
}

/// One Modbus point checked on its own (no map-level checks), for device layouts that map a
/// role more than once.
pub(crate) fn modbus_point_unchecked(p: &ModbusPoint) -> Result<Point, String> {
    one_point(p, &p.name, Protocol::Modbus, check_modbus)
}

/// Where the points came from: inline (index) or a CSV (its line numbers).
pub(super) enum Origin {
    Inline,
    Csv(Vec<u64>),
}

impl Origin {
    pub(super) fn at(&self, i: usize) -> At {
        match self {
            Origin::Inline => At::Index(i),
            Origin::Csv(lines) => At::Line(lines.get(i).copied().unwrap_or(0)),
        }
    }
}

/// Where a problem is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum At {
    /// The map as a whole.
    Map,
    /// The file as a whole.
    File,
    /// The n-th point (from 0) of an inline list.
    Index(usize),
    /// A line of a registry CSV (the header is line 1).
    Line(u64),
}

/// One thing wrong with a point map.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Where.
    pub at: At,
    /// The point's name, when the problem is a point's.
    pub point: Option<String>,
    /// The field (the TOML key and, in a CSV, its header), when one is to blame.
    pub field: Option<String>,
    /// What is wrong and what to do.
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.at {
            At::Map | At::File => {}
            At::Index(i) => write!(f, "points[{i}]")?,
            At::Line(l) => write!(f, "line {l}")?,
        }
        if let Some(p) = &self.point {
            write!(f, " (\"{p}\")")?;
        }
        if let Some(field) = &self.field {
            write!(f, ", {field}")?;
        }
        if !matches!(self.at, At::Map | At::File) || self.field.is_some() {
            f.write_str(": ")?;
        }
        f.write_str(&self.message)
    }
}

/// A point map that does not validate: every problem found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct PointMapError {
    /// The registry file, when the map came from one.
    pub file: Option<String>,
    /// The problems, in the order of the points.
    pub problems: Vec<Problem>,
}

impl fmt::Display for PointMapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.file {
            Some(s) => write!(f, "point map {s}:")?,
            None => f.write_str("point map:")?,
        }
        if let [one] = self.problems.as_slice() {
            return write!(f, " {one}");
        }
        for p in &self.problems {
            write!(f, "\n  {p}")?;
        }
        Ok(())
    }
}

/// The CSV header of a TOML key, per protocol (the first alias of the field).
fn csv_header(protocol: Protocol, key: &str) -> Option<&'static str> {
    let common = match key {
        "name" => Some("Point Name"),
        "role" => Some("Role"),
        "units" => Some("Units"),
        "writable" => Some("Writable"),
        "default" => Some("Default Value"),
        _ => None,
    };
    common.or(match (protocol, key) {
        (Protocol::Bacnet, "object_type") => Some("BACnet Object Type"),
        (Protocol::Bacnet, "instance") => Some("Index"),
        (Protocol::Bacnet, "property") => Some("Property"),
        (Protocol::Bacnet, "priority") => Some("Write Priority"),
        (Protocol::Modbus, "register") => Some("Register Type"),
        (Protocol::Modbus, "address") => Some("Address"),
        (Protocol::Modbus, "data_type") => Some("Data Type"),
        (Protocol::Modbus, "word_order") => Some("Word Order"),
        (Protocol::Modbus, "scale") => Some("Scale"),
        (Protocol::Modbus, "offset") => Some("Offset"),
        (Protocol::Modbus, "release_raw") => Some("Release Raw"),
        (Protocol::Modbus, "sentinels") => Some("Sentinels"),
        _ => None,
    })
}

/// Collects the problems of one point.
pub(super) struct Checker<'a> {
    at: At,
    name: String,
    protocol: Protocol,
    problems: &'a mut Vec<Problem>,
    ok: bool,
}

impl<'a> Checker<'a> {
    pub(super) fn new(
        at: At,
        name: &str,
        protocol: Protocol,
        problems: &'a mut Vec<Problem>,
    ) -> Self {
        Checker {
            at,
            name: name.to_string(),
            protocol,
            problems,
            ok: true,
        }
    }

    fn field_name(&self, key: &str) -> String {
        match (&self.at, csv_header(self.protocol, key)) {
            (At::Line(_), Some(header)) => format!("`{header}`"),
            _ => format!("`{key}`"),
        }
    }

    fn bad(&mut self, key: &str, message: impl Into<String>) {
        self.ok = false;
        let field = self.field_name(key);
        self.problems.push(Problem {
            at: self.at.clone(),
            point: Some(self.name.clone()),
            field: Some(field),
            message: message.into(),
        });
    }
}

/// The checks every protocol shares: units, writable, default. Returns (units, writable).
fn check_common(
    role: Role,
    units: Option<Units>,
    writable: Option<Flag>,
    default: Option<f64>,
    check: &mut Checker<'_>,
) -> (Units, bool) {
    if check.name.trim().is_empty() {
        check.bad("name", "every point needs a name");
    }
    let quantity = role.quantity();
    let units = match units {
        Some(u) if u.quantity() == quantity => u,
        Some(u) => {
            check.bad(
                "units",
                format!(
                    "{u} does not measure what the {role} point carries; use one of {}",
                    units_for(quantity)
                ),
            );
            Units::wire(quantity)
        }
        None if quantity == Quantity::Dimensionless => Units::NoUnits,
        None => {
            check.bad(
                "units",
                format!(
                    "the {role} point needs its units (one of {})",
                    units_for(quantity)
                ),
            );
            Units::wire(quantity)
        }
    };
    let writable = match writable {
        Some(Flag(w)) if w != role.is_command() => {
            if w {
                check.bad(
                    "writable",
                    format!("the gateway never writes the {role} point; set it to false"),
                );
            } else {
                check.bad(
                    "writable",
                    format!("the gateway writes the {role} point; set it to true"),
                );
            }
            role.is_command()
        }
        _ => role.is_command(),
    };
    if let Some(d) = default {
        if !d.is_finite() {
            check.bad("default", "the default must be a finite number");
        } else if matches!(role, Role::HeatingSetpoint | Role::CoolingSetpoint)
            && !band::in_safe_band(units.to_wire(d))
        {
            check.bad(
                "default",
                format!(
                    "{d} {units} lies outside the safe band (60–90 °F); the gateway writes it on \
                     revert, so it must lie inside"
                ),
            );
        }
    }
    (units, writable)
}

fn units_for(q: Quantity) -> String {
    Units::ALL
        .iter()
        .filter(|u| u.quantity() == q)
        .map(|u| format!("`{}`", serde_name(*u)))
        .collect::<Vec<_>>()
        .join(", ")
}

fn serde_name(u: Units) -> &'static str {
    match u {
        Units::DegreesCelsius => "degrees_celsius",
        Units::DegreesFahrenheit => "degrees_fahrenheit",
        Units::Kelvin => "kelvin",
        Units::PercentRelativeHumidity => "percent_relative_humidity",
        Units::Ratio => "ratio",
        Units::Watts => "watts",
        Units::Kilowatts => "kilowatts",
        Units::WattHours => "watt_hours",
        Units::KilowattHours => "kilowatt_hours",
        Units::Joules => "joules",
        Units::Kilojoules => "kilojoules",
        Units::Megajoules => "megajoules",
        Units::Hours => "hours",
        Units::NoUnits => "no_units",
    }
}

/// The highest instance number a BACnet object may have (4194303 means "none").
const MAX_INSTANCE: u32 = 0x3F_FFFE;

pub(super) fn check_bacnet(p: &BacnetPoint, check: &mut Checker<'_>) -> Option<Point> {
    let role = p.role;
    let (units, writable) = check_common(role, p.units, p.writable, p.default, check);
    if p.instance > MAX_INSTANCE {
        check.bad(
            "instance",
            format!(
                "{} is above the largest BACnet instance, {MAX_INSTANCE}",
                p.instance
            ),
        );
    }
    let ot = p.object_type;
    if writable && ot.is_read_only() {
        check.bad(
            "object_type",
            format!(
                "the gateway writes the {role} point, but the present value of {ot} objects \
                 is not writable; map it to an output or value object"
            ),
        );
    }
    if matches!(role, Role::OccupiedMode | Role::Heartbeat) && !ot.is_numeric() && !ot.is_binary() {
        check.bad(
            "object_type",
            format!(
                "the {role} point is written as 0 or 1, and {ot} states start at 1: map it to a \
                 binary object (active is 1) or an analog one"
            ),
        );
    }
    if role.quantity() != Quantity::Dimensionless && !ot.is_numeric() {
        check.bad(
            "object_type",
            format!("the {role} point is a measured quantity; {ot} objects hold only states"),
        );
    }
    match p.priority {
        Some(pr) if !(1..=16).contains(&pr) => {
            check.bad("priority", format!("{pr} is outside 1–16"));
        }
        Some(pr @ (1 | 2)) => check.bad(
            "priority",
            format!("{pr} is a life-safety priority; a supervisory gateway must not write there"),
        ),
        Some(6) => check.bad(
            "priority",
            "6 is reserved for minimum on/off times; pick another slot",
        ),
        Some(_) if !writable => check.bad(
            "priority",
            format!("the gateway never writes the {role} point; remove the priority"),
        ),
        None if role.is_handed_back() => check.bad(
            "priority",
            format!(
                "the gateway writes the {role} point at a priority and relinquishes it when it \
                 hands back; give one no other program of the building writes (10–15 are usual \
                 for supervisory control)"
            ),
        ),
        _ => {}
    }
    check.ok.then(|| Point {
        name: p.name.clone(),
        role,
        units,
        writable,
        default: p.default,
        address: PointAddress::Bacnet(BacnetAddress {
            object_type: ot,
            instance: p.instance,
            property: p.property.unwrap_or_default(),
            priority: p.priority,
        }),
    })
}

pub(super) fn check_modbus(p: &ModbusPoint, check: &mut Checker<'_>) -> Option<Point> {
    let role = p.role;
    let (units, writable) = check_common(role, p.units, p.writable, p.default, check);
    let kind = p.register;
    if writable && !kind.is_writable() {
        check.bad(
            "register",
            format!(
                "the gateway writes the {role} point, but {}s are read-only; use a {}",
                kind.name(),
                if kind.is_bits() {
                    "coil"
                } else {
                    "holding register"
                }
            ),
        );
    }
    let data_type = match (kind.is_bits(), p.data_type) {
        (true, None | Some(DataType::Bool)) => DataType::Bool,
        (true, Some(t)) => {
            check.bad(
                "data_type",
                format!(
                    "a {} holds one bit; its data type is bool, not {t:?}",
                    kind.name()
                ),
            );
            DataType::Bool
        }
        (false, Some(t)) => t,
        (false, None) => {
            check.bad(
                "data_type",
                "give the register's data type (u16, i16, u32, i32, f32, u64, i64, f64 or bool)",
            );
            DataType::U16
        }
    };
    if role.quantity() != Quantity::Dimensionless && data_type == DataType::Bool {
        check.bad(
            "data_type",
            format!("the {role} point is a measured quantity; a bool holds only on/off"),
        );
    }
    if u32::from(p.address) + u32::from(data_type.words()) > 0x1_0000 {
        check.bad(
            "address",
            format!(
                "{} {}s from {} run past the last address, 65535",
                data_type.words(),
                kind.name(),
                p.address
            ),
        );
    }
    let scale = p.scale.unwrap_or(1.0);
    if !scale.is_finite() || scale == 0.0 {
        check.bad("scale", "the scale must be a finite number other than 0");
    }
    let offset = p.offset.unwrap_or(0.0);
    if !offset.is_finite() {
        check.bad("offset", "the offset must be a finite number");
    }
    if p.word_order.is_some() && data_type == DataType::Bool && kind.is_bits() {
        check.bad("word_order", "a bit has no word order; remove it");
    }
    let mut release_raw = None;
    if let Some(RawInt(r)) = p.release_raw {
        if !writable {
            check.bad(
                "release_raw",
                format!("the gateway never writes the {role} point; remove it"),
            );
        } else {
            match data_type.normalize_raw(r) {
                Some(v) => release_raw = Some(v),
                None => check.bad(
                    "release_raw",
                    format!("{r} is not a raw value of a {data_type:?} register"),
                ),
            }
        }
        if p.default.is_some() {
            check.bad(
                "release_raw",
                "give either a default or a release value to revert with, not both",
            );
        }
    } else if writable && role.is_handed_back() && p.default.is_none() {
        check.bad(
            "default",
            format!(
                "Modbus has no relinquish: give the {role} point a default (the value to write \
                 back when the gateway hands control back) or a release_raw the device takes as \
                 released"
            ),
        );
    }
    let sentinels = match &p.sentinels {
        Some(Sentinels(list)) => {
            let mut out = Vec::with_capacity(list.len());
            for &s in list {
                match data_type
                    .normalize_raw(s)
                    .filter(|_| data_type.is_integer())
                {
                    Some(v) => out.push(v),
                    None => check.bad(
                        "sentinels",
                        format!("{s} is not a raw value of a {data_type:?} register"),
                    ),
                }
            }
            out
        }
        None => data_type.default_sentinels().to_vec(),
    };
    check.ok.then(|| Point {
        name: p.name.clone(),
        role,
        units,
        writable,
        default: p.default,
        address: PointAddress::Modbus(ModbusAddress {
            register: kind,
            address: p.address,
            data_type,
            word_order: p.word_order.unwrap_or_default(),
            scale,
            offset,
            release_raw,
            sentinels,
        }),
    })
}

/// The checks across points: duplicates, overlaps, the roles a device kind needs.
pub(super) fn finish(
    kind: DeviceKind,
    protocol: Protocol,
    valid: Vec<(usize, Point)>,
    roles: &[Role],
    origin: &Origin,
    mut problems: Vec<Problem>,
) -> Result<PointMap, PointMapError> {
    // Whether a role is mapped at all, by a valid point or not: a point with a problem of its
    // own must not also read as missing.
    let mapped = |r: Role| roles.contains(&r);
    let mut by_role: BTreeMap<Role, usize> = BTreeMap::new();
    let mut by_name: BTreeMap<&str, usize> = BTreeMap::new();
    let describe = |i: usize| match origin.at(i) {
        At::Line(l) => format!("line {l}"),
        At::Index(i) => format!("points[{i}]"),
        At::Map | At::File => String::new(),
    };
    let point_problem = |i: usize, p: &Point, field: &str, message: String| Problem {
        at: origin.at(i),
        point: Some(p.name.clone()),
        field: Some(match (origin, csv_header(protocol, field)) {
            (Origin::Csv(_), Some(h)) => format!("`{h}`"),
            _ => format!("`{field}`"),
        }),
        message,
    };
    for (i, p) in &valid {
        if p.role.device_kind() != kind {
            problems.push(point_problem(
                *i,
                p,
                "role",
                format!(
                    "{} is a {} role; this is a {} device's map",
                    p.role,
                    kind_name(p.role.device_kind()),
                    kind_name(kind)
                ),
            ));
        }
        if let Some(&first) = by_role.get(&p.role) {
            problems.push(point_problem(
                *i,
                p,
                "role",
                format!(
                    "{} is already mapped by {}; each role has one point",
                    p.role,
                    describe(first)
                ),
            ));
        } else {
            by_role.insert(p.role, *i);
        }
        if let Some(&first) = by_name.get(p.name.as_str()) {
            problems.push(point_problem(
                *i,
                p,
                "name",
                format!("the name is already used by {}", describe(first)),
            ));
        } else {
            by_name.insert(&p.name, *i);
        }
    }
    // Two points on the same register (or object property) is a copy-paste slip.
    for (a, (i, p)) in valid.iter().enumerate() {
        for (j, q) in valid.iter().skip(a + 1) {
            let clash = match (&p.address, &q.address) {
                (PointAddress::Modbus(x), PointAddress::Modbus(y)) => {
                    x.register == y.register
                        && u32::from(x.address)
                            < u32::from(y.address) + u32::from(y.data_type.words())
                        && u32::from(y.address)
                            < u32::from(x.address) + u32::from(x.data_type.words())
                }
                (PointAddress::Bacnet(x), PointAddress::Bacnet(y)) => {
                    (x.object_type, x.instance, x.property)
                        == (y.object_type, y.instance, y.property)
                }
                _ => false,
            };
            if clash {
                problems.push(point_problem(
                    *j,
                    q,
                    if protocol == Protocol::Modbus {
                        "address"
                    } else {
                        "instance"
                    },
                    format!("overlaps {} (\"{}\")", describe(*i), p.name),
                ));
            }
        }
    }
    let map_problem = |message: String| Problem {
        at: At::Map,
        point: None,
        field: None,
        message,
    };
    match kind {
        DeviceKind::Zone => {
            if !mapped(Role::ZoneTemperature) {
                problems.push(map_problem(
                    "no zone_temperature point: a zone's map needs one".into(),
                ));
            }
            let heat = mapped(Role::HeatingSetpoint);
            let cool = mapped(Role::CoolingSetpoint);
            if heat != cool {
                problems.push(map_problem(format!(
                    "a {} point without a {} point: map both set points, or neither and an \
                     occupied_mode point",
                    if heat {
                        "heating_setpoint"
                    } else {
                        "cooling_setpoint"
                    },
                    if heat {
                        "cooling_setpoint"
                    } else {
                        "heating_setpoint"
                    },
                )));
            } else if !heat && !mapped(Role::OccupiedMode) {
                problems.push(map_problem(
                    "nothing to command: map heating_setpoint and cooling_setpoint, or \
                     occupied_mode"
                        .into(),
                ));
            }
        }
        DeviceKind::Site => {
            if roles.is_empty() {
                problems.push(map_problem(
                    "a site device's map needs at least one point".into(),
                ));
            }
        }
    }
    if problems.is_empty() {
        Ok(PointMap {
            kind,
            protocol,
            points: valid.into_iter().map(|(_, p)| p).collect(),
        })
    } else {
        Err(PointMapError {
            file: None,
            problems,
        })
    }
}

fn kind_name(kind: DeviceKind) -> &'static str {
    match kind {
        DeviceKind::Zone => "zone",
        DeviceKind::Site => "site",
    }
}
