//! The serde forms of points: what a swarm file's tables and a registry CSV's rows hold.

use std::fmt;

use serde::{Deserialize, Deserializer, Serialize};

use super::{Role, Units};

// ---------------------------------------------------------------------------------------------
// BACnet points
// ---------------------------------------------------------------------------------------------

/// BACnet object types a point may sit on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectType {
    /// Analog Input (read-only present value).
    #[serde(
        alias = "analogInput",
        alias = "analog-input",
        alias = "AI",
        alias = "ai"
    )]
    AnalogInput,
    /// Analog Output (commandable).
    #[serde(
        alias = "analogOutput",
        alias = "analog-output",
        alias = "AO",
        alias = "ao"
    )]
    AnalogOutput,
    /// Analog Value (writable, often commandable).
    #[serde(
        alias = "analogValue",
        alias = "analog-value",
        alias = "AV",
        alias = "av"
    )]
    AnalogValue,
    /// Binary Input.
    #[serde(
        alias = "binaryInput",
        alias = "binary-input",
        alias = "BI",
        alias = "bi"
    )]
    BinaryInput,
    /// Binary Output.
    #[serde(
        alias = "binaryOutput",
        alias = "binary-output",
        alias = "BO",
        alias = "bo"
    )]
    BinaryOutput,
    /// Binary Value.
    #[serde(
        alias = "binaryValue",
        alias = "binary-value",
        alias = "BV",
        alias = "bv"
    )]
    BinaryValue,
    /// Multi-state Input.
    #[serde(alias = "multiStateInput", alias = "multi-state-input", alias = "MSI")]
    MultiStateInput,
    /// Multi-state Output.
    #[serde(
        alias = "multiStateOutput",
        alias = "multi-state-output",
        alias = "MSO"
    )]
    MultiStateOutput,
    /// Multi-state Value.
    #[serde(alias = "multiStateValue", alias = "multi-state-value", alias = "MSV")]
    MultiStateValue,
    /// Large Analog Value (a Double present value: meters, clocks).
    #[serde(
        alias = "largeAnalogValue",
        alias = "large-analog-value",
        alias = "LAV"
    )]
    LargeAnalogValue,
    /// Integer Value.
    #[serde(alias = "integerValue", alias = "integer-value")]
    IntegerValue,
    /// Positive Integer Value.
    #[serde(alias = "positiveIntegerValue", alias = "positive-integer-value")]
    PositiveIntegerValue,
    /// Accumulator (pulse-counting meters).
    #[serde(alias = "accumulator")]
    Accumulator,
}

impl ObjectType {
    /// The BACnet object-type number (Clause 21).
    pub fn number(self) -> u32 {
        match self {
            ObjectType::AnalogInput => 0,
            ObjectType::AnalogOutput => 1,
            ObjectType::AnalogValue => 2,
            ObjectType::BinaryInput => 3,
            ObjectType::BinaryOutput => 4,
            ObjectType::BinaryValue => 5,
            ObjectType::MultiStateInput => 13,
            ObjectType::MultiStateOutput => 14,
            ObjectType::MultiStateValue => 19,
            ObjectType::Accumulator => 23,
            ObjectType::IntegerValue => 45,
            ObjectType::LargeAnalogValue => 46,
            ObjectType::PositiveIntegerValue => 48,
        }
    }

    /// The standard's hyphenated name.
    pub fn name(self) -> &'static str {
        match self {
            ObjectType::AnalogInput => "analog-input",
            ObjectType::AnalogOutput => "analog-output",
            ObjectType::AnalogValue => "analog-value",
            ObjectType::BinaryInput => "binary-input",
            ObjectType::BinaryOutput => "binary-output",
            ObjectType::BinaryValue => "binary-value",
            ObjectType::MultiStateInput => "multi-state-input",
            ObjectType::MultiStateOutput => "multi-state-output",
            ObjectType::MultiStateValue => "multi-state-value",
            ObjectType::LargeAnalogValue => "large-analog-value",
            ObjectType::IntegerValue => "integer-value",
            ObjectType::PositiveIntegerValue => "positive-integer-value",
            ObjectType::Accumulator => "accumulator",
        }
    }

    /// Whether the present value of this type is never writable over the network (inputs and
    /// accumulators; an input is writable only while out of service, which a gateway must not
    /// rely on).
    pub fn is_read_only(self) -> bool {
        matches!(
            self,
            ObjectType::AnalogInput
                | ObjectType::BinaryInput
                | ObjectType::MultiStateInput
                | ObjectType::Accumulator
        )
    }

    /// Whether the present value is numeric with units (analog, large analog, integer,
    /// accumulator), as measured quantities need.
    pub fn is_numeric(self) -> bool {
        !matches!(
            self,
            ObjectType::BinaryInput
                | ObjectType::BinaryOutput
                | ObjectType::BinaryValue
                | ObjectType::MultiStateInput
                | ObjectType::MultiStateOutput
                | ObjectType::MultiStateValue
        )
    }

    /// Whether a present value of this type is binary (active/inactive).
    pub fn is_binary(self) -> bool {
        matches!(
            self,
            ObjectType::BinaryInput | ObjectType::BinaryOutput | ObjectType::BinaryValue
        )
    }
}

impl fmt::Display for ObjectType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A BACnet property identifier: a name (`present_value`, `presentValue`, `present-value`)
/// or its number.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(transparent)]
pub struct PropertyId(pub u32);

impl PropertyId {
    /// Present_Value (85).
    pub const PRESENT_VALUE: PropertyId = PropertyId(85);
    /// Priority_Array (87).
    pub const PRIORITY_ARRAY: PropertyId = PropertyId(87);
    /// Relinquish_Default (104).
    pub const RELINQUISH_DEFAULT: PropertyId = PropertyId(104);

    const NAMES: [(&'static str, u32); 8] = [
        ("present_value", 85),
        ("priority_array", 87),
        ("relinquish_default", 104),
        ("status_flags", 111),
        ("units", 117),
        ("reliability", 103),
        ("out_of_service", 81),
        ("object_name", 77),
    ];

    /// Parses a name in any of BACnet's spellings, or a number.
    pub fn parse(s: &str) -> Option<PropertyId> {
        let s = s.trim();
        if let Ok(n) = s.parse::<u32>() {
            return Some(PropertyId(n));
        }
        let canonical = camel_or_kebab_to_snake(s);
        PropertyId::NAMES
            .iter()
            .find(|(name, _)| *name == canonical)
            .map(|&(_, n)| PropertyId(n))
    }
}

impl Default for PropertyId {
    fn default() -> Self {
        PropertyId::PRESENT_VALUE
    }
}

impl fmt::Display for PropertyId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match PropertyId::NAMES.iter().find(|(_, n)| *n == self.0) {
            Some((name, _)) => f.write_str(name),
            None => write!(f, "property {}", self.0),
        }
    }
}

impl<'de> Deserialize<'de> for PropertyId {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = PropertyId;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a BACnet property name such as present_value, or its number")
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<PropertyId, E> {
                u32::try_from(v)
                    .map(PropertyId)
                    .map_err(|_| E::custom(format!("property number {v} is too large")))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<PropertyId, E> {
                u32::try_from(v)
                    .map(PropertyId)
                    .map_err(|_| E::custom(format!("property number {v} is not valid")))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<PropertyId, E> {
                PropertyId::parse(v).ok_or_else(|| {
                    E::custom(format!(
                        "unknown BACnet property `{v}`; give its number, or one of: {}",
                        PropertyId::NAMES.map(|(n, _)| n).join(", ")
                    ))
                })
            }
        }
        d.deserialize_any(V)
    }
}

fn camel_or_kebab_to_snake(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 4);
    for c in s.chars() {
        if c == '-' || c == ' ' {
            out.push('_');
        } else if c.is_ascii_uppercase() {
            if !out.is_empty() && !out.ends_with('_') {
                out.push('_');
            }
            out.push(c.to_ascii_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}

/// A yes/no cell: `true`/`false` in TOML, and in a CSV also `TRUE`, `yes`, `1`...
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(transparent)]
pub struct Flag(pub bool);

impl<'de> Deserialize<'de> for Flag {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Flag;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("true or false")
            }
            fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<Flag, E> {
                Ok(Flag(v))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Flag, E> {
                match v {
                    0 => Ok(Flag(false)),
                    1 => Ok(Flag(true)),
                    _ => Err(E::custom(format!("{v} is not true or false"))),
                }
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Flag, E> {
                self.visit_u64(u64::try_from(v).unwrap_or(u64::MAX))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Flag, E> {
                match v.trim().to_ascii_lowercase().as_str() {
                    "true" | "yes" | "y" | "1" => Ok(Flag(true)),
                    "false" | "no" | "n" | "0" => Ok(Flag(false)),
                    _ => Err(E::custom(format!("`{v}` is not true or false"))),
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// One point of a BACnet device. TOML keys are the field names; a registry CSV uses the
/// headers in the aliases (VOLTTRON's BACnet registry headers where they mean the same).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BacnetPoint {
    /// The point's name in our records.
    #[serde(alias = "Point Name", alias = "Volttron Point Name")]
    pub name: String,
    /// The device's own name for it (informational).
    #[serde(default, alias = "Reference Point Name")]
    pub reference: Option<String>,
    /// What the point means.
    #[serde(alias = "Role")]
    pub role: Role,
    /// The object's type.
    #[serde(alias = "BACnet Object Type", alias = "Object Type")]
    pub object_type: ObjectType,
    /// The object's instance number.
    #[serde(alias = "Index", alias = "Instance")]
    pub instance: u32,
    /// The property read and written (present_value when absent).
    #[serde(default, alias = "Property")]
    pub property: Option<PropertyId>,
    /// The priority the gateway writes at, 1–16 (required for set points and modes).
    #[serde(default, alias = "Write Priority", alias = "Priority")]
    pub priority: Option<u8>,
    /// Whether the gateway writes the point (the role decides when absent; must agree).
    #[serde(default, alias = "Writable")]
    pub writable: Option<Flag>,
    /// The units of the device's value.
    #[serde(default, alias = "Units")]
    pub units: Option<Units>,
    /// More about the units (informational, VOLTTRON's column).
    #[serde(default, alias = "Unit Details")]
    pub unit_details: Option<String>,
    /// A value for revert, in the point's units (BACnet reverts by relinquishing; this is kept
    /// for the records and for maps shared with Modbus).
    #[serde(default, alias = "Default Value", alias = "Default")]
    pub default: Option<f64>,
    /// Free text.
    #[serde(default, alias = "Notes")]
    pub notes: Option<String>,
}

// ---------------------------------------------------------------------------------------------
// Modbus points
// ---------------------------------------------------------------------------------------------

/// The four Modbus tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RegisterKind {
    /// Holding registers (16-bit, read/write; function codes 3, 6, 16).
    #[serde(alias = "holding_register", alias = "hr", alias = "HR")]
    #[serde(alias = "analog_output_holding_registers")]
    Holding,
    /// Input registers (16-bit, read-only; function code 4).
    #[serde(alias = "input_register", alias = "ir", alias = "IR")]
    #[serde(alias = "analog_input_registers")]
    Input,
    /// Coils (1-bit, read/write; function codes 1, 5, 15).
    #[serde(alias = "co", alias = "CO", alias = "discrete_output_coils")]
    Coil,
    /// Discrete inputs (1-bit, read-only; function code 2).
    #[serde(alias = "di", alias = "DI", alias = "discrete_input_contacts")]
    DiscreteInput,
}

impl RegisterKind {
    /// Whether the table can be written.
    pub fn is_writable(self) -> bool {
        matches!(self, RegisterKind::Holding | RegisterKind::Coil)
    }

    /// Whether the table holds bits (else 16-bit words).
    pub fn is_bits(self) -> bool {
        matches!(self, RegisterKind::Coil | RegisterKind::DiscreteInput)
    }

    /// Name for messages.
    pub fn name(self) -> &'static str {
        match self {
            RegisterKind::Holding => "holding register",
            RegisterKind::Input => "input register",
            RegisterKind::Coil => "coil",
            RegisterKind::DiscreteInput => "discrete input",
        }
    }
}

/// How a register's words hold a number.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DataType {
    /// Unsigned 16-bit.
    #[serde(alias = "uint16", alias = "U16")]
    U16,
    /// Signed 16-bit.
    #[serde(alias = "int16", alias = "I16")]
    I16,
    /// Unsigned 32-bit (2 registers).
    #[serde(alias = "uint32", alias = "U32")]
    U32,
    /// Signed 32-bit (2 registers).
    #[serde(alias = "int32", alias = "I32")]
    I32,
    /// IEEE 754 single (2 registers).
    #[serde(alias = "float", alias = "float32", alias = "F32")]
    F32,
    /// Unsigned 64-bit (4 registers).
    #[serde(alias = "uint64", alias = "U64")]
    U64,
    /// Signed 64-bit (4 registers).
    #[serde(alias = "int64", alias = "I64")]
    I64,
    /// IEEE 754 double (4 registers).
    #[serde(alias = "double", alias = "float64", alias = "F64")]
    F64,
    /// One bit: a coil or discrete input, or a register that is 0 or not.
    #[serde(alias = "boolean", alias = "bit")]
    Bool,
}

impl DataType {
    /// Registers the type spans (a bit counts one).
    pub fn words(self) -> u16 {
        match self {
            DataType::U16 | DataType::I16 | DataType::Bool => 1,
            DataType::U32 | DataType::I32 | DataType::F32 => 2,
            DataType::U64 | DataType::I64 | DataType::F64 => 4,
        }
    }

    /// Whether the type is an integer (it can have sentinels and a release value).
    pub fn is_integer(self) -> bool {
        !matches!(self, DataType::F32 | DataType::F64 | DataType::Bool)
    }

    /// The raw values that mean "no value" when a point gives no list of its own.
    pub fn default_sentinels(self) -> &'static [i128] {
        match self {
            DataType::U16 => &[0xFFFF],
            DataType::I16 => &[-0x8000],
            DataType::U32 => &[0xFFFF_FFFF],
            DataType::I32 => &[-0x8000_0000],
            DataType::U64 => &[0xFFFF_FFFF_FFFF_FFFF],
            DataType::I64 => &[-0x8000_0000_0000_0000],
            DataType::F32 | DataType::F64 | DataType::Bool => &[],
        }
    }

    /// A raw value as the type holds it: for a signed type, a register bit pattern (0x8000)
    /// is taken as its two's-complement value (-32768); for a float, the IEEE bits
    /// (0x7FC00000, a NaN). `None` when it does not fit.
    pub fn normalize_raw(self, v: i128) -> Option<i128> {
        let bits = 16 * u32::from(self.words());
        let (lo, hi) = match self {
            DataType::F32 | DataType::F64 => (0, (1i128 << bits) - 1),
            t => t.raw_range(),
        };
        if (lo..=hi).contains(&v) {
            return Some(v);
        }
        let signed = matches!(self, DataType::I16 | DataType::I32 | DataType::I64);
        (signed && v > hi && v < (1i128 << bits)).then(|| v - (1i128 << bits))
    }

    /// The range of raw values the type holds, for integer types.
    pub fn raw_range(self) -> (i128, i128) {
        match self {
            DataType::U16 => (0, u16::MAX.into()),
            DataType::I16 => (i16::MIN.into(), i16::MAX.into()),
            DataType::U32 => (0, u32::MAX.into()),
            DataType::I32 => (i32::MIN.into(), i32::MAX.into()),
            DataType::U64 => (0, u64::MAX.into()),
            DataType::I64 => (i64::MIN.into(), i64::MAX.into()),
            DataType::Bool => (0, 1),
            // Not meaningful: floats have no raw integer range.
            DataType::F32 | DataType::F64 => (0, 0),
        }
    }
}

/// The order of the words (and of the bytes in each word) of a multi-register value, named
/// by where the bytes A (most significant) to D land. For 64-bit values the same rule applies
/// to all four words.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WordOrder {
    /// Big-endian words, big-endian bytes (Modbus's own order; the default).
    #[default]
    #[serde(
        alias = "ABCD",
        alias = "big",
        alias = "high_first",
        alias = "big_endian"
    )]
    Abcd,
    /// Low word first, big-endian bytes ("word swap").
    #[serde(
        alias = "CDAB",
        alias = "little",
        alias = "low_first",
        alias = "word_swap"
    )]
    Cdab,
    /// Big-endian words, bytes swapped in each ("byte swap").
    #[serde(alias = "BADC", alias = "byte_swap")]
    Badc,
    /// Fully little-endian.
    #[serde(alias = "DCBA", alias = "little_endian")]
    Dcba,
}

impl WordOrder {
    /// Whether the low word comes first.
    pub fn low_word_first(self) -> bool {
        matches!(self, WordOrder::Cdab | WordOrder::Dcba)
    }

    /// Whether the two bytes of each word are swapped.
    pub fn swap_bytes(self) -> bool {
        matches!(self, WordOrder::Badc | WordOrder::Dcba)
    }
}

/// A list of raw register values that mean "no value", e.g. `[0x7FFF]` in TOML, or
/// `0x7FFF 0xFFFF` (spaces, commas or semicolons between) in a CSV cell.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(transparent)]
pub struct Sentinels(pub Vec<i128>);

fn parse_int(s: &str) -> Option<i128> {
    let s = s.trim();
    let (neg, body) = match s.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, s),
    };
    let v = match body.strip_prefix("0x").or_else(|| body.strip_prefix("0X")) {
        Some(hex) => i128::from_str_radix(hex, 16).ok()?,
        None => body.parse::<i128>().ok()?,
    };
    Some(if neg { -v } else { v })
}

/// A raw integer given in decimal or hex (`0x8000`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(transparent)]
pub struct RawInt(pub i128);

impl<'de> Deserialize<'de> for RawInt {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = RawInt;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("an integer, decimal or 0x-hex")
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<RawInt, E> {
                Ok(RawInt(v.into()))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<RawInt, E> {
                Ok(RawInt(v.into()))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<RawInt, E> {
                parse_int(v).map(RawInt).ok_or_else(|| {
                    E::custom(format!("`{v}` is not an integer (decimal or 0x-hex)"))
                })
            }
        }
        d.deserialize_any(V)
    }
}

impl<'de> Deserialize<'de> for Sentinels {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Sentinels;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a list of raw integers, e.g. [0x7FFF] or \"0x7FFF 0xFFFF\"")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut a: A,
            ) -> Result<Sentinels, A::Error> {
                let mut out = Vec::new();
                while let Some(RawInt(v)) = a.next_element()? {
                    out.push(v);
                }
                Ok(Sentinels(out))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Sentinels, E> {
                Ok(Sentinels(vec![v.into()]))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Sentinels, E> {
                Ok(Sentinels(vec![v.into()]))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Sentinels, E> {
                v.split(|c: char| c.is_whitespace() || c == ',' || c == ';')
                    .filter(|s| !s.is_empty())
                    .map(|s| {
                        parse_int(s).ok_or_else(|| {
                            E::custom(format!("`{s}` is not an integer (decimal or 0x-hex)"))
                        })
                    })
                    .collect::<Result<_, _>>()
                    .map(Sentinels)
            }
        }
        d.deserialize_any(V)
    }
}

/// One point of a Modbus device. TOML keys are the field names; a registry CSV uses the
/// headers in the aliases. Addresses are the 0-based addresses of the protocol (holding
/// register "40001" is address 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModbusPoint {
    /// The point's name in our records.
    #[serde(alias = "Point Name", alias = "Volttron Point Name")]
    pub name: String,
    /// The device's own name for it (informational).
    #[serde(default, alias = "Register Name", alias = "Reference Point Name")]
    pub reference: Option<String>,
    /// What the point means.
    #[serde(alias = "Role")]
    pub role: Role,
    /// Which table.
    #[serde(alias = "Register Type", alias = "Table")]
    pub register: RegisterKind,
    /// The 0-based address of the (first) register or bit.
    #[serde(alias = "Address", alias = "Point Address")]
    pub address: u16,
    /// How the words hold the number (required for registers; bits are `bool`).
    #[serde(default, alias = "Data Type", alias = "Type")]
    pub data_type: Option<DataType>,
    /// Word (and byte) order of multi-register values; `abcd` when absent.
    #[serde(default, alias = "Word Order")]
    pub word_order: Option<WordOrder>,
    /// engineering value = raw × scale + offset; 1 when absent.
    #[serde(default, alias = "Scale")]
    pub scale: Option<f64>,
    /// See `scale`; 0 when absent.
    #[serde(default, alias = "Offset")]
    pub offset: Option<f64>,
    /// The units of the engineering value.
    #[serde(default, alias = "Units")]
    pub units: Option<Units>,
    /// Whether the gateway writes the point (the role decides when absent; must agree).
    #[serde(default, alias = "Writable")]
    pub writable: Option<Flag>,
    /// The value written back when the gateway hands control back, in the point's units
    /// (Modbus has no relinquish).
    #[serde(default, alias = "Default Value", alias = "Default")]
    pub default: Option<f64>,
    /// Instead of `default`: a raw value the device takes as "released" (the emulated
    /// device's 16-bit set points take 0x8000); for a float register, its IEEE bits.
    #[serde(default, alias = "Release Raw")]
    pub release_raw: Option<RawInt>,
    /// Raw values that mean "no value" (the data type's usual ones when absent).
    #[serde(default, alias = "Sentinels")]
    pub sentinels: Option<Sentinels>,
    /// Free text.
    #[serde(default, alias = "Notes", alias = "Description")]
    pub notes: Option<String>,
}
