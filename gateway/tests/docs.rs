//! The point maps shown in docs/gateways.md validate, and its sample error is what validation
//! says.

use std::path::Path;

use serde::Deserialize;
use vavswarm_gateway::config::DeviceConfig;
use vavswarm_gateway::points::{DeviceKind, PointMap, Protocol};

fn doc() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/gateways.md");
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

/// The fenced blocks of a language, in order.
fn blocks(text: &str, lang: &str) -> Vec<String> {
    let fence = format!("```{lang}\n");
    text.split(&fence)
        .skip(1)
        .filter_map(|rest| rest.split_once("```").map(|(b, _)| b.to_string()))
        .collect()
}

#[derive(Deserialize)]
struct Swarm {
    zones: Zones,
}

#[derive(Deserialize)]
struct Zones {
    devices: Vec<DeviceConfig>,
}

#[test]
fn the_documented_registries_and_inline_points_validate() {
    let text = doc();
    let csvs = blocks(&text, "csv");
    assert_eq!(csvs.len(), 2, "a BACnet and a Modbus registry");
    for csv in &csvs {
        let protocol = if csv.contains("BACnet Object Type") {
            Protocol::Bacnet
        } else {
            Protocol::Modbus
        };
        PointMap::from_registry_reader(
            DeviceKind::Zone,
            protocol,
            csv.as_bytes(),
            Some("docs".into()),
        )
        .unwrap_or_else(|e| panic!("{e}\n{csv}"));
    }
    let inline: Vec<String> = blocks(&text, "toml")
        .into_iter()
        .filter(|b| b.contains("\n[[zones.devices.points]]") && !b.contains("registry ="))
        .collect();
    assert_eq!(inline.len(), 1);
    let swarm: Swarm = toml::from_str(&inline[0]).expect("the inline points parse");
    assert_eq!(swarm.zones.devices.len(), 1);
    swarm.zones.devices[0]
        .point_map(DeviceKind::Zone, Path::new("."))
        .expect("the inline points validate");
}

#[test]
fn the_documented_error_is_what_validation_says() {
    let text = doc();
    let shown = blocks(&text, "text")
        .into_iter()
        .find(|b| b.starts_with("point map"))
        .expect("a sample error");
    let csv = "\
Point Name,Role,Register Type,Address,Data Type,Units,Default Value
ZoneTemp,zone_temperature,input,0,i16,degF,
HeatingSetpoint,heating_setpoint,input,10,i16,degF,68
CoolingSetpoint,cooling_setpoint,holding,11,i16,degF,76
ZoneTemp2,zone_temperature,input,1,i16,degF,
";
    let e = PointMap::from_registry_reader(
        DeviceKind::Zone,
        Protocol::Modbus,
        csv.as_bytes(),
        Some("zone-1.csv".into()),
    )
    .expect_err("two problems");
    assert_eq!(
        e.to_string(),
        shown.trim_end(),
        "docs/gateways.md shows a different message"
    );
}
