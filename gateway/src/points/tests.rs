use super::*;

#[derive(Deserialize)]
struct BacnetSection {
    points: Vec<BacnetPoint>,
}

#[derive(Deserialize)]
struct ModbusSection {
    points: Vec<ModbusPoint>,
}

const VAV_TOML: &str = r#"
[[points]]
name = "ZN-T"
role = "zone_temperature"
object_type = "analog_input"
instance = 1
units = "degrees_fahrenheit"

[[points]]
name = "ZN-RH"
role = "zone_humidity"
object_type = "analogInput"
instance = 2
units = "%RH"

[[points]]
name = "HTG-SP"
role = "heating_setpoint"
object_type = "analog_value"
instance = 10
priority = 12
units = "degF"
default = 68.0

[[points]]
name = "CLG-SP"
role = "cooling_setpoint"
object_type = "AV"
instance = 11
property = "presentValue"
priority = 12
units = "degF"

[[points]]
name = "HB"
role = "heartbeat"
object_type = "binary_value"
instance = 3
"#;

fn bacnet_toml(text: &str) -> Result<PointMap, PointMapError> {
    let section: BacnetSection = toml::from_str(text).expect("the test TOML parses");
    PointMap::bacnet(DeviceKind::Zone, &section.points)
}

fn bacnet_csv(text: &str) -> Result<PointMap, PointMapError> {
    PointMap::from_registry_reader(
        DeviceKind::Zone,
        Protocol::Bacnet,
        text.as_bytes(),
        Some("zone.csv".into()),
    )
}

fn modbus_csv(text: &str) -> Result<PointMap, PointMapError> {
    PointMap::from_registry_reader(
        DeviceKind::Zone,
        Protocol::Modbus,
        text.as_bytes(),
        Some("zone.csv".into()),
    )
}

fn problems(e: &PointMapError) -> String {
    e.to_string()
}

#[test]
fn a_typical_vav_map_in_toml_validates() {
    let map = bacnet_toml(VAV_TOML).expect("the map validates");
    assert_eq!(map.kind(), DeviceKind::Zone);
    assert_eq!(map.protocol(), Protocol::Bacnet);
    assert_eq!(map.points().len(), 5);
    let t = map.get(Role::ZoneTemperature).expect("mapped");
    assert_eq!(t.units, Units::DegreesFahrenheit);
    assert!(!t.writable);
    let c = map.get(Role::CoolingSetpoint).expect("mapped");
    assert!(c.writable);
    assert_eq!(
        c.bacnet(),
        Some(&BacnetAddress {
            object_type: ObjectType::AnalogValue,
            instance: 11,
            property: PropertyId::PRESENT_VALUE,
            priority: Some(12),
        })
    );
    let hb = map.get(Role::Heartbeat).expect("mapped");
    assert_eq!(hb.units, Units::NoUnits);
    assert!(hb.writable);
}

#[test]
fn a_volttron_style_bacnet_registry_validates() {
    let csv = "\
Reference Point Name,Volttron Point Name,Role,Units,Unit Details,BACnet Object Type,Property,Writable,Index,Write Priority,Notes
ZN-T,ZoneTemperature,zone_temperature,degreesFahrenheit,-50.00 to 250.00,analogInput,presentValue,FALSE,1,,Space temperature
HTG-SP,HeatingSetpoint,heating_setpoint,degreesFahrenheit,,analogValue,presentValue,TRUE,10,12,
CLG-SP,CoolingSetpoint,cooling_setpoint,degreesFahrenheit,,analogValue,85,TRUE,11,12,
# a comment line is skipped
";
    let map = bacnet_csv(csv).expect("the registry validates");
    assert_eq!(map.points().len(), 3);
    assert_eq!(
        map.get(Role::CoolingSetpoint)
            .and_then(|p| p.bacnet())
            .map(|a| a.property),
        Some(PropertyId::PRESENT_VALUE)
    );
    assert_eq!(
        map.get(Role::ZoneTemperature).map(|p| p.name.as_str()),
        Some("ZoneTemperature")
    );
}

#[test]
fn a_modbus_registry_validates_with_its_defaults() {
    let csv = "\
Point Name,Role,Register Type,Address,Data Type,Word Order,Scale,Offset,Units,Writable,Default Value,Release Raw,Sentinels
temp,zone_temperature,input_register,0,int16,,0.1,,°C,false,,,0x7FFF
rh,zone_humidity,ir,1,uint16,,0.1,,%RH,,,,
power,power,input,2,float32,CDAB,,,kW,,,,
heat,heating_setpoint,holding,10,int16,,0.1,,degC,true,20.0,,
cool,cooling_setpoint,holding,11,int16,,0.1,,degC,true,,0x8000,
hb,heartbeat,coil,0,,,,,,true,,,
";
    let map = modbus_csv(csv).expect("the registry validates");
    let t = map
        .get(Role::ZoneTemperature)
        .and_then(|p| p.modbus())
        .expect("mapped");
    assert_eq!(
        (t.register, t.address, t.data_type),
        (RegisterKind::Input, 0, DataType::I16)
    );
    assert_eq!(t.scale, 0.1);
    assert_eq!(t.sentinels, vec![0x7FFF]);
    let rh = map
        .get(Role::ZoneHumidity)
        .and_then(|p| p.modbus())
        .expect("mapped");
    assert_eq!(rh.sentinels, vec![0xFFFF], "a u16's usual sentinel");
    let p = map
        .get(Role::Power)
        .and_then(|p| p.modbus())
        .expect("mapped");
    assert_eq!(p.word_order, WordOrder::Cdab);
    let cool = map
        .get(Role::CoolingSetpoint)
        .and_then(|p| p.modbus())
        .expect("mapped");
    assert_eq!(
        cool.release_raw,
        Some(-0x8000),
        "0x8000 is an i16 register's -32768"
    );
    let hb = map
        .get(Role::Heartbeat)
        .and_then(|p| p.modbus())
        .expect("mapped");
    assert_eq!(hb.data_type, DataType::Bool);
}

#[test]
fn a_writable_role_on_an_input_register_is_refused_naming_line_and_column() {
    let csv = "\
Point Name,Role,Register Type,Address,Data Type,Units,Default Value
temp,zone_temperature,input,0,i16,degC,
heat,heating_setpoint,input,10,i16,degC,20
cool,cooling_setpoint,holding,11,i16,degC,24
";
    let e = modbus_csv(csv).expect_err("an input register cannot be written");
    assert_eq!(e.problems.len(), 1, "{e}");
    let p = &e.problems[0];
    assert_eq!(p.at, At::Line(3));
    assert_eq!(p.point.as_deref(), Some("heat"));
    assert_eq!(p.field.as_deref(), Some("`Register Type`"));
    assert!(p.message.contains("input registers are read-only"), "{e}");
    assert!(
        problems(&e).starts_with("point map zone.csv: line 3 (\"heat\"), `Register Type`"),
        "{e}"
    );
}

#[test]
fn a_priority_outside_1_to_16_and_reserved_ones_are_refused() {
    for (priority, words) in [
        ("17", "outside 1–16"),
        ("0", "outside 1–16"),
        ("1", "life-safety"),
        ("6", "minimum on/off"),
    ] {
        let text = VAV_TOML.replacen("priority = 12", &format!("priority = {priority}"), 1);
        let e = bacnet_toml(&text).expect_err("refused");
        let p = &e.problems[0];
        assert_eq!(
            (p.at.clone(), p.field.as_deref()),
            (At::Index(2), Some("`priority`")),
            "{e}"
        );
        assert!(p.message.contains(words), "{priority}: {e}");
    }
}

#[test]
fn a_set_point_without_a_priority_is_refused() {
    let text = VAV_TOML.replacen("priority = 12\n", "", 1);
    let e = bacnet_toml(&text).expect_err("refused");
    assert!(
        problems(&e).contains("points[2] (\"HTG-SP\"), `priority`: the gateway writes"),
        "{e}"
    );
}

#[test]
fn a_missing_zone_temperature_and_a_lone_set_point_are_refused() {
    let csv = "\
Point Name,Role,BACnet Object Type,Index,Write Priority,Units
HTG-SP,heating_setpoint,analogValue,10,12,degF
";
    let e = bacnet_csv(csv).expect_err("refused");
    let text = problems(&e);
    assert!(text.contains("no zone_temperature point"), "{text}");
    assert!(
        text.contains("a heating_setpoint point without a cooling_setpoint point"),
        "{text}"
    );
}

#[test]
fn duplicate_roles_and_names_name_both_places() {
    let csv = "\
Point Name,Role,BACnet Object Type,Index,Write Priority,Units
T1,zone_temperature,analogInput,1,,degF
T2,zone_temperature,analogInput,2,,degF
HTG,heating_setpoint,analogValue,10,12,degF
CLG,cooling_setpoint,analogValue,11,12,degF
HTG,zone_humidity,analogInput,3,,%RH
";
    let e = bacnet_csv(csv).expect_err("refused");
    let text = problems(&e);
    assert!(
        text.contains("line 3 (\"T2\"), `Role`: zone_temperature is already mapped by line 2"),
        "{text}"
    );
    assert!(
        text.contains("line 6 (\"HTG\"), `Point Name`: the name is already used by line 4"),
        "{text}"
    );
}

#[test]
fn units_of_the_wrong_quantity_or_missing_units_are_refused() {
    let text = VAV_TOML.replacen("units = \"%RH\"", "units = \"degF\"", 1);
    let e = bacnet_toml(&text).expect_err("refused");
    assert!(
        problems(&e).contains("°F does not measure what the zone_humidity point carries"),
        "{e}"
    );
    let text = VAV_TOML.replacen("units = \"%RH\"\n", "", 1);
    let e = bacnet_toml(&text).expect_err("refused");
    assert!(
        problems(&e).contains("the zone_humidity point needs its units"),
        "{e}"
    );
}

#[test]
fn a_default_outside_the_safe_band_is_refused() {
    let text = VAV_TOML.replacen("default = 68.0", "default = 95.0", 1);
    let e = bacnet_toml(&text).expect_err("refused");
    assert!(problems(&e).contains("outside the safe band"), "{e}");
}

#[test]
fn a_modbus_set_point_needs_a_way_to_revert() {
    let text = r#"
[[points]]
name = "t"
role = "zone_temperature"
register = "input"
address = 0
data_type = "i16"
units = "degC"

[[points]]
name = "h"
role = "heating_setpoint"
register = "holding"
address = 1
data_type = "i16"
units = "degC"

[[points]]
name = "c"
role = "cooling_setpoint"
register = "holding"
address = 1
data_type = "i16"
units = "degC"
default = 24.0
"#;
    let section: ModbusSection = toml::from_str(text).expect("parses");
    let e = PointMap::modbus(DeviceKind::Zone, &section.points).expect_err("refused");
    let text = problems(&e);
    assert!(
        text.contains("points[1] (\"h\"), `default`: Modbus has no relinquish"),
        "{text}"
    );
    // The error on "h" drops it, so the overlap with "c" is not reported with it.
    assert_eq!(e.problems.len(), 1, "{text}");
}

#[test]
fn overlapping_registers_are_refused() {
    let text = r#"
[[points]]
name = "t"
role = "zone_temperature"
register = "input"
address = 0
data_type = "f32"
units = "degC"

[[points]]
name = "rh"
role = "zone_humidity"
register = "input"
address = 1
data_type = "u16"
units = "%RH"

[[points]]
name = "occ"
role = "occupied_mode"
register = "coil"
address = 0
default = 1
"#;
    let section: ModbusSection = toml::from_str(text).expect("parses");
    let e = PointMap::modbus(DeviceKind::Zone, &section.points).expect_err("refused");
    assert!(
        problems(&e).contains("points[1] (\"rh\"), `address`: overlaps points[0] (\"t\")"),
        "{e}"
    );
}

#[test]
fn a_cell_that_does_not_parse_names_its_line_and_column() {
    let csv = "\
Point Name,Role,Register Type,Address,Data Type,Units
temp,zone_temperature,input,zero,i16,degC
";
    let e = modbus_csv(csv).expect_err("refused");
    let p = &e.problems[0];
    assert_eq!(
        (p.at.clone(), p.field.as_deref()),
        (At::Line(2), Some("`Address`")),
        "{e}"
    );
    assert_eq!(p.point.as_deref(), Some("temp"));
}

#[test]
fn an_unknown_column_is_refused() {
    let csv = "\
Point Name,Role,Register Type,Address,Data Type,Units,Transform
temp,zone_temperature,input,0,i16,degC,scale(0.1)
";
    let e = modbus_csv(csv).expect_err("refused");
    assert!(problems(&e).contains("unknown field `Transform`"), "{e}");
}

#[test]
fn site_and_zone_roles_stay_on_their_devices() {
    let text = VAV_TOML.to_string()
        + r#"
[[points]]
name = "OAT"
role = "outdoor_temperature"
object_type = "analog_input"
instance = 9
units = "degF"
"#;
    let e = bacnet_toml(&text).expect_err("refused");
    assert!(
        problems(&e).contains("outdoor_temperature is a site role; this is a zone device's map"),
        "{e}"
    );
}

#[test]
fn a_writable_flag_that_contradicts_the_role_is_refused() {
    let text = VAV_TOML.replacen(
        "units = \"degrees_fahrenheit\"",
        "units = \"degrees_fahrenheit\"\nwritable = true",
        1,
    );
    let e = bacnet_toml(&text).expect_err("refused");
    assert!(
        problems(&e).contains("the gateway never writes the zone_temperature point"),
        "{e}"
    );
}

#[test]
fn property_names_parse_in_every_spelling() {
    for s in ["present_value", "presentValue", "present-value", "85"] {
        assert_eq!(PropertyId::parse(s), Some(PropertyId::PRESENT_VALUE), "{s}");
    }
    assert_eq!(
        PropertyId::parse("relinquishDefault"),
        Some(PropertyId::RELINQUISH_DEFAULT)
    );
    assert_eq!(PropertyId::parse("no_such_property"), None);
}

#[test]
fn every_emulator_map_validates() {
    use crate::emulator::{
        site_bacnet_points, site_modbus_points, zone_bacnet_points, zone_modbus_points,
    };
    PointMap::bacnet(DeviceKind::Zone, &zone_bacnet_points(12)).expect("zone BACnet map");
    PointMap::modbus(DeviceKind::Zone, &zone_modbus_points()).expect("zone Modbus map");
    PointMap::bacnet(DeviceKind::Site, &site_bacnet_points()).expect("site BACnet map");
    PointMap::modbus(DeviceKind::Site, &site_modbus_points()).expect("site Modbus map");
}
