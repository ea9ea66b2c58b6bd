//! Raw device values ↔ engineering values in the wire contract's units, with validation.
//!
//! [`decode`] turns what a device answered into °C, %RH, W, J or hours, or a [`Rejection`]
//! saying why the value must not be passed on; [`RejectCounts`] counts them by reason.
//! [`encode`] turns a command into what the device takes. Nothing here panics on any input.

use serde::{Deserialize, Serialize};

use crate::points::{DataType, ObjectType, Point, PointAddress, Role, Units, WordOrder};

/// A BACnet application value as a device answered it.
#[derive(Debug, Clone, PartialEq)]
pub enum BacnetValue {
    /// NULL (a relinquished priority slot, or "no value").
    Null,
    /// BOOLEAN.
    Boolean(bool),
    /// Unsigned.
    Unsigned(u64),
    /// Signed.
    Signed(i64),
    /// REAL.
    Real(f32),
    /// Double.
    Double(f64),
    /// ENUMERATED (binary present values: 0 inactive, 1 active).
    Enumerated(u32),
    /// Any other datatype, by name.
    Other(String),
}

/// A value as a device holds it, before decoding.
#[derive(Debug, Clone, PartialEq)]
pub enum RawValue {
    /// Modbus registers, in address order.
    Words(Vec<u16>),
    /// A Modbus coil or discrete input.
    Bit(bool),
    /// A BACnet value.
    Bacnet(BacnetValue),
}

/// Why a reading was not passed on (the counting key of [`Rejection`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RejectReason {
    /// NaN or an infinity.
    NotANumber,
    /// Outside the role's plausible range.
    OutOfRange,
    /// Outside the range, but inside it in other units of the same quantity.
    WrongUnits,
    /// A raw value that means "no value" (0xFFFF, 0x8000, BACnet NULL...).
    Sentinel,
    /// A value of the wrong shape (datatype, register count).
    WrongType,
    /// The device answered with an error (Modbus exception, BACnet error/reject/abort).
    DeviceError,
}

/// A reading that must not be passed on, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rejection {
    /// NaN or an infinity.
    #[error("not a finite number")]
    NotANumber,
    /// Outside the role's range.
    #[error(
        "{value} {units} is outside the plausible range of the {role} role ({low}–{high} {wire})"
    )]
    OutOfRange {
        /// The role.
        role: Role,
        /// The value, in the point's units.
        value: f64,
        /// The point's units.
        units: Units,
        /// The range's low end, wire units.
        low: f64,
        /// The range's high end, wire units.
        high: f64,
        /// The wire units.
        wire: Units,
    },
    /// Looks like a value in other units.
    #[error(
        "{value} on a point declared {declared} is implausible for the {role} role; it looks like {looks_like}: check the point's units"
    )]
    WrongUnits {
        /// The role.
        role: Role,
        /// The value, in the declared units.
        value: f64,
        /// The point's declared units.
        declared: Units,
        /// Units in which the value would be plausible.
        looks_like: Units,
    },
    /// A "no value" raw value.
    #[error("the device has no value (raw {raw})")]
    Sentinel {
        /// The raw value (BACnet NULL is shown as "null").
        raw: String,
    },
    /// The wrong shape of value.
    #[error("expected {expected}, got {got}")]
    WrongType {
        /// What the point needs.
        expected: String,
        /// What came.
        got: String,
    },
    /// The device answered with an error.
    #[error("the device answered with an error: {0}")]
    DeviceError(String),
}

impl Rejection {
    /// The counting key.
    pub fn reason(&self) -> RejectReason {
        match self {
            Rejection::NotANumber => RejectReason::NotANumber,
            Rejection::OutOfRange { .. } => RejectReason::OutOfRange,
            Rejection::WrongUnits { .. } => RejectReason::WrongUnits,
            Rejection::Sentinel { .. } => RejectReason::Sentinel,
            Rejection::WrongType { .. } => RejectReason::WrongType,
            Rejection::DeviceError(_) => RejectReason::DeviceError,
        }
    }
}

/// Rejected readings, counted by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RejectCounts {
    /// NaN or infinite.
    pub not_a_number: u64,
    /// Outside the role's range.
    pub out_of_range: u64,
    /// Plausible only in other units.
    pub wrong_units: u64,
    /// "No value" sentinels.
    pub sentinel: u64,
    /// Wrong datatype or size.
    pub wrong_type: u64,
    /// Error replies.
    pub device_error: u64,
}

impl RejectCounts {
    /// Counts one rejection.
    pub fn add(&mut self, reason: RejectReason) {
        let slot = match reason {
            RejectReason::NotANumber => &mut self.not_a_number,
            RejectReason::OutOfRange => &mut self.out_of_range,
            RejectReason::WrongUnits => &mut self.wrong_units,
            RejectReason::Sentinel => &mut self.sentinel,
            RejectReason::WrongType => &mut self.wrong_type,
            RejectReason::DeviceError => &mut self.device_error,
        };
        *slot = slot.saturating_add(1);
    }

    /// The count of one reason.
    pub fn get(&self, reason: RejectReason) -> u64 {
        match reason {
            RejectReason::NotANumber => self.not_a_number,
            RejectReason::OutOfRange => self.out_of_range,
            RejectReason::WrongUnits => self.wrong_units,
            RejectReason::Sentinel => self.sentinel,
            RejectReason::WrongType => self.wrong_type,
            RejectReason::DeviceError => self.device_error,
        }
    }

    /// All rejections.
    pub fn total(&self) -> u64 {
        [
            self.not_a_number,
            self.out_of_range,
            self.wrong_units,
            self.sentinel,
            self.wrong_type,
            self.device_error,
        ]
        .iter()
        .fold(0u64, |a, b| a.saturating_add(*b))
    }
}

/// A command that cannot be put into the device's terms.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EncodeError {
    /// NaN or infinite.
    #[error("{0} is not a finite number")]
    NotFinite(f64),
    /// Does not fit the point's data type.
    #[error("{value} {units} does not fit the point's {data_type:?} register (raw {raw})")]
    DoesNotFit {
        /// The value, point units.
        value: f64,
        /// The point's units.
        units: Units,
        /// The data type.
        data_type: DataType,
        /// The raw value it would need.
        raw: f64,
    },
    /// Would read back as "no value".
    #[error("{value} {units} encodes to raw {raw}, which the point takes as \"no value\"")]
    IsSentinel {
        /// The value, point units.
        value: f64,
        /// The point's units.
        units: Units,
        /// The raw value.
        raw: i128,
    },
}

/// Decodes what a device answered for a point into the wire contract's units, or rejects it.
pub fn decode(point: &Point, raw: &RawValue) -> Result<f64, Rejection> {
    let value = device_value(point, raw)?;
    if !value.is_finite() {
        return Err(Rejection::NotANumber);
    }
    let wire = point.units.to_wire(value);
    if !wire.is_finite() {
        return Err(Rejection::NotANumber);
    }
    let (low, high) = point.role.valid_range();
    if (low..=high).contains(&wire) {
        return Ok(wire);
    }
    // Only one unit measures nothing, so a dimensionless role never looks like other units.
    let quantity = point.role.quantity();
    if let Some(&looks_like) = Units::ALL.iter().find(|u| {
        u.quantity() == quantity && **u != point.units && (low..=high).contains(&u.to_wire(value))
    }) {
        return Err(Rejection::WrongUnits {
            role: point.role,
            value,
            declared: point.units,
            looks_like,
        });
    }
    Err(Rejection::OutOfRange {
        role: point.role,
        value,
        units: point.units,
        low,
        high,
        wire: Units::wire(quantity),
    })
}

/// The device's number in the point's own units (scale and offset applied), before range
/// checks.
fn device_value(point: &Point, raw: &RawValue) -> Result<f64, Rejection> {
    match (&point.address, raw) {
        (PointAddress::Modbus(m), RawValue::Bit(b)) => {
            if m.data_type == DataType::Bool {
                Ok(f64::from(u8::from(*b)))
            } else {
                Err(Rejection::WrongType {
                    expected: format!("{:?} registers", m.data_type),
                    got: "a bit".into(),
                })
            }
        }
        (PointAddress::Modbus(m), RawValue::Words(words)) => {
            if words.len() != usize::from(m.data_type.words()) {
                return Err(Rejection::WrongType {
                    expected: format!("{} register(s)", m.data_type.words()),
                    got: format!("{}", words.len()),
                });
            }
            let number = words_to_number(m.data_type, m.word_order, words);
            let v = match number {
                Number::Int(i) => {
                    if m.sentinels.contains(&i) {
                        return Err(Rejection::Sentinel {
                            raw: format!("0x{:X}", raw_bits(m.data_type, i)),
                        });
                    }
                    i as f64
                }
                Number::Float(f) => {
                    if !f.is_finite() {
                        return Err(Rejection::NotANumber);
                    }
                    f
                }
            };
            Ok(v * m.scale + m.offset)
        }
        (PointAddress::Bacnet(_), RawValue::Bacnet(v)) => match v {
            BacnetValue::Null => Err(Rejection::Sentinel { raw: "null".into() }),
            BacnetValue::Boolean(b) => Ok(f64::from(u8::from(*b))),
            BacnetValue::Unsigned(u) => Ok(*u as f64),
            BacnetValue::Signed(s) => Ok(*s as f64),
            BacnetValue::Real(r) => Ok(f64::from(*r)),
            BacnetValue::Double(d) => Ok(*d),
            BacnetValue::Enumerated(e) => Ok(f64::from(*e)),
            BacnetValue::Other(name) => Err(Rejection::WrongType {
                expected: "a number".into(),
                got: name.clone(),
            }),
        },
        (PointAddress::Modbus(_), RawValue::Bacnet(_)) => Err(Rejection::WrongType {
            expected: "Modbus registers".into(),
            got: "a BACnet value".into(),
        }),
        (PointAddress::Bacnet(_), _) => Err(Rejection::WrongType {
            expected: "a BACnet value".into(),
            got: "Modbus registers".into(),
        }),
    }
}

/// An integer or float read from registers.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Number {
    Int(i128),
    Float(f64),
}

/// The registers in big-endian order, bytes in big-endian order, per the word order.
fn canonical_words(order: WordOrder, words: &[u16]) -> Vec<u16> {
    let mut w: Vec<u16> = words.to_vec();
    if order.swap_bytes() {
        for x in &mut w {
            *x = x.swap_bytes();
        }
    }
    if order.low_word_first() {
        w.reverse();
    }
    w
}

fn words_to_number(data_type: DataType, order: WordOrder, words: &[u16]) -> Number {
    let w = canonical_words(order, words);
    let bits: u64 = w.iter().fold(0u64, |acc, x| (acc << 16) | u64::from(*x));
    match data_type {
        DataType::U16 | DataType::U32 | DataType::U64 => Number::Int(i128::from(bits)),
        DataType::I16 => Number::Int(i128::from(bits as u16 as i16)),
        DataType::I32 => Number::Int(i128::from(bits as u32 as i32)),
        DataType::I64 => Number::Int(i128::from(bits as i64)),
        DataType::F32 => Number::Float(f64::from(f32::from_bits(bits as u32))),
        DataType::F64 => Number::Float(f64::from_bits(bits)),
        DataType::Bool => Number::Int(i128::from(bits != 0)),
    }
}

/// The two's-complement bits of a raw integer at the type's width, for display.
fn raw_bits(data_type: DataType, i: i128) -> u64 {
    match data_type.words() {
        1 => (i as u64) & 0xFFFF,
        2 => (i as u64) & 0xFFFF_FFFF,
        _ => i as u64,
    }
}

/// The registers of a raw bit pattern (the low `16 × words` bits) in the point's word order.
fn bits_to_words(words: u16, order: WordOrder, bits: u64) -> Vec<u16> {
    let n = usize::from(words);
    let mut w: Vec<u16> = (0..n)
        .map(|i| (bits >> (16 * (n - 1 - i))) as u16)
        .collect();
    if order.low_word_first() {
        w.reverse();
    }
    if order.swap_bytes() {
        for x in &mut w {
            *x = x.swap_bytes();
        }
    }
    w
}

/// The registers of a raw integer (e.g. a release value) for a Modbus data type.
pub fn raw_int_words(data_type: DataType, order: WordOrder, raw: i128) -> Vec<u16> {
    bits_to_words(data_type.words(), order, raw_bits(data_type, raw))
}

/// Encodes a command (wire units) into what the device takes.
pub fn encode(point: &Point, wire: f64) -> Result<RawValue, EncodeError> {
    if !wire.is_finite() {
        return Err(EncodeError::NotFinite(wire));
    }
    let value = point.units.from_wire(wire);
    if !value.is_finite() {
        return Err(EncodeError::NotFinite(value));
    }
    match &point.address {
        PointAddress::Modbus(m) => {
            let raw = (value - m.offset) / m.scale;
            let too_big = || EncodeError::DoesNotFit {
                value,
                units: point.units,
                data_type: m.data_type,
                raw,
            };
            match m.data_type {
                DataType::Bool => {
                    let bit = raw != 0.0;
                    if m.register.is_bits() {
                        Ok(RawValue::Bit(bit))
                    } else {
                        Ok(RawValue::Words(vec![u16::from(bit)]))
                    }
                }
                DataType::F32 => {
                    let f = raw as f32;
                    if !f.is_finite() {
                        return Err(too_big());
                    }
                    Ok(RawValue::Words(bits_to_words(
                        2,
                        m.word_order,
                        u64::from(f.to_bits()),
                    )))
                }
                DataType::F64 => Ok(RawValue::Words(bits_to_words(
                    4,
                    m.word_order,
                    raw.to_bits(),
                ))),
                t => {
                    let rounded = raw.round();
                    let (lo, hi) = t.raw_range();
                    // i128 → f64 of the bounds is exact enough: they are powers of two minus one.
                    if !(rounded >= lo as f64 && rounded <= hi as f64) {
                        return Err(too_big());
                    }
                    let i = rounded as i128;
                    if m.sentinels.contains(&i) {
                        return Err(EncodeError::IsSentinel {
                            value,
                            units: point.units,
                            raw: i,
                        });
                    }
                    Ok(RawValue::Words(raw_int_words(t, m.word_order, i)))
                }
            }
        }
        PointAddress::Bacnet(b) => Ok(RawValue::Bacnet(bacnet_value(b.object_type, value))),
    }
}

/// The BACnet datatype of a present value of an object type, holding `value`.
pub fn bacnet_value(object_type: ObjectType, value: f64) -> BacnetValue {
    match object_type {
        ObjectType::AnalogInput | ObjectType::AnalogOutput | ObjectType::AnalogValue => {
            BacnetValue::Real(value as f32)
        }
        ObjectType::LargeAnalogValue => BacnetValue::Double(value),
        ObjectType::IntegerValue => BacnetValue::Signed(value.round() as i64),
        ObjectType::PositiveIntegerValue | ObjectType::Accumulator => {
            BacnetValue::Unsigned(value.round().max(0.0) as u64)
        }
        ObjectType::BinaryInput | ObjectType::BinaryOutput | ObjectType::BinaryValue => {
            BacnetValue::Enumerated(u32::from(value != 0.0))
        }
        ObjectType::MultiStateInput
        | ObjectType::MultiStateOutput
        | ObjectType::MultiStateValue => BacnetValue::Unsigned(value.round().max(1.0) as u64),
    }
}

/// What a device would hold for a value in the point's own units, the way devices do it:
/// never failing, `None` or NaN as the point's "no value" (its first sentinel, NaN in float
/// registers, BACnet NULL... for a REAL, NaN), integers saturated at the type's range. For
/// emulated devices.
pub fn device_raw(point: &Point, value: Option<f64>) -> RawValue {
    match &point.address {
        PointAddress::Bacnet(b) => match value {
            None => BacnetValue::Null,
            Some(v) => bacnet_value(b.object_type, v),
        }
        .into(),
        PointAddress::Modbus(m) => {
            let raw = value.map(|v| (v - m.offset) / m.scale);
            match m.data_type {
                DataType::Bool => {
                    let bit = raw.is_some_and(|r| r != 0.0);
                    if m.register.is_bits() {
                        RawValue::Bit(bit)
                    } else {
                        RawValue::Words(vec![u16::from(bit)])
                    }
                }
                DataType::F32 => RawValue::Words(bits_to_words(
                    2,
                    m.word_order,
                    u64::from((raw.unwrap_or(f64::NAN) as f32).to_bits()),
                )),
                DataType::F64 => RawValue::Words(bits_to_words(
                    4,
                    m.word_order,
                    raw.unwrap_or(f64::NAN).to_bits(),
                )),
                t => {
                    let (lo, hi) = t.raw_range();
                    let i = match raw.filter(|r| r.is_finite()) {
                        // A float → i128 cast saturates; then clamp to the type.
                        Some(r) => (r.round() as i128).clamp(lo, hi),
                        None => m.sentinels.first().copied().unwrap_or(hi),
                    };
                    RawValue::Words(raw_int_words(t, m.word_order, i))
                }
            }
        }
    }
}

impl From<BacnetValue> for RawValue {
    fn from(v: BacnetValue) -> Self {
        RawValue::Bacnet(v)
    }
}

#[cfg(test)]
mod tests;
