//! Zones and their surfaces: adiabatic floor and ceiling, interzone wall pairs, exterior walls
//! with their windows.

use super::envelope::{
    self, AIR_BOUNDARY, CEILING, EXTERIOR_WALL, FLOOR, PARTITION, PARTITION_REVERSED,
};
use super::error::ModelError;
use super::floorplan::{BoundaryKind, FloorPlan, Variant};
use super::geometry::{Facade, WallSegment, window_strips};
use super::names::zone_name;
use super::text::{Idf, num};

pub(crate) fn write_zone(idf: &mut Idf, plan: &FloorPlan, i: usize) {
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

pub(crate) fn write_interzone_wall(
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

pub(crate) fn write_exterior_walls(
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
