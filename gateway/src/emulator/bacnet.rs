//! An emulated device served over BACnet/IP (rusty-bacnet's `bacnet-server`), its objects
//! views of the shared [`Emulated`] state.

use std::borrow::Cow;
use std::net::{Ipv4Addr, SocketAddrV4};

use bacnet_objects::device_identity::{DeviceIdentity, build_database_with_extra};
use bacnet_objects::traits::BACnetObject;
use bacnet_server::server::BACnetServer;
use bacnet_transport::bip::BipTransport;
use bacnet_types::enums::{
    EngineeringUnits, ErrorClass, ErrorCode, ObjectType as BacnetType, PropertyIdentifier as P,
};
use bacnet_types::error::Error;
use bacnet_types::primitives::{ObjectIdentifier, PropertyValue};

use super::{Emulated, Refusal, Served};
use crate::codec::{self, BacnetValue};
use crate::points::{self, BacnetPoint, ObjectType, Point, Units};

/// The priority of a write that names none (Clause 19.2).
const DEFAULT_PRIORITY: u8 = 16;

fn engineering_units(u: Units) -> EngineeringUnits {
    EngineeringUnits::from_raw(match u {
        Units::DegreesCelsius => 62,
        Units::DegreesFahrenheit => 64,
        Units::Kelvin => 63,
        Units::PercentRelativeHumidity => 29,
        Units::Watts => 47,
        Units::Kilowatts => 48,
        Units::WattHours => 18,
        Units::KilowattHours => 19,
        Units::Joules => 16,
        Units::Kilojoules => 17,
        Units::Megajoules => 126,
        Units::Hours => 71,
        Units::Ratio | Units::NoUnits => 95,
    })
}

fn to_property(v: BacnetValue) -> PropertyValue {
    match v {
        BacnetValue::Null | BacnetValue::Other(_) => PropertyValue::Null,
        BacnetValue::Boolean(b) => PropertyValue::Boolean(b),
        BacnetValue::Unsigned(u) => PropertyValue::Unsigned(u),
        BacnetValue::Signed(s) => {
            PropertyValue::Signed(s.clamp(i32::MIN.into(), i32::MAX.into()) as i32)
        }
        BacnetValue::Real(r) => PropertyValue::Real(r),
        BacnetValue::Double(d) => PropertyValue::Double(d),
        BacnetValue::Enumerated(e) => PropertyValue::Enumerated(e),
    }
}

/// A present value written as the object type's own datatype (an analog value's REAL, a binary
/// value's ENUMERATED, ...), as a number; `None` for any other datatype, which a standard
/// object refuses with INVALID_DATA_TYPE (a BOOLEAN `true` is no 1 °C set point).
fn present_value(object_type: ObjectType, v: &PropertyValue) -> Option<f64> {
    let own = matches!(
        (codec::bacnet_value(object_type, 0.0), v),
        (BacnetValue::Real(_), PropertyValue::Real(_))
            | (BacnetValue::Double(_), PropertyValue::Double(_))
            | (BacnetValue::Signed(_), PropertyValue::Signed(_))
            | (BacnetValue::Unsigned(_), PropertyValue::Unsigned(_))
            | (BacnetValue::Enumerated(_), PropertyValue::Enumerated(_))
    );
    own.then(|| number(v)).flatten()
}

fn number(v: &PropertyValue) -> Option<f64> {
    match v {
        PropertyValue::Real(r) => Some(f64::from(*r)),
        PropertyValue::Double(d) => Some(*d),
        PropertyValue::Unsigned(u) => Some(*u as f64),
        PropertyValue::Signed(s) => Some(f64::from(*s)),
        PropertyValue::Enumerated(e) => Some(f64::from(*e)),
        PropertyValue::Boolean(b) => Some(f64::from(u8::from(*b))),
        _ => None,
    }
}

fn failing() -> Error {
    Error::protocol(ErrorClass::DEVICE, ErrorCode::OPERATIONAL_PROBLEM)
}

/// One object of the emulated device.
struct View {
    device: Emulated,
    point: Point,
    object_type: ObjectType,
    oid: ObjectIdentifier,
    commandable: bool,
    properties: Vec<P>,
}

impl View {
    /// The present value (or a priority slot) as the object's datatype, in point units.
    fn encoded(&self, wire: Option<f64>) -> PropertyValue {
        match wire {
            None => PropertyValue::Null,
            Some(w) => to_property(codec::bacnet_value(
                self.object_type,
                self.point.units.from_wire(w),
            )),
        }
    }

    fn present_value(&self) -> Result<PropertyValue, Error> {
        let served = {
            let mut s = self.device.lock();
            s.count_request();
            s.serve(self.point.role)
        };
        match served {
            Served::Value(w) => Ok(self.encoded(Some(w))),
            Served::Raw(v) => Ok(to_property(codec::bacnet_value(self.object_type, v))),
            Served::NoValue => Ok(PropertyValue::Null),
            Served::Error => Err(failing()),
        }
    }
}

impl BACnetObject for View {
    fn object_identifier(&self) -> ObjectIdentifier {
        self.oid
    }

    fn object_name(&self) -> &str {
        &self.point.name
    }

    fn read_property(&self, property: P, array_index: Option<u32>) -> Result<PropertyValue, Error> {
        let unknown = || Error::protocol(ErrorClass::PROPERTY, ErrorCode::UNKNOWN_PROPERTY);
        if array_index.is_some() && property != P::PRIORITY_ARRAY {
            return Err(Error::protocol(
                ErrorClass::PROPERTY,
                ErrorCode::PROPERTY_IS_NOT_AN_ARRAY,
            ));
        }
        match property {
            p if p == P::OBJECT_IDENTIFIER => Ok(PropertyValue::ObjectIdentifier(self.oid)),
            p if p == P::OBJECT_NAME => Ok(PropertyValue::CharacterString(self.point.name.clone())),
            p if p == P::OBJECT_TYPE => Ok(PropertyValue::Enumerated(self.object_type.number())),
            p if p == P::PRESENT_VALUE => self.present_value(),
            // Four flags, all clear: in-alarm, fault, overridden, out-of-service.
            p if p == P::STATUS_FLAGS => Ok(PropertyValue::BitString {
                unused_bits: 4,
                data: vec![0],
            }),
            p if p == P::EVENT_STATE => Ok(PropertyValue::Enumerated(0)),
            p if p == P::OUT_OF_SERVICE => Ok(PropertyValue::Boolean(false)),
            p if p == P::UNITS && self.object_type.is_numeric() => Ok(PropertyValue::Enumerated(
                engineering_units(self.point.units).to_raw(),
            )),
            p if p == P::PRIORITY_ARRAY && self.commandable => {
                let c = self.device.lock().commandable(self.point.role).copied();
                let c = c.ok_or_else(unknown)?;
                match array_index {
                    None => Ok(PropertyValue::List(
                        c.slots.iter().map(|s| self.encoded(*s)).collect(),
                    )),
                    Some(0) => Ok(PropertyValue::Unsigned(16)),
                    Some(i @ 1..=16) => Ok(self.encoded(c.slots[(i - 1) as usize])),
                    Some(_) => Err(Error::protocol(
                        ErrorClass::PROPERTY,
                        ErrorCode::INVALID_ARRAY_INDEX,
                    )),
                }
            }
            p if p == P::RELINQUISH_DEFAULT && self.commandable => {
                let c = self.device.lock().commandable(self.point.role).copied();
                c.map(|c| self.encoded(Some(c.relinquish_default)))
                    .ok_or_else(unknown)
            }
            p if p == P::CURRENT_COMMAND_PRIORITY && self.commandable => {
                let c = self.device.lock().commandable(self.point.role).copied();
                match c.and_then(|c| c.active_priority()) {
                    Some(pr) => Ok(PropertyValue::Unsigned(pr.into())),
                    None => Ok(PropertyValue::Null),
                }
            }
            _ => Err(unknown()),
        }
    }

    fn write_property(
        &mut self,
        property: P,
        array_index: Option<u32>,
        value: PropertyValue,
        priority: Option<u8>,
    ) -> Result<(), Error> {
        if property != P::PRESENT_VALUE || self.object_type.is_read_only() {
            return Err(Error::protocol(
                ErrorClass::PROPERTY,
                ErrorCode::WRITE_ACCESS_DENIED,
            ));
        }
        if array_index.is_some() {
            return Err(Error::protocol(
                ErrorClass::PROPERTY,
                ErrorCode::PROPERTY_IS_NOT_AN_ARRAY,
            ));
        }
        let priority = priority.unwrap_or(DEFAULT_PRIORITY);
        if !(1..=16).contains(&priority) {
            return Err(Error::protocol(
                ErrorClass::PROPERTY,
                ErrorCode::VALUE_OUT_OF_RANGE,
            ));
        }
        let wire = match &value {
            PropertyValue::Null => None,
            v => {
                let n = present_value(self.object_type, v).ok_or_else(|| {
                    Error::protocol(ErrorClass::PROPERTY, ErrorCode::INVALID_DATA_TYPE)
                })?;
                if !n.is_finite() {
                    return Err(Error::protocol(
                        ErrorClass::PROPERTY,
                        ErrorCode::VALUE_OUT_OF_RANGE,
                    ));
                }
                Some(self.point.units.to_wire(n))
            }
        };
        let result = {
            let mut s = self.device.lock();
            s.count_request();
            s.write(self.point.role, priority, wire)
        };
        result.map_err(|r| match r {
            Refusal::ReadOnly => {
                Error::protocol(ErrorClass::PROPERTY, ErrorCode::WRITE_ACCESS_DENIED)
            }
            Refusal::OutOfRange => {
                Error::protocol(ErrorClass::PROPERTY, ErrorCode::VALUE_OUT_OF_RANGE)
            }
            Refusal::Failing => failing(),
        })
    }

    fn property_list(&self) -> Cow<'static, [P]> {
        Cow::Owned(self.properties.clone())
    }

    fn is_writable_property(&self, property: P) -> bool {
        property == P::PRESENT_VALUE && !self.object_type.is_read_only()
    }
}

/// An emulated device served as a BACnet/IP device: a Device object and one object per
/// point of its layout.
pub struct BacnetServer {
    server: BACnetServer<BipTransport>,
    address: SocketAddrV4,
}

impl std::fmt::Debug for BacnetServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BacnetServer")
            .field("address", &self.address)
            .finish()
    }
}

/// A BACnet server that did not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ServerError {
    /// A layout point does not validate.
    #[error("emulated device layout: {0}")]
    Layout(String),
    /// The socket or the stack did not start.
    #[error("cannot serve BACnet/IP on {address}: {reason}")]
    Start {
        /// The address.
        address: SocketAddrV4,
        /// Why.
        reason: String,
    },
}

impl BacnetServer {
    /// Serves `device` as BACnet device `instance` on `address` (port 0 picks a free one;
    /// a specific IP binds only that address, so several devices can share port 47808 on
    /// different addresses).
    pub async fn start(
        device: &Emulated,
        layout: &[BacnetPoint],
        instance: u32,
        address: SocketAddrV4,
    ) -> Result<BacnetServer, ServerError> {
        let mut objects: Vec<Box<dyn BACnetObject>> = Vec::with_capacity(layout.len());
        for p in layout {
            let point = points::bacnet_point_unchecked(p).map_err(ServerError::Layout)?;
            let object_type = p.object_type;
            let commandable = device.lock().commandable(p.role).is_some();
            let oid = ObjectIdentifier::new(BacnetType::from_raw(object_type.number()), p.instance)
                .map_err(|e| ServerError::Layout(format!("{}: {e}", p.name)))?;
            let mut properties = vec![
                P::OBJECT_IDENTIFIER,
                P::OBJECT_NAME,
                P::OBJECT_TYPE,
                P::PRESENT_VALUE,
                P::STATUS_FLAGS,
                P::EVENT_STATE,
                P::OUT_OF_SERVICE,
            ];
            if object_type.is_numeric() {
                properties.push(P::UNITS);
            }
            if commandable {
                properties.extend([
                    P::PRIORITY_ARRAY,
                    P::RELINQUISH_DEFAULT,
                    P::CURRENT_COMMAND_PRIORITY,
                ]);
            }
            objects.push(Box::new(View {
                device: device.clone(),
                point,
                object_type,
                oid,
                commandable,
                properties,
            }));
        }
        let start_error = |reason: String| ServerError::Start { address, reason };
        let identity = DeviceIdentity::new(instance, 0).map_err(|e| start_error(e.to_string()))?;
        let database = build_database_with_extra(&identity, objects)
            .map_err(|e| start_error(e.to_string()))?;
        let specific = *address.ip() != Ipv4Addr::UNSPECIFIED;
        let server = BACnetServer::bip_builder()
            .interface(*address.ip())
            .port(address.port())
            .share_port_by_address(specific && address.port() != 0)
            .device(identity)
            .database(database)
            .build()
            .await
            .map_err(|e| start_error(e.to_string()))?;
        let bound = match server.local_mac() {
            [a, b, c, d, p, q] => {
                SocketAddrV4::new(Ipv4Addr::new(*a, *b, *c, *d), u16::from_be_bytes([*p, *q]))
            }
            _ => address,
        };
        // Bound to 0.0.0.0, the MAC names some interface; clients reach us on the given one.
        let address = if specific {
            SocketAddrV4::new(*address.ip(), bound.port())
        } else {
            bound
        };
        Ok(BacnetServer { server, address })
    }

    /// Where the device answers.
    pub fn address(&self) -> SocketAddrV4 {
        self.address
    }

    /// Stops answering and frees the socket.
    pub async fn stop(mut self) {
        if let Err(e) = self.server.stop().await {
            tracing::warn!(address = %self.address, error = %e, "BACnet server did not stop cleanly");
        }
    }
}
