//! The floor-plan file: zones as axis-aligned rectangles plus the loads, schedules, envelope
//! and HVAC parameters of the office. The format is documented in `docs/floorplan.md`.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::check::{fraction, in_range, non_negative, positive};
use super::envelope::Envelope;
use super::geometry::{self, Adjacency, Facade};
use super::schedules::Schedules;

/// Overlaps and shared edges shorter than this (m) are treated as touching at a point.
pub(crate) const MIN_LENGTH: f64 = 1e-3;

/// A floor-plan file that failed to load or validate.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The file could not be read.
    #[error("cannot read floor plan {path}: {source}")]
    Io {
        /// The path that was read.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The TOML is malformed or has unknown/missing keys.
    #[error("{origin}: {message}")]
    Syntax {
        /// File name or other origin of the text.
        origin: String,
        /// The TOML parser's message, which names the key and line.
        message: String,
    },
    /// A field has a value the model cannot use.
    #[error("{origin}: {field} {message}")]
    Invalid {
        /// File name or other origin of the text.
        origin: String,
        /// Path of the bad field, e.g. `zones[2].x1`.
        field: String,
        /// What is wrong and what to do about it.
        message: String,
    },
    /// `FloorPlan::builtin` was asked for a plan that is not shipped.
    #[error("no built-in floor plan named {name:?}; the built-in plans are: {known}")]
    UnknownBuiltin {
        /// The requested name.
        name: String,
        /// Comma-separated list of shipped plans.
        known: String,
    },
}

/// Which interzone boundaries a model gets: the open office or its closed twin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Variant {
    /// Shared walls are air boundaries that mix air between zones.
    Open,
    /// Shared walls are solid interior partitions.
    Closed,
}

impl FromStr for Variant {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "open" => Ok(Variant::Open),
            "closed" => Ok(Variant::Closed),
            other => Err(format!(
                "unknown variant {other:?}; use \"open\" or \"closed\""
            )),
        }
    }
}

impl fmt::Display for Variant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Variant::Open => "open",
            Variant::Closed => "closed",
        })
    }
}

/// The kind of a wall shared by two zones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BoundaryKind {
    /// `Construction:AirBoundary` with simple mixing (open office).
    #[default]
    Air,
    /// An interior partition construction (closed office).
    Solid,
}

/// How shared walls are modelled.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Interzone {
    /// The plan's usual kind; gives [`FloorPlan::default_variant`].
    pub default: BoundaryKind,
    /// Air changes per hour exchanged through each air boundary (EnergyPlus default 0.5).
    pub mixing_ach: f64,
    /// Zone-name pairs whose shared wall stays solid even in the open variant.
    pub always_solid: Vec<[String; 2]>,
}

impl Default for Interzone {
    fn default() -> Self {
        Self {
            default: BoundaryKind::Air,
            mixing_ach: 0.5,
            always_solid: Vec::new(),
        }
    }
}

/// Internal gains per floor area.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Loads {
    /// Design occupant density, people/m².
    pub people_per_area: f64,
    /// Metabolic rate of one occupant, W.
    pub activity: f64,
    /// Lighting power density, W/m².
    pub lights: f64,
    /// Plug-load power density, W/m².
    pub equipment: f64,
}

impl Default for Loads {
    fn default() -> Self {
        // ASHRAE 189.1-2009 open-office values of the case building.
        Self {
            people_per_area: 0.0565,
            activity: 120.0,
            lights: 10.66,
            equipment: 7.64,
        }
    }
}

/// Parameters of the per-zone packaged VAV system and fan-powered box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Hvac {
    /// Rated COP of the two-speed DX cooling coil.
    pub cooling_cop: f64,
    /// Supply fan pressure rise, Pa.
    pub supply_fan_pressure: f64,
    /// Supply fan total efficiency, 0..1.
    pub supply_fan_efficiency: f64,
    /// Supply fan motor efficiency, 0..1.
    pub supply_fan_motor_efficiency: f64,
    /// EnergyPlus key for the supply fan's part-load curve.
    pub supply_fan_part_load: String,
    /// Cooling coil leaving-air set point (the supply air temperature), °C.
    pub supply_air_temperature: f64,
    /// Heating coil leaving-air set point, °C.
    pub heating_coil_setpoint: f64,
    /// Minimum outdoor air per design occupant, m³/s per person.
    pub outdoor_air_per_person: f64,
    /// Parallel fan-powered box fan pressure rise, Pa.
    pub box_fan_pressure: f64,
    /// Box fan total efficiency, 0..1.
    pub box_fan_efficiency: f64,
    /// Zone heating design supply air temperature, °C.
    pub heating_supply_air_temperature: f64,
}

impl Default for Hvac {
    fn default() -> Self {
        Self {
            cooling_cop: 3.0,
            supply_fan_pressure: 500.0,
            supply_fan_efficiency: 0.7,
            supply_fan_motor_efficiency: 0.9,
            supply_fan_part_load: "VariableSpeedMotor".into(),
            supply_air_temperature: 12.8,
            heating_coil_setpoint: 10.0,
            outdoor_air_per_person: 0.00944,
            box_fan_pressure: 250.0,
            box_fan_efficiency: 0.5,
            heating_supply_air_temperature: 50.0,
        }
    }
}

/// EnergyPlus keys accepted for [`Hvac::supply_fan_part_load`].
pub const FAN_PART_LOAD_KEYS: [&str; 5] = [
    "InletVaneDampers",
    "OutletDampers",
    "VariableSpeedMotor",
    "ASHRAE90.1-2004AppendixG",
    "VariableSpeedMotorPressureReset",
];

/// Glazing of one facade of one zone: give `fraction` or `area`, not both.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Window {
    /// Window-to-wall ratio of this facade's exterior wall, in (0, 1).
    pub fraction: Option<f64>,
    /// Total window area on this facade, m².
    pub area: Option<f64>,
    /// Sill height above the floor, m (default: the plan's `window_sill`).
    pub sill: Option<f64>,
    /// Head height above the floor, m (default: the plan's `window_head`).
    pub head: Option<f64>,
}

/// The windows of one zone, by facade in drawing coordinates.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Windows {
    /// Facade facing +y.
    pub north: Option<Window>,
    /// Facade facing -y.
    pub south: Option<Window>,
    /// Facade facing +x.
    pub east: Option<Window>,
    /// Facade facing -x.
    pub west: Option<Window>,
}

impl Windows {
    /// The window on `facade`, if any.
    pub fn get(&self, facade: Facade) -> Option<&Window> {
        match facade {
            Facade::North => self.north.as_ref(),
            Facade::South => self.south.as_ref(),
            Facade::East => self.east.as_ref(),
            Facade::West => self.west.as_ref(),
        }
    }
}

/// One thermal zone: an axis-aligned rectangle, metres in drawing coordinates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Zone {
    /// Zone name, used verbatim in EnergyPlus (plain ASCII, no `,` `;` `!`).
    pub name: String,
    /// West edge, m.
    pub x0: f64,
    /// East edge, m.
    pub x1: f64,
    /// South edge, m.
    pub y0: f64,
    /// North edge, m.
    pub y1: f64,
    /// Glazing per facade.
    #[serde(default)]
    pub windows: Windows,
}

impl Zone {
    /// Floor area, m².
    pub fn area(&self) -> f64 {
        (self.x1 - self.x0) * (self.y1 - self.y0)
    }
}

/// A validated floor plan. Build it with [`FloorPlan::parse`], [`FloorPlan::load`] or
/// [`FloorPlan::builtin`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloorPlan {
    /// Plan name, e.g. `plan-a`.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Floor-to-ceiling height, m.
    pub ceiling_height: f64,
    /// Building north axis, degrees clockwise from true north to the drawing's +y.
    #[serde(default)]
    pub north_axis: f64,
    /// Default window sill height, m.
    #[serde(default = "default_sill")]
    pub window_sill: f64,
    /// Default window head height, m.
    #[serde(default = "default_head")]
    pub window_head: f64,
    /// Shared-wall modelling.
    #[serde(default)]
    pub interzone: Interzone,
    /// Internal gains.
    #[serde(default)]
    pub loads: Loads,
    /// Occupancy, lighting, equipment and thermostat schedules.
    #[serde(default)]
    pub schedules: Schedules,
    /// Constructions.
    #[serde(default)]
    pub envelope: Envelope,
    /// HVAC template parameters.
    #[serde(default)]
    pub hvac: Hvac,
    /// The thermal zones.
    pub zones: Vec<Zone>,
}

fn default_sill() -> f64 {
    0.21
}
fn default_head() -> f64 {
    2.41
}

const BUILTINS: [(&str, &str); 2] = [
    ("plan-a", include_str!("../../data/plans/plan-a.toml")),
    ("plan-b", include_str!("../../data/plans/plan-b.toml")),
];

impl FloorPlan {
    /// Parses and validates plan text; `origin` (usually the file name) prefixes errors.
    pub fn parse(text: &str, origin: &str) -> Result<FloorPlan, PlanError> {
        let plan: FloorPlan = toml::from_str(text).map_err(|e| PlanError::Syntax {
            origin: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        plan.validate(origin)?;
        Ok(plan)
    }

    /// Reads and validates a plan file.
    pub fn load(path: impl AsRef<Path>) -> Result<FloorPlan, PlanError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| PlanError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// A shipped plan: `plan-a` (the case office) or `plan-b`.
    pub fn builtin(name: &str) -> Result<FloorPlan, PlanError> {
        let (file, text) =
            BUILTINS
                .iter()
                .find(|(n, _)| *n == name)
                .ok_or_else(|| PlanError::UnknownBuiltin {
                    name: name.to_string(),
                    known: Self::builtin_names().join(", "),
                })?;
        Self::parse(text, &format!("{file}.toml"))
    }

    /// Names accepted by [`FloorPlan::builtin`].
    pub fn builtin_names() -> Vec<&'static str> {
        BUILTINS.iter().map(|(n, _)| *n).collect()
    }

    /// Floor area of zone `i`, m² (`None` if out of range).
    pub fn zone_area(&self, i: usize) -> Option<f64> {
        self.zones.get(i).map(Zone::area)
    }

    /// Floor areas of all zones, m², in plan order.
    pub fn zone_areas(&self) -> Vec<f64> {
        self.zones.iter().map(Zone::area).collect()
    }

    /// Total floor area, m².
    pub fn total_area(&self) -> f64 {
        self.zone_areas().iter().sum()
    }

    /// Index of the zone named `name`.
    pub fn zone_index(&self, name: &str) -> Option<usize> {
        self.zones.iter().position(|z| z.name == name)
    }

    /// Shared walls between zones and exterior walls per zone.
    pub fn adjacency(&self) -> Adjacency {
        geometry::adjacency(&self.zones)
    }

    /// The variant matching the plan's `interzone.default`.
    pub fn default_variant(&self) -> Variant {
        match self.interzone.default {
            BoundaryKind::Air => Variant::Open,
            BoundaryKind::Solid => Variant::Closed,
        }
    }

    /// Boundary kind of the wall shared by zones `a` and `b` (plan indices) in `variant`.
    pub fn boundary_kind(&self, variant: Variant, a: usize, b: usize) -> BoundaryKind {
        if variant == Variant::Closed {
            return BoundaryKind::Solid;
        }
        let (Some(za), Some(zb)) = (self.zones.get(a), self.zones.get(b)) else {
            return BoundaryKind::Air;
        };
        let (na, nb) = (&za.name, &zb.name);
        let pinned = self
            .interzone
            .always_solid
            .iter()
            .any(|[p, q]| (p == na && q == nb) || (p == nb && q == na));
        if pinned {
            BoundaryKind::Solid
        } else {
            BoundaryKind::Air
        }
    }

    /// Checks every rule the model writer relies on.
    pub fn validate(&self, origin: &str) -> Result<(), PlanError> {
        let bad = |field: String, message: String| PlanError::Invalid {
            origin: origin.to_string(),
            field,
            message,
        };
        check_name(&self.name).map_err(|m| bad("name".into(), m))?;
        positive(self.ceiling_height, "ceiling_height").map_err(|(f, m)| bad(f, m))?;
        if !self.north_axis.is_finite() {
            return Err(bad(
                "north_axis".into(),
                "must be a number of degrees".into(),
            ));
        }
        self.validate_zones(origin)?;
        self.validate_windows(origin)?;
        self.validate_interzone(origin)?;
        self.validate_parameters().map_err(|(f, m)| bad(f, m))?;
        self.schedules.validate().map_err(|(f, m)| bad(f, m))?;
        self.envelope.validate().map_err(|(f, m)| bad(f, m))?;
        Ok(())
    }

    fn validate_zones(&self, origin: &str) -> Result<(), PlanError> {
        let bad = |field: String, message: String| PlanError::Invalid {
            origin: origin.to_string(),
            field,
            message,
        };
        if self.zones.is_empty() {
            return Err(bad(
                "zones".into(),
                "is empty; add at least one [[zones]] table".into(),
            ));
        }
        for (i, z) in self.zones.iter().enumerate() {
            let f = |k: &str| format!("zones[{i}].{k}");
            check_name(&z.name).map_err(|m| bad(f("name"), m))?;
            for (k, v) in [("x0", z.x0), ("x1", z.x1), ("y0", z.y0), ("y1", z.y1)] {
                if !v.is_finite() {
                    return Err(bad(f(k), "must be a finite number of metres".into()));
                }
            }
            if z.x1 - z.x0 < MIN_LENGTH {
                return Err(bad(
                    f("x1"),
                    format!("({}) must be greater than x0 ({})", z.x1, z.x0),
                ));
            }
            if z.y1 - z.y0 < MIN_LENGTH {
                return Err(bad(
                    f("y1"),
                    format!("({}) must be greater than y0 ({})", z.y1, z.y0),
                ));
            }
            for (j, other) in self.zones[..i].iter().enumerate() {
                if other.name.eq_ignore_ascii_case(&z.name) {
                    return Err(bad(
                        f("name"),
                        format!(
                            "({:?}) repeats zones[{j}].name; zone names must be unique",
                            z.name
                        ),
                    ));
                }
                let dx = z.x1.min(other.x1) - z.x0.max(other.x0);
                let dy = z.y1.min(other.y1) - z.y0.max(other.y0);
                if dx > MIN_LENGTH && dy > MIN_LENGTH {
                    return Err(bad(
                        format!("zones[{i}]"),
                        format!(
                            "({}) overlaps zones[{j}] ({}) by {:.3} m x {:.3} m; zones must not overlap",
                            z.name, other.name, dx, dy
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    fn validate_windows(&self, origin: &str) -> Result<(), PlanError> {
        let bad = |field: String, message: String| PlanError::Invalid {
            origin: origin.to_string(),
            field,
            message,
        };
        let adjacency = self.adjacency();
        for (i, z) in self.zones.iter().enumerate() {
            for facade in Facade::ALL {
                let Some(w) = z.windows.get(facade) else {
                    continue;
                };
                let field = format!("zones[{i}].windows.{}", facade.key());
                let segments: Vec<_> = adjacency.exterior_of(i, facade).collect();
                if segments.is_empty() {
                    return Err(bad(
                        field,
                        format!(
                            "is on the {} wall of {}, which is shared with other zones; \
                             windows can only go on exterior walls",
                            facade.key(),
                            z.name
                        ),
                    ));
                }
                geometry::window_strips(self, w, &segments, self.ceiling_height)
                    .map_err(|(k, m)| bad(format!("{field}{k}"), m))?;
            }
        }
        Ok(())
    }

    fn validate_interzone(&self, origin: &str) -> Result<(), PlanError> {
        let bad = |field: String, message: String| PlanError::Invalid {
            origin: origin.to_string(),
            field,
            message,
        };
        let ach = self.interzone.mixing_ach;
        if !(ach.is_finite() && ach >= 0.0) {
            return Err(bad(
                "interzone.mixing_ach".into(),
                format!("({ach}) must be >= 0 air changes per hour"),
            ));
        }
        for (k, pair) in self.interzone.always_solid.iter().enumerate() {
            for (n, name) in pair.iter().enumerate() {
                if self.zone_index(name).is_none() {
                    return Err(bad(
                        format!("interzone.always_solid[{k}][{n}]"),
                        format!("({name:?}) is not the name of a zone in this plan"),
                    ));
                }
            }
        }
        Ok(())
    }

    fn validate_parameters(&self) -> Result<(), (String, String)> {
        let l = &self.loads;
        non_negative(l.people_per_area, "loads.people_per_area")?;
        positive(l.activity, "loads.activity")?;
        non_negative(l.lights, "loads.lights")?;
        non_negative(l.equipment, "loads.equipment")?;
        let h = &self.hvac;
        positive(h.cooling_cop, "hvac.cooling_cop")?;
        positive(h.supply_fan_pressure, "hvac.supply_fan_pressure")?;
        fraction(h.supply_fan_efficiency, "hvac.supply_fan_efficiency")?;
        fraction(
            h.supply_fan_motor_efficiency,
            "hvac.supply_fan_motor_efficiency",
        )?;
        if !FAN_PART_LOAD_KEYS.contains(&h.supply_fan_part_load.as_str()) {
            return Err((
                "hvac.supply_fan_part_load".into(),
                format!(
                    "({:?}) must be one of {}",
                    h.supply_fan_part_load,
                    FAN_PART_LOAD_KEYS.join(", ")
                ),
            ));
        }
        in_range(
            h.supply_air_temperature,
            4.0,
            25.0,
            "hvac.supply_air_temperature",
        )?;
        in_range(
            h.heating_coil_setpoint,
            0.0,
            50.0,
            "hvac.heating_coil_setpoint",
        )?;
        non_negative(h.outdoor_air_per_person, "hvac.outdoor_air_per_person")?;
        positive(h.box_fan_pressure, "hvac.box_fan_pressure")?;
        fraction(h.box_fan_efficiency, "hvac.box_fan_efficiency")?;
        in_range(
            h.heating_supply_air_temperature,
            20.0,
            80.0,
            "hvac.heating_supply_air_temperature",
        )?;
        Ok(())
    }
}

/// EnergyPlus names: non-empty printable ASCII without the IDF separators.
fn check_name(name: &str) -> Result<(), String> {
    if name.trim().is_empty() {
        return Err("is empty; give it a name".into());
    }
    if name.trim() != name {
        return Err(format!(
            "({name:?}) has leading or trailing spaces; remove them"
        ));
    }
    if name.len() > 60 {
        return Err(format!(
            "({name:?}) is longer than 60 characters; shorten it"
        ));
    }
    if let Some(c) = name
        .chars()
        .find(|c| (!c.is_ascii_graphic() && *c != ' ') || ",;!".contains(*c))
    {
        return Err(format!(
            "({name:?}) contains {c:?}; use plain ASCII without , ; or !"
        ));
    }
    Ok(())
}
