use super::*;
use crate::points::{BacnetAddress, ModbusAddress, PropertyId, RegisterKind};

fn modbus(role: Role, data_type: DataType, order: WordOrder, scale: f64, units: Units) -> Point {
    Point {
        name: "p".into(),
        role,
        units,
        writable: role.is_command(),
        default: None,
        address: PointAddress::Modbus(ModbusAddress {
            register: if role.is_command() {
                RegisterKind::Holding
            } else {
                RegisterKind::Input
            },
            address: 0,
            data_type,
            word_order: order,
            scale,
            offset: 0.0,
            release_raw: None,
            sentinels: data_type.default_sentinels().to_vec(),
        }),
    }
}

fn bacnet(role: Role, object_type: ObjectType, units: Units) -> Point {
    Point {
        name: "p".into(),
        role,
        units,
        writable: role.is_command(),
        default: None,
        address: PointAddress::Bacnet(BacnetAddress {
            object_type,
            instance: 1,
            property: PropertyId::PRESENT_VALUE,
            priority: Some(12),
        }),
    }
}

fn words(w: &[u16]) -> RawValue {
    RawValue::Words(w.to_vec())
}

fn reason(r: Result<f64, Rejection>) -> RejectReason {
    r.expect_err("rejected").reason()
}

#[test]
fn a_float_decodes_the_same_in_every_word_order() {
    // 22.5f32 = 0x41B4_0000.
    for (order, w) in [
        (WordOrder::Abcd, [0x41B4, 0x0000]),
        (WordOrder::Cdab, [0x0000, 0x41B4]),
        (WordOrder::Badc, [0xB441, 0x0000]),
        (WordOrder::Dcba, [0x0000, 0xB441]),
    ] {
        let p = modbus(
            Role::ZoneTemperature,
            DataType::F32,
            order,
            1.0,
            Units::DegreesCelsius,
        );
        assert_eq!(decode(&p, &words(&w)), Ok(22.5), "{order:?}");
        assert_eq!(encode(&p, 22.5), Ok(words(&w)), "{order:?}");
    }
}

#[test]
fn wide_integers_and_doubles_follow_the_word_order() {
    let p = modbus(
        Role::EnergyMeter,
        DataType::U32,
        WordOrder::Cdab,
        1.0,
        Units::WattHours,
    );
    // 0x0001_0002 Wh, low word first.
    assert_eq!(decode(&p, &words(&[0x0002, 0x0001])), Ok(65_538.0 * 3600.0));
    let p = modbus(
        Role::Clock,
        DataType::F64,
        WordOrder::Abcd,
        1.0,
        Units::Hours,
    );
    let bits = 4380.25f64.to_bits();
    let w = [
        (bits >> 48) as u16,
        (bits >> 32) as u16,
        (bits >> 16) as u16,
        bits as u16,
    ];
    assert_eq!(decode(&p, &words(&w)), Ok(4380.25));
    assert_eq!(encode(&p, 4380.25), Ok(words(&w)));
    let p = modbus(
        Role::Status,
        DataType::I32,
        WordOrder::Abcd,
        1.0,
        Units::NoUnits,
    );
    assert_eq!(decode(&p, &words(&[0xFFFF, 0xFFFE])), Ok(-2.0));
}

#[test]
fn scale_offset_and_units_give_wire_units() {
    let p = modbus(
        Role::ZoneTemperature,
        DataType::I16,
        WordOrder::Abcd,
        0.1,
        Units::DegreesFahrenheit,
    );
    let c = decode(&p, &words(&[720])).expect("72.0 °F");
    assert!((c - 22.222_222).abs() < 1e-5, "{c}");
    let mut p = modbus(
        Role::Power,
        DataType::U16,
        WordOrder::Abcd,
        0.5,
        Units::Kilowatts,
    );
    if let PointAddress::Modbus(m) = &mut p.address {
        m.offset = 1.0;
    }
    assert_eq!(decode(&p, &words(&[4])), Ok(3000.0), "(4 × 0.5 + 1) kW");
    let p = modbus(
        Role::ZoneHumidity,
        DataType::U16,
        WordOrder::Abcd,
        0.001,
        Units::Ratio,
    );
    assert_eq!(decode(&p, &words(&[450])), Ok(45.0));
}

#[test]
fn sentinels_are_rejected() {
    let p = modbus(
        Role::ZoneTemperature,
        DataType::I16,
        WordOrder::Abcd,
        0.01,
        Units::DegreesCelsius,
    );
    assert_eq!(
        reason(decode(&p, &words(&[0x8000]))),
        RejectReason::Sentinel
    );
    // 0x7FFF is a plain value unless the point says otherwise: 327.67 °C, out of range.
    assert_eq!(
        reason(decode(&p, &words(&[0x7FFF]))),
        RejectReason::OutOfRange
    );
    let mut q = p.clone();
    if let PointAddress::Modbus(m) = &mut q.address {
        m.sentinels = vec![0x7FFF];
    }
    assert_eq!(
        reason(decode(&q, &words(&[0x7FFF]))),
        RejectReason::Sentinel
    );
    let p = modbus(
        Role::ZoneHumidity,
        DataType::U16,
        WordOrder::Abcd,
        0.01,
        Units::PercentRelativeHumidity,
    );
    assert_eq!(
        reason(decode(&p, &words(&[0xFFFF]))),
        RejectReason::Sentinel
    );
    let b = bacnet(
        Role::ZoneTemperature,
        ObjectType::AnalogInput,
        Units::DegreesCelsius,
    );
    assert_eq!(
        reason(decode(&b, &BacnetValue::Null.into())),
        RejectReason::Sentinel
    );
}

#[test]
fn nan_and_infinities_are_rejected() {
    let p = modbus(
        Role::ZoneTemperature,
        DataType::F32,
        WordOrder::Abcd,
        1.0,
        Units::DegreesCelsius,
    );
    assert_eq!(
        reason(decode(&p, &words(&[0x7FC0, 0x0000]))),
        RejectReason::NotANumber
    );
    assert_eq!(
        reason(decode(&p, &words(&[0x7F80, 0x0000]))),
        RejectReason::NotANumber
    );
    let b = bacnet(
        Role::ZoneTemperature,
        ObjectType::AnalogInput,
        Units::DegreesCelsius,
    );
    assert_eq!(
        reason(decode(&b, &BacnetValue::Real(f32::NAN).into())),
        RejectReason::NotANumber
    );
    assert_eq!(
        reason(decode(&b, &BacnetValue::Double(f64::NEG_INFINITY).into())),
        RejectReason::NotANumber
    );
}

#[test]
fn a_fahrenheit_reading_on_a_celsius_point_is_wrong_units() {
    let b = bacnet(
        Role::ZoneTemperature,
        ObjectType::AnalogInput,
        Units::DegreesCelsius,
    );
    let e = decode(&b, &BacnetValue::Real(72.0).into()).expect_err("72 °C is no office");
    assert_eq!(e.reason(), RejectReason::WrongUnits);
    assert!(
        matches!(
            e,
            Rejection::WrongUnits {
                looks_like: Units::DegreesFahrenheit,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(
        reason(decode(&b, &BacnetValue::Real(500.0).into())),
        RejectReason::OutOfRange
    );
    assert_eq!(decode(&b, &BacnetValue::Real(22.5).into()), Ok(22.5));
    // And the other way: a °C reading on a °F point reads as -5 °C.
    let f = bacnet(
        Role::ZoneTemperature,
        ObjectType::AnalogInput,
        Units::DegreesFahrenheit,
    );
    assert_eq!(
        reason(decode(&f, &BacnetValue::Real(22.5).into())),
        RejectReason::WrongUnits
    );
}

#[test]
fn the_wrong_shape_is_rejected() {
    let p = modbus(
        Role::ZoneTemperature,
        DataType::F32,
        WordOrder::Abcd,
        1.0,
        Units::DegreesCelsius,
    );
    assert_eq!(
        reason(decode(&p, &words(&[0x41B4]))),
        RejectReason::WrongType
    );
    assert_eq!(
        reason(decode(&p, &RawValue::Bit(true))),
        RejectReason::WrongType
    );
    assert_eq!(
        reason(decode(&p, &BacnetValue::Real(1.0).into())),
        RejectReason::WrongType
    );
    let b = bacnet(
        Role::ZoneTemperature,
        ObjectType::AnalogInput,
        Units::DegreesCelsius,
    );
    assert_eq!(
        reason(decode(
            &b,
            &BacnetValue::Other("a character string".into()).into()
        )),
        RejectReason::WrongType
    );
    assert_eq!(reason(decode(&b, &words(&[1]))), RejectReason::WrongType);
}

#[test]
fn encoding_refuses_what_does_not_fit_or_reads_as_no_value() {
    let p = modbus(
        Role::HeatingSetpoint,
        DataType::I16,
        WordOrder::Abcd,
        0.01,
        Units::DegreesCelsius,
    );
    assert_eq!(encode(&p, 21.0), Ok(words(&[2100])));
    assert!(matches!(
        encode(&p, 400.0),
        Err(EncodeError::DoesNotFit { .. })
    ));
    assert!(matches!(
        encode(&p, -327.68),
        Err(EncodeError::IsSentinel { raw: -32768, .. })
    ));
    assert!(matches!(
        encode(&p, f64::NAN),
        Err(EncodeError::NotFinite(_))
    ));
    let b = bacnet(
        Role::HeatingSetpoint,
        ObjectType::AnalogValue,
        Units::DegreesFahrenheit,
    );
    assert_eq!(encode(&b, 20.0), Ok(BacnetValue::Real(68.0).into()));
    let hb = bacnet(Role::Heartbeat, ObjectType::BinaryValue, Units::NoUnits);
    assert_eq!(encode(&hb, 1.0), Ok(BacnetValue::Enumerated(1).into()));
    let mut coil = modbus(
        Role::Heartbeat,
        DataType::Bool,
        WordOrder::Abcd,
        1.0,
        Units::NoUnits,
    );
    if let PointAddress::Modbus(m) = &mut coil.address {
        m.register = RegisterKind::Coil;
    }
    assert_eq!(encode(&coil, 1.0), Ok(RawValue::Bit(true)));
    assert_eq!(decode(&coil, &RawValue::Bit(true)), Ok(1.0));
}

#[test]
fn devices_show_no_value_as_their_sentinel() {
    let p = modbus(
        Role::ZoneTemperature,
        DataType::I16,
        WordOrder::Abcd,
        0.01,
        Units::DegreesCelsius,
    );
    assert_eq!(device_raw(&p, None), words(&[0x8000]));
    assert_eq!(device_raw(&p, Some(f64::NAN)), words(&[0x8000]));
    assert_eq!(device_raw(&p, Some(1e9)), words(&[0x7FFF]), "saturated");
    let f = modbus(
        Role::ZoneTemperature,
        DataType::F32,
        WordOrder::Abcd,
        1.0,
        Units::DegreesCelsius,
    );
    assert_eq!(
        reason(decode(&f, &device_raw(&f, None))),
        RejectReason::NotANumber
    );
    let b = bacnet(
        Role::ZoneTemperature,
        ObjectType::AnalogInput,
        Units::DegreesCelsius,
    );
    assert_eq!(device_raw(&b, None), BacnetValue::Null.into());
}

#[test]
fn no_register_pattern_makes_decoding_panic() {
    // Every data type and order over a spread of 16-bit patterns, incl. every sentinel.
    let patterns: Vec<u16> = (0..=u16::MAX)
        .step_by(257)
        .chain([0x7FFF, 0x8000, 0xFFFF, 0x7FC0, 0x7F80])
        .collect();
    for data_type in [
        DataType::U16,
        DataType::I16,
        DataType::U32,
        DataType::I32,
        DataType::F32,
        DataType::U64,
        DataType::I64,
        DataType::F64,
        DataType::Bool,
    ] {
        for order in [
            WordOrder::Abcd,
            WordOrder::Cdab,
            WordOrder::Badc,
            WordOrder::Dcba,
        ] {
            let p = modbus(
                Role::ZoneTemperature,
                data_type,
                order,
                0.01,
                Units::DegreesCelsius,
            );
            for (i, &a) in patterns.iter().enumerate() {
                let b = patterns[(i * 7 + 3) % patterns.len()];
                for n in 0..=5 {
                    let w: Vec<u16> = (0..n).map(|k| if k % 2 == 0 { a } else { b }).collect();
                    if let Ok(v) = decode(&p, &RawValue::Words(w)) {
                        assert!((0.0..=50.0).contains(&v), "{v}");
                    }
                }
            }
        }
    }
}

#[test]
fn rejections_are_counted_by_reason() {
    let mut c = RejectCounts::default();
    c.add(RejectReason::Sentinel);
    c.add(RejectReason::Sentinel);
    c.add(RejectReason::DeviceError);
    assert_eq!((c.sentinel, c.device_error, c.total()), (2, 1, 3));
    assert_eq!(c.get(RejectReason::Sentinel), 2);
    let json = serde_json::to_value(c).expect("serialises");
    assert_eq!(json["sentinel"], 2);
}
