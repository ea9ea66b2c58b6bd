//! Tests of the floor-plan format, its geometry and the IDF writer.

use super::weather::parse_objects;
use super::*;

fn plan_a() -> FloorPlan {
    FloorPlan::builtin("plan-a").unwrap()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-6
}

/// A minimal valid plan with `zones` appended as TOML.
fn plan_text(zones: &str) -> String {
    format!("name = \"t\"\nceiling_height = 3.0\n{zones}")
}

const TWO_ZONES: &str = r#"
[[zones]]
name = "A"
x0 = 0
x1 = 4
y0 = 0
y1 = 3

[[zones]]
name = "B"
x0 = 4
x1 = 10
y0 = 0
y1 = 5
"#;

fn parse_err(text: &str) -> String {
    FloorPlan::parse(text, "bad.toml").unwrap_err().to_string()
}

#[test]
fn shipped_plans_parse_with_their_areas() {
    let a = plan_a();
    assert_eq!(a.zones.len(), 6);
    for (i, z) in a.zones.iter().enumerate() {
        assert!(close(
            a.zone_area(i).unwrap(),
            (z.x1 - z.x0) * (z.y1 - z.y0)
        ));
    }
    assert!(
        (a.total_area() - 931.5).abs() < 1.0,
        "plan A total {}",
        a.total_area()
    );
    let b = FloorPlan::builtin("plan-b").unwrap();
    assert_eq!(b.zones.len(), 6);
    assert!(
        (b.total_area() - 864.0).abs() < 1.0,
        "plan B total {}",
        b.total_area()
    );
    assert_eq!(a.default_variant(), Variant::Open);
    assert!(
        FloorPlan::builtin("plan-z")
            .unwrap_err()
            .to_string()
            .contains("plan-a, plan-b")
    );
}

#[test]
fn plan_a_adjacency() {
    let a = plan_a();
    let adj = a.adjacency();
    let others = |zone: usize, f: Facade| {
        adj.shared_of(zone, f)
            .iter()
            .map(|(_, o)| *o)
            .collect::<Vec<_>>()
    };
    // Zone 3's top edge meets zones 1 and 2; zone 6's west edge meets 5, 3 and 2 (south first).
    assert_eq!(others(2, Facade::North), vec![0, 1]);
    assert_eq!(others(5, Facade::West), vec![4, 2, 1]);
    // Zone 1's bottom edge: the notch part is exterior, the rest faces zone 3.
    let ext: Vec<_> = adj.exterior_of(0, Facade::South).collect();
    assert_eq!(ext.len(), 1);
    assert!(close(ext[0].lo, -0.30) && close(ext[0].hi, 4.57));
    let shared = adj.shared_of(0, Facade::South);
    assert_eq!(shared.len(), 1);
    assert!(close(shared[0].0.lo, 4.57) && close(shared[0].0.hi, 8.23) && shared[0].1 == 2);
    // Zone 3 has one opaque exterior wall, to the notch, and no other.
    let ext3: Vec<_> = adj.exterior.iter().filter(|s| s.zone == 2).collect();
    assert_eq!(ext3.len(), 1);
    assert_eq!(ext3[0].facade, Facade::West);
    assert_eq!(adj.neighbours(2), vec![0, 1, 3, 4, 5]);
    // Zones 1 and 5 do not touch; 1 and 4 are separated by the notch.
    assert!(!adj.neighbours(0).contains(&4) && !adj.neighbours(0).contains(&3));
}

#[test]
fn plan_b_zone_4_east_is_partly_shared() {
    let b = FloorPlan::builtin("plan-b").unwrap();
    let adj = b.adjacency();
    let shared = adj.shared_of(3, Facade::East);
    assert_eq!(shared.len(), 1);
    assert_eq!(shared[0].1, 4);
    assert!(close(shared[0].0.lo, -22.25) && close(shared[0].0.hi, -15.54));
    let ext: Vec<_> = adj.exterior_of(3, Facade::East).collect();
    assert_eq!(ext.len(), 1);
    assert!(close(ext[0].lo, -27.13) && close(ext[0].hi, -22.25));
}

#[test]
fn corner_contact_is_not_adjacency() {
    let text = plan_text(
        "[[zones]]\nname = \"A\"\nx0 = 0\nx1 = 1\ny0 = 0\ny1 = 1\n\
         [[zones]]\nname = \"B\"\nx0 = 1\nx1 = 2\ny0 = 1\ny1 = 2\n",
    );
    let plan = FloorPlan::parse(&text, "corner.toml").unwrap();
    let adj = plan.adjacency();
    assert!(adj.shared.is_empty());
    assert_eq!(adj.exterior.len(), 8);
}

#[test]
fn broken_plans_name_the_field() {
    let overlap = plan_text(&TWO_ZONES.replace("x0 = 4", "x0 = 3"));
    let e = parse_err(&overlap);
    assert!(
        e.contains("bad.toml: zones[1]") && e.contains("overlaps zones[0]"),
        "{e}"
    );

    let swapped = plan_text(&TWO_ZONES.replace("x1 = 10", "x1 = 2"));
    let e = parse_err(&swapped);
    assert!(
        e.contains("bad.toml: zones[1].x1 (2) must be greater than x0 (4)"),
        "{e}"
    );

    let unknown = plan_text(&TWO_ZONES.replace("y1 = 5", "y1 = 5\nheight = 3"));
    let e = parse_err(&unknown);
    assert!(
        e.starts_with("bad.toml:") && e.contains("unknown field `height`"),
        "{e}"
    );

    // Zone A's east wall is entirely shared with B.
    let interior =
        plan_text(&TWO_ZONES.replace("y1 = 3\n", "y1 = 3\nwindows.east = { fraction = 0.4 }\n"));
    let e = parse_err(&interior);
    assert!(
        e.contains("zones[0].windows.east") && e.contains("shared with other zones"),
        "{e}"
    );

    let fraction =
        plan_text(&TWO_ZONES.replace("y1 = 3\n", "y1 = 3\nwindows.west = { fraction = 1.2 }\n"));
    let e = parse_err(&fraction);
    assert!(
        e.contains("zones[0].windows.west.fraction (1.2) must be strictly between 0 and 1"),
        "{e}"
    );

    let too_big =
        plan_text(&TWO_ZONES.replace("y1 = 3\n", "y1 = 3\nwindows.west = { area = 8.0 }\n"));
    let e = parse_err(&too_big);
    assert!(e.contains("zones[0].windows.west.area (8)"), "{e}");

    let twice = plan_text(&TWO_ZONES.replace("name = \"B\"", "name = \"a\""));
    assert!(parse_err(&twice).contains("zones[1].name"));
    let comma = plan_text(&TWO_ZONES.replace("name = \"B\"", "name = \"B,1\""));
    assert!(parse_err(&comma).contains("zones[1].name"));
    assert!(parse_err(&plan_text("zones = []")).contains("zones is empty"));
    let cop = plan_text(&format!("[hvac]\ncooling_cop = 0\n{TWO_ZONES}"));
    assert!(parse_err(&cop).contains("hvac.cooling_cop (0)"));
    let thermostat = plan_text(&format!(
        "[schedules.thermostat]\nunit = \"C\"\n{TWO_ZONES}"
    ));
    assert!(
        parse_err(&thermostat).contains("schedules.thermostat.occupied_heating"),
        "°F values read as °C"
    );
    let preset = plan_text(&format!(
        "[envelope]\nexterior_wall = {{ preset = \"cardboard\" }}\n{TWO_ZONES}"
    ));
    assert!(
        parse_err(&preset).contains("envelope.exterior_wall.preset (\"cardboard\") is unknown")
    );
}

#[test]
fn variant_parses() {
    assert_eq!("open".parse::<Variant>(), Ok(Variant::Open));
    assert_eq!(" Closed".parse::<Variant>(), Ok(Variant::Closed));
    assert!("ajar".parse::<Variant>().is_err());
    assert_eq!(Variant::Closed.to_string(), "closed");
}

fn spec(plan: &FloorPlan, variant: Variant) -> String {
    let weather = Weather::resolve("greenville").unwrap();
    write_idf(&ModelSpec {
        plan,
        variant,
        timesteps_per_hour: 12,
        run_period: RunPeriod {
            begin_month: 1,
            begin_day: 4,
            end_month: 1,
            end_day: 6,
        },
        design_days_idf: weather.design_days_idf().unwrap(),
    })
    .unwrap()
}

fn objects<'a>(all: &'a [Vec<String>], class: &str) -> Vec<&'a Vec<String>> {
    all.iter().filter(|o| o[0] == class).collect()
}

#[test]
fn interzone_surfaces_reference_each_other() {
    for variant in [Variant::Open, Variant::Closed] {
        let text = spec(&plan_a(), variant);
        let all = parse_objects(&text);
        let surfaces = objects(&all, "BuildingSurface:Detailed");
        let by_name = |n: &str| surfaces.iter().find(|s| s[1] == n).copied();
        let mut pairs = 0;
        for s in &surfaces {
            if s[6] == "Surface" {
                let other =
                    by_name(&s[7]).unwrap_or_else(|| panic!("{} points at missing {}", s[1], s[7]));
                assert_eq!(other[7], s[1]);
                assert_ne!(other[4], s[4], "a pair joins two zones");
                let expected = if variant == Variant::Open {
                    "Air Boundary"
                } else {
                    "Interior Partition"
                };
                assert!(
                    s[3].starts_with(expected),
                    "{variant}: {} uses {}",
                    s[1],
                    s[3]
                );
                pairs += 1;
            }
        }
        // 9 shared walls in plan A, two surfaces each.
        assert_eq!(pairs, 18, "{variant}");
        assert_eq!(
            text.contains("Construction:AirBoundary"),
            variant == Variant::Open
        );
        assert_eq!(objects(&all, "HVACTemplate:System:PackagedVAV").len(), 6);
        assert_eq!(objects(&all, "HVACTemplate:Zone:VAV:FanPowered").len(), 6);
        assert!(!text.contains("ZoneInfiltration"));
        assert!(!text.contains("Output:Variable,"));
    }
}

#[test]
fn windows_match_the_glazing_spec() {
    let b = FloorPlan::builtin("plan-b").unwrap();
    let all = parse_objects(&spec(&b, Variant::Open));
    let windows = objects(&all, "FenestrationSurface:Detailed");
    let area = |w: &Vec<String>| {
        let v: Vec<f64> = w[10..22].iter().map(|c| c.parse().unwrap()).collect();
        let width = ((v[6] - v[3]).powi(2) + (v[7] - v[4]).powi(2)).sqrt();
        width * (v[2] - v[5])
    };
    let zone6: f64 = windows
        .iter()
        .filter(|w| w[1].starts_with("Zone 6"))
        .map(|w| area(w))
        .sum();
    assert!(
        (zone6 - (18.7 + 18.7 + 29.4)).abs() < 1e-3,
        "zone 6 glazing {zone6}"
    );
    let total: f64 = windows.iter().map(|w| area(w)).sum();
    assert!((total - 210.5).abs() < 1e-3, "plan B glazing {total}");
    // Plan A: 90 % of each glazed exterior wall.
    let a = plan_a();
    let all = parse_objects(&spec(&a, Variant::Open));
    let wall = |name: &str| {
        objects(&all, "BuildingSurface:Detailed")
            .into_iter()
            .find(|s| s[1] == name)
            .unwrap()
            .clone()
    };
    for w in objects(&all, "FenestrationSurface:Detailed") {
        let base = wall(&w[4]);
        let v: Vec<f64> = base[12..24].iter().map(|c| c.parse().unwrap()).collect();
        let base_area = ((v[6] - v[3]).powi(2) + (v[7] - v[4]).powi(2)).sqrt() * (v[2] - v[5]);
        assert!((area(w) / base_area - 0.9).abs() < 1e-6, "{}", w[1]);
    }
}

#[test]
fn bad_spec_names_the_field() {
    let a = plan_a();
    let mut s = ModelSpec {
        plan: &a,
        variant: Variant::Open,
        timesteps_per_hour: 7,
        run_period: RunPeriod::FULL_YEAR,
        design_days_idf: Weather::resolve("boston")
            .unwrap()
            .design_days_idf()
            .unwrap(),
    };
    assert!(
        write_idf(&s)
            .unwrap_err()
            .to_string()
            .contains("timesteps_per_hour (7)")
    );
    s.timesteps_per_hour = 6;
    s.run_period.end_day = 32;
    assert!(
        write_idf(&s)
            .unwrap_err()
            .to_string()
            .contains("run_period.end_day (32)")
    );
    s.run_period = RunPeriod::FULL_YEAR;
    s.design_days_idf = String::new();
    assert!(
        write_idf(&s)
            .unwrap_err()
            .to_string()
            .contains("design_days_idf")
    );
}

#[test]
fn documented_example_parses() {
    let doc = include_str!("../../../docs/floorplan.md");
    let start = doc
        .find("```toml\n")
        .expect("docs/floorplan.md has a toml example")
        + 8;
    let len = doc[start..].find("```").expect("example is closed");
    let plan = FloorPlan::parse(&doc[start..start + len], "docs/floorplan.md").unwrap();
    assert_eq!(plan.zones.len(), 2);
    assert_eq!(plan.adjacency().shared.len(), 1);
    let text = spec(&plan, Variant::Closed);
    assert!(text.contains("Gypsum 16mm") && text.contains("Stud Cavity"));
    assert_eq!(
        objects(&parse_objects(&text), "FenestrationSurface:Detailed").len(),
        3
    );
}
