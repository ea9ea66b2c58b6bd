//! Writes the EnergyPlus 25.2 input (IDF text, with HVACTemplate objects) for a floor plan.

use super::error::ModelError;
use super::floorplan::{BoundaryKind, FloorPlan, Variant};
use super::geometry::{Facade, WallSegment};
use super::hvac::{write_hvac, write_thermostat};
use super::names::zone_name;
use super::schedules::{self as sched, constant};
use super::surfaces::{write_exterior_walls, write_interzone_wall, write_zone};
use super::text::{Idf, num};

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
    Ok(idf.into_text())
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
            ("Suburbs", "Terrain"),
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

/// Meters written at run-period frequency, so an annual total can be read from the .mtr:
/// the ones the plant reads every step.
pub use crate::energyplus::METERS;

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
