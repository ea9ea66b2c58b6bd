//! Writes the EnergyPlus 25.2 input (IDF text, with HVACTemplate objects) for a floor plan.

use std::fmt::Write as _;

use super::envelope::{
    self, AIR_BOUNDARY, CEILING, EXTERIOR_WALL, FLOOR, PARTITION, PARTITION_REVERSED,
};
use super::floorplan::{BoundaryKind, FloorPlan, Variant};
use super::geometry::{Facade, WallSegment, window_strips};
use super::schedules::{self as sched, constant};

/// A model that cannot be written or prepared.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The plan failed validation.
    #[error(transparent)]
    Plan(#[from] super::floorplan::PlanError),
    /// A [`ModelSpec`] field is out of range.
    #[error("model spec: {field} {message}")]
    Spec {
        /// The bad field, e.g. `run_period.end_day`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// ExpandObjects could not be run or failed.
    #[error("ExpandObjects failed: {0}")]
    Expand(String),
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file involved.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// The simulated calendar span, both ends inclusive, within one year.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunPeriod {
    /// First month, 1..12.
    pub begin_month: u32,
    /// First day of `begin_month`.
    pub begin_day: u32,
    /// Last month, 1..12.
    pub end_month: u32,
    /// Last day of `end_month`.
    pub end_day: u32,
}

impl RunPeriod {
    /// January 1 to December 31.
    pub const FULL_YEAR: RunPeriod = RunPeriod {
        begin_month: 1,
        begin_day: 1,
        end_month: 12,
        end_day: 31,
    };
}

/// Everything [`write_idf`] needs.
#[derive(Debug, Clone)]
pub struct ModelSpec<'a> {
    /// The floor plan.
    pub plan: &'a FloorPlan,
    /// Open (air boundaries) or closed (partitions).
    pub variant: Variant,
    /// Zone time steps per hour; must divide 60.
    pub timesteps_per_hour: u32,
    /// The weather-file run period.
    pub run_period: RunPeriod,
    /// `Site:Location` and design days, e.g. from `Weather::design_days_idf`.
    pub design_days_idf: String,
}

/// The year the run period starts in: Jan 1 2006 is a Sunday, as in the paper's model.
pub const RUN_YEAR: u32 = 2006;

/// Number of the IDF's zone for plan zone `i`; names come from the plan verbatim.
fn zone_name(plan: &FloorPlan, i: usize) -> &str {
    &plan.zones[i].name
}

/// Writes the IDF text of `spec`. Run ExpandObjects on it before EnergyPlus (see
/// [`super::expand_objects`]); the HVACTemplate objects need expanding.
pub fn write_idf(spec: &ModelSpec) -> Result<String, ModelError> {
    let plan = spec.plan;
    plan.validate(&plan.name)?;
    check_spec(spec)?;
    let mut idf = Idf::default();
    idf.comment(&format!(
        "vavswarm model of floor plan {:?}, {} variant; written by vavswarm-plant",
        plan.name, spec.variant
    ));
    write_simulation(&mut idf, spec);
    idf.raw(&spec.design_days_idf);
    plan.schedules.write(&mut idf);
    constant(&mut idf, sched::ACTIVITY, "Any Number", plan.loads.activity);
    let adjacency = plan.adjacency();
    let kinds: Vec<BoundaryKind> = adjacency
        .shared
        .iter()
        .map(|w| plan.boundary_kind(spec.variant, w.a.zone, w.b.zone))
        .collect();
    let any_air = kinds.contains(&BoundaryKind::Air);
    let any_solid = kinds.contains(&BoundaryKind::Solid);
    plan.envelope.write(
        &mut idf,
        any_air.then_some(plan.interzone.mixing_ach),
        any_solid,
    );
    for i in 0..plan.zones.len() {
        write_zone(&mut idf, plan, i);
        for facade in Facade::ALL {
            for (seg, other) in adjacency.shared_of(i, facade) {
                write_interzone_wall(&mut idf, plan, spec.variant, &seg, other);
            }
            let exterior: Vec<&WallSegment> = adjacency.exterior_of(i, facade).collect();
            write_exterior_walls(&mut idf, plan, &exterior)?;
        }
        write_gains(&mut idf, plan, i);
        write_hvac(&mut idf, plan, i);
    }
    write_thermostat(&mut idf);
    write_outputs(&mut idf);
    Ok(idf.text)
}

fn check_spec(spec: &ModelSpec) -> Result<(), ModelError> {
    let bad = |field: &str, message: String| ModelError::Spec {
        field: field.into(),
        message,
    };
    let n = spec.timesteps_per_hour;
    if !(1..=60).contains(&n) || 60 % n != 0 {
        return Err(bad(
            "timesteps_per_hour",
            format!("({n}) must divide 60 (1, 2, 3, 4, 5, 6, 10, 12, 15, 20, 30, 60)"),
        ));
    }
    let r = spec.run_period;
    for (field, month, day) in [
        ("begin", r.begin_month, r.begin_day),
        ("end", r.end_month, r.end_day),
    ] {
        let days = days_in_month(month).ok_or_else(|| {
            bad(
                &format!("run_period.{field}_month"),
                format!("({month}) must be 1..12"),
            )
        })?;
        if !(1..=days).contains(&day) {
            return Err(bad(
                &format!("run_period.{field}_day"),
                format!("({day}) must be 1..{days} in month {month}"),
            ));
        }
    }
    if (r.end_month, r.end_day) < (r.begin_month, r.begin_day) {
        return Err(bad(
            "run_period",
            "ends before it begins; keep it within one calendar year".into(),
        ));
    }
    if !spec.design_days_idf.contains("SizingPeriod:DesignDay") {
        return Err(bad(
            "design_days_idf",
            "has no SizingPeriod:DesignDay; HVAC sizing needs design days".into(),
        ));
    }
    Ok(())
}

/// Days in `month` of 2006 (not a leap year).
fn days_in_month(month: u32) -> Option<u32> {
    match month {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => Some(31),
        4 | 6 | 9 | 11 => Some(30),
        2 => Some(28),
        _ => None,
    }
}

fn write_simulation(idf: &mut Idf, spec: &ModelSpec) {
    idf.object("Version", &[("25.2", "Version Identifier")]);
    idf.object(
        "SimulationControl",
        &[
            ("Yes", "Do Zone Sizing Calculation"),
            ("Yes", "Do System Sizing Calculation"),
            ("No", "Do Plant Sizing Calculation"),
            ("No", "Run Simulation for Sizing Periods"),
            ("Yes", "Run Simulation for Weather File Run Periods"),
        ],
    );
    // FullExterior: the merged air-boundary enclosure of plan A is not convex.
    idf.object(
        "Building",
        &[
            (&spec.plan.name, "Name"),
            (&num(spec.plan.north_axis), "North Axis {deg}"),
            ("City", "Terrain"),
            ("0.04", "Loads Convergence Tolerance Value {W}"),
            ("0.4", "Temperature Convergence Tolerance Value {deltaC}"),
            ("FullExterior", "Solar Distribution"),
            ("25", "Maximum Number of Warmup Days"),
            ("6", "Minimum Number of Warmup Days"),
        ],
    );
    idf.object(
        "Timestep",
        &[(
            &spec.timesteps_per_hour.to_string(),
            "Number of Timesteps per Hour",
        )],
    );
    let r = spec.run_period;
    let year = RUN_YEAR.to_string();
    idf.object(
        "RunPeriod",
        &[
            ("Run Period", "Name"),
            (&r.begin_month.to_string(), "Begin Month"),
            (&r.begin_day.to_string(), "Begin Day of Month"),
            (&year, "Begin Year"),
            (&r.end_month.to_string(), "End Month"),
            (&r.end_day.to_string(), "End Day of Month"),
            (&year, "End Year"),
            ("", "Day of Week for Start Day"),
            ("No", "Use Weather File Holidays and Special Days"),
            ("No", "Use Weather File Daylight Saving Period"),
            ("No", "Apply Weekend Holiday Rule"),
            ("Yes", "Use Weather File Rain Indicators"),
            ("Yes", "Use Weather File Snow Indicators"),
        ],
    );
    idf.object(
        "GlobalGeometryRules",
        &[
            ("UpperLeftCorner", "Starting Vertex Position"),
            ("Counterclockwise", "Vertex Entry Direction"),
            // Relative with zero zone origins: the same coordinates, but EnergyPlus ignores
            // the building's north axis under World coordinates.
            ("Relative", "Coordinate System"),
        ],
    );
}

fn write_zone(idf: &mut Idf, plan: &FloorPlan, i: usize) {
    let z = &plan.zones[i];
    let name = zone_name(plan, i);
    idf.object("Zone", &[(name, "Name")]);
    let h = plan.ceiling_height;
    // Seen from below the floor's outward normal points down: clockwise from above.
    let floor = [
        [z.x1, z.y1, 0.0],
        [z.x1, z.y0, 0.0],
        [z.x0, z.y0, 0.0],
        [z.x0, z.y1, 0.0],
    ];
    let ceiling = [
        [z.x0, z.y1, h],
        [z.x0, z.y0, h],
        [z.x1, z.y0, h],
        [z.x1, z.y1, h],
    ];
    surface(
        idf,
        &format!("{name} Floor"),
        "Floor",
        FLOOR,
        name,
        "Adiabatic",
        "",
        &floor,
    );
    surface(
        idf,
        &format!("{name} Ceiling"),
        "Ceiling",
        CEILING,
        name,
        "Adiabatic",
        "",
        &ceiling,
    );
}

/// Interzone pieces are named after both zones and their position, so each side can name
/// the other without a lookup.
fn interzone_name(plan: &FloorPlan, seg: &WallSegment) -> String {
    format!(
        "{} Wall {} {}",
        zone_name(plan, seg.zone),
        facade_letter(seg.facade),
        num(seg.lo)
    )
}

fn facade_letter(f: Facade) -> &'static str {
    match f {
        Facade::North => "N",
        Facade::East => "E",
        Facade::South => "S",
        Facade::West => "W",
    }
}

fn write_interzone_wall(
    idf: &mut Idf,
    plan: &FloorPlan,
    variant: Variant,
    seg: &WallSegment,
    other: usize,
) {
    let mirror = WallSegment {
        zone: other,
        facade: seg.facade.opposite(),
        ..*seg
    };
    let construction = match plan.boundary_kind(variant, seg.zone, other) {
        BoundaryKind::Air => AIR_BOUNDARY,
        // The lower-indexed zone owns the construction's outside-to-inside order.
        BoundaryKind::Solid if seg.zone < other => PARTITION,
        BoundaryKind::Solid => PARTITION_REVERSED,
    };
    let name = interzone_name(plan, seg);
    let vertices = wall_vertices(seg, 0.0, seg.length(), 0.0, plan.ceiling_height);
    let zone = zone_name(plan, seg.zone);
    surface(
        idf,
        &name,
        "Wall",
        construction,
        zone,
        "Surface",
        &interzone_name(plan, &mirror),
        &vertices,
    );
}

fn write_exterior_walls(
    idf: &mut Idf,
    plan: &FloorPlan,
    segments: &[&WallSegment],
) -> Result<(), ModelError> {
    let Some(first) = segments.first() else {
        return Ok(());
    };
    let (zone, facade) = (first.zone, first.facade);
    let strips = match plan.zones[zone].windows.get(facade) {
        Some(w) => window_strips(plan, w, segments, plan.ceiling_height)
            .map_err(|(k, message)| ModelError::Spec {
                field: format!("zones[{zone}].windows.{}{k}", facade.key()),
                message,
            })?
            .into_iter()
            .map(Some)
            .collect(),
        None => vec![None; segments.len()],
    };
    let zname = zone_name(plan, zone);
    for (k, (seg, strip)) in segments.iter().zip(strips).enumerate() {
        let name = format!("{zname} Wall {} Ext {}", facade_letter(facade), k + 1);
        let vertices = wall_vertices(seg, 0.0, seg.length(), 0.0, plan.ceiling_height);
        surface(
            idf,
            &name,
            "Wall",
            EXTERIOR_WALL,
            zname,
            "Outdoors",
            "",
            &vertices,
        );
        if let Some(s) = strip {
            let v = wall_vertices(seg, s.offset, s.offset + s.width, s.sill, s.head);
            let mut fields = vec![
                format!("{name} Window"),
                "Window".into(),
                envelope::WINDOW.into(),
                name.clone(),
                String::new(),
                "autocalculate".into(),
                String::new(),
                "1".into(),
                "4".into(),
            ];
            fields.extend(v.iter().flat_map(|p| p.iter().map(|c| num(*c))));
            idf.list("FenestrationSurface:Detailed", &fields);
        }
    }
    Ok(())
}

/// Vertices of the part of `seg` from `s0` to `s1` along it and `z0` to `z1` up, seen from
/// outside: upper-left first, counter-clockwise.
fn wall_vertices(seg: &WallSegment, s0: f64, s1: f64, z0: f64, z1: f64) -> [[f64; 3]; 4] {
    let (a, b) = seg.ccw_points();
    let len = seg.length();
    let at = |s: f64| {
        [
            a[0] + (b[0] - a[0]) * s / len,
            a[1] + (b[1] - a[1]) * s / len,
        ]
    };
    let (p, q) = (at(s0), at(s1));
    [
        [p[0], p[1], z1],
        [p[0], p[1], z0],
        [q[0], q[1], z0],
        [q[0], q[1], z1],
    ]
}

#[allow(clippy::too_many_arguments)]
fn surface(
    idf: &mut Idf,
    name: &str,
    kind: &str,
    construction: &str,
    zone: &str,
    boundary: &str,
    boundary_object: &str,
    vertices: &[[f64; 3]; 4],
) {
    let exposed = boundary == "Outdoors";
    let mut fields = vec![
        name.to_string(),
        kind.into(),
        construction.into(),
        zone.into(),
        String::new(),
        boundary.into(),
        boundary_object.into(),
        if exposed { "SunExposed" } else { "NoSun" }.into(),
        if exposed { "WindExposed" } else { "NoWind" }.into(),
        "autocalculate".into(),
        "4".into(),
    ];
    fields.extend(vertices.iter().flat_map(|p| p.iter().map(|c| num(*c))));
    idf.list("BuildingSurface:Detailed", &fields);
}

fn write_gains(idf: &mut Idf, plan: &FloorPlan, i: usize) {
    let name = zone_name(plan, i);
    let l = &plan.loads;
    idf.object(
        "People",
        &[
            (&format!("{name} People"), "Name"),
            (name, "Zone or ZoneList or Space or SpaceList Name"),
            (sched::OCCUPANCY, "Number of People Schedule Name"),
            ("People/Area", "Number of People Calculation Method"),
            ("", "Number of People"),
            (&num(l.people_per_area), "People per Floor Area {person/m2}"),
            ("", "Floor Area per Person"),
            ("0.3", "Fraction Radiant"),
            ("autocalculate", "Sensible Heat Fraction"),
            (sched::ACTIVITY, "Activity Level Schedule Name"),
        ],
    );
    idf.object(
        "Lights",
        &[
            (&format!("{name} Lights"), "Name"),
            (name, "Zone or ZoneList or Space or SpaceList Name"),
            (sched::LIGHTS, "Schedule Name"),
            ("Watts/Area", "Design Level Calculation Method"),
            ("", "Lighting Level {W}"),
            (&num(l.lights), "Watts per Floor Area {W/m2}"),
            ("", "Watts per Person"),
            ("0", "Return Air Fraction"),
            ("0.7", "Fraction Radiant"),
            ("0.2", "Fraction Visible"),
        ],
    );
    idf.object(
        "ElectricEquipment",
        &[
            (&format!("{name} Equipment"), "Name"),
            (name, "Zone or ZoneList or Space or SpaceList Name"),
            (sched::EQUIPMENT, "Schedule Name"),
            ("Watts/Area", "Design Level Calculation Method"),
            ("", "Design Level {W}"),
            (&num(l.equipment), "Watts per Floor Area {W/m2}"),
            ("", "Watts per Person"),
            ("0", "Fraction Latent"),
            ("0.5", "Fraction Radiant"),
            ("0", "Fraction Lost"),
        ],
    );
}

/// Name of the thermostat template every zone uses.
pub const THERMOSTAT: &str = "Building Schedule";

fn write_thermostat(idf: &mut Idf) {
    idf.object(
        "HVACTemplate:Thermostat",
        &[
            (THERMOSTAT, "Name"),
            (sched::HEATING_SETPOINTS, "Heating Setpoint Schedule Name"),
            ("", "Constant Heating Setpoint {C}"),
            (sched::COOLING_SETPOINTS, "Cooling Setpoint Schedule Name"),
            ("", "Constant Cooling Setpoint {C}"),
        ],
    );
}

/// Name of the packaged VAV system serving zone `zone`.
pub fn system_name(zone: &str) -> String {
    format!("{zone} PVAV")
}

fn write_hvac(idf: &mut Idf, plan: &FloorPlan, i: usize) {
    let h = &plan.hvac;
    let zone = zone_name(plan, i);
    let system = system_name(zone);
    idf.object(
        "HVACTemplate:System:PackagedVAV",
        &[
            (&system, "Name"),
            (sched::ALWAYS_ON, "System Availability Schedule Name"),
            ("autosize", "Supply Fan Maximum Flow Rate {m3/s}"),
            ("autosize", "Supply Fan Minimum Flow Rate {m3/s}"),
            ("DrawThrough", "Supply Fan Placement"),
            (&num(h.supply_fan_efficiency), "Supply Fan Total Efficiency"),
            (
                &num(h.supply_fan_pressure),
                "Supply Fan Delta Pressure {Pa}",
            ),
            (
                &num(h.supply_fan_motor_efficiency),
                "Supply Fan Motor Efficiency",
            ),
            ("1", "Supply Fan Motor in Air Stream Fraction"),
            ("TwoSpeedDX", "Cooling Coil Type"),
            ("", "Cooling Coil Availability Schedule Name"),
            ("", "Cooling Coil Setpoint Schedule Name"),
            (
                &num(h.supply_air_temperature),
                "Cooling Coil Design Setpoint {C}",
            ),
            ("autosize", "Cooling Coil Gross Rated Total Capacity {W}"),
            ("autosize", "Cooling Coil Gross Rated Sensible Heat Ratio"),
            (&num(h.cooling_cop), "Cooling Coil Gross Rated COP {W/W}"),
            ("Electric", "Heating Coil Type"),
            ("", "Heating Coil Availability Schedule Name"),
            ("", "Heating Coil Setpoint Schedule Name"),
            (
                &num(h.heating_coil_setpoint),
                "Heating Coil Design Setpoint {C}",
            ),
            ("autosize", "Heating Coil Capacity {W}"),
            ("", "Gas Heating Coil Efficiency"),
            ("", "Gas Heating Coil Parasitic Electric Load {W}"),
            ("autosize", "Maximum Outdoor Air Flow Rate {m3/s}"),
            ("autosize", "Minimum Outdoor Air Flow Rate {m3/s}"),
            ("ProportionalMinimum", "Minimum Outdoor Air Control Type"),
            ("", "Minimum Outdoor Air Schedule Name"),
            ("NoEconomizer", "Economizer Type"),
            ("NoLockout", "Economizer Lockout"),
            ("", "Economizer Maximum Limit Dry-Bulb Temperature {C}"),
            ("", "Economizer Maximum Limit Enthalpy {J/kg}"),
            ("", "Economizer Maximum Limit Dewpoint Temperature {C}"),
            ("", "Economizer Minimum Limit Dry-Bulb Temperature {C}"),
            ("", "Supply Plenum Name"),
            ("", "Return Plenum Name"),
            (
                &h.supply_fan_part_load,
                "Supply Fan Part-Load Power Coefficients",
            ),
            // Fans run around the clock: the availability schedule is always on.
            ("StayOff", "Night Cycle Control"),
            ("", "Night Cycle Control Zone Name"),
            ("None", "Heat Recovery Type"),
        ],
    );
    idf.object(
        "HVACTemplate:Zone:VAV:FanPowered",
        &[
            (zone, "Zone Name"),
            (&system, "Template VAV System Name"),
            (THERMOSTAT, "Template Thermostat Name"),
            ("autosize", "Primary Supply Air Maximum Flow Rate {m3/s}"),
            ("", "Zone Heating Sizing Factor"),
            ("", "Zone Cooling Sizing Factor"),
            ("autosize", "Primary Supply Air Minimum Flow Fraction"),
            ("autosize", "Secondary Supply Air Maximum Flow Rate {m3/s}"),
            ("Parallel", "Flow Type"),
            ("autosize", "Parallel Fan On Flow Fraction"),
            ("Flow/Person", "Outdoor Air Method"),
            (
                &num(h.outdoor_air_per_person),
                "Outdoor Air Flow Rate per Person {m3/s}",
            ),
            ("0", "Outdoor Air Flow Rate per Zone Floor Area {m3/s-m2}"),
            ("0", "Outdoor Air Flow Rate per Zone {m3/s}"),
            ("Electric", "Reheat Coil Type"),
            ("", "Reheat Coil Availability Schedule Name"),
            (&num(h.box_fan_efficiency), "Fan Total Efficiency"),
            (&num(h.box_fan_pressure), "Fan Delta Pressure {Pa}"),
            ("0.9", "Fan Motor Efficiency"),
            ("", "Supply Plenum Name"),
            ("", "Return Plenum Name"),
            ("None", "Baseboard Heating Type"),
            ("", "Baseboard Heating Availability Schedule Name"),
            ("autosize", "Baseboard Heating Capacity {W}"),
            (
                "SystemSupplyAirTemperature",
                "Zone Cooling Design Supply Air Temperature Input Method",
            ),
            (
                &num(h.supply_air_temperature),
                "Zone Cooling Design Supply Air Temperature {C}",
            ),
            (
                "11.11",
                "Zone Cooling Design Supply Air Temperature Difference {deltaC}",
            ),
            (
                "SupplyAirTemperature",
                "Zone Heating Design Supply Air Temperature Input Method",
            ),
            (
                &num(h.heating_supply_air_temperature),
                "Zone Heating Design Supply Air Temperature {C}",
            ),
        ],
    );
}

/// Meters written at run-period frequency, so an annual total can be read from the .mtr.
pub const METERS: [&str; 4] = [
    "Electricity:HVAC",
    "Heating:Electricity",
    "Cooling:Electricity",
    "Fans:Electricity",
];

fn write_outputs(idf: &mut Idf) {
    for m in METERS {
        idf.object(
            "Output:Meter",
            &[(m, "Key Name"), ("RunPeriod", "Reporting Frequency")],
        );
    }
    idf.object("Output:VariableDictionary", &[("IDF", "Key Field")]);
    let keep = ["MTR", "ESO", "EIO", "RDD", "MDD", "END"];
    let files = [
        "CSV",
        "MTR",
        "ESO",
        "EIO",
        "Tabular",
        "SQLite",
        "JSON",
        "AUDIT",
        "Space Sizing",
        "Zone Sizing",
        "System Sizing",
        "DXF",
        "BND",
        "RDD",
        "MDD",
        "MTD",
        "END",
        "SHD",
        "DFS",
        "GLHE",
    ];
    let fields: Vec<(String, String)> = files
        .iter()
        .map(|f| {
            (
                if keep.contains(f) { "Yes" } else { "No" }.to_string(),
                format!("Output {f}"),
            )
        })
        .collect();
    let refs: Vec<(&str, &str)> = fields
        .iter()
        .map(|(v, n)| (v.as_str(), n.as_str()))
        .collect();
    idf.object("OutputControl:Files", &refs);
}

/// An IDF being written: objects with one field per line and the field name as a comment.
#[derive(Debug, Default)]
pub(crate) struct Idf {
    text: String,
}

impl Idf {
    /// An object from (value, field name) pairs.
    pub(crate) fn object(&mut self, class: &str, fields: &[(&str, &str)]) {
        let _ = writeln!(self.text, "{class},");
        for (k, (value, note)) in fields.iter().enumerate() {
            let end = if k + 1 == fields.len() { ';' } else { ',' };
            let cell = format!("{value}{end}");
            let _ = writeln!(self.text, "  {cell:<28} !- {note}");
        }
        self.text.push('\n');
    }

    /// An object from bare values (long vertex and schedule lists).
    pub(crate) fn list(&mut self, class: &str, fields: &[String]) {
        let _ = write!(self.text, "{class},\n  ");
        self.text.push_str(&fields.join(",\n  "));
        self.text.push_str(";\n\n");
    }

    /// Verbatim IDF text.
    pub(crate) fn raw(&mut self, text: &str) {
        self.text.push_str(text.trim_end());
        self.text.push_str("\n\n");
    }

    /// A `!` comment line.
    pub(crate) fn comment(&mut self, text: &str) {
        let _ = writeln!(self.text, "! {text}\n");
    }
}

/// A number as IDF text: at most 6 decimals, no trailing zeros, never `-0`.
pub(crate) fn num(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}
