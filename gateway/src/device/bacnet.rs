//! The BACnet/IP client (rusty-bacnet's `bacnet-client`).

use std::net::{Ipv4Addr, SocketAddrV4};
use std::time::Duration;

use bacnet_client::client::BACnetClient;
use bacnet_encoding::primitives::{decode_application_value, encode_property_value};
use bacnet_transport::bip::BipTransport;
use bacnet_types::constructed::{PropertyReference, ReadAccessSpecification};
use bacnet_types::enums::{AbortReason, ErrorClass, ErrorCode, ObjectType, PropertyIdentifier};
use bacnet_types::error::{Error as BacnetErr, RemoteError};
use bacnet_types::primitives::{ObjectIdentifier, PropertyValue};
use bytes::BytesMut;
use serde::{Deserialize, Serialize};

use super::{ClientOptions, DeviceError, FieldDevice};
use crate::codec::{BacnetValue, RawValue};
use crate::points::{BacnetAddress, Point, PropertyId};

/// Where a BACnet/IP device is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BacnetTarget {
    /// The device's IP address and UDP port (47808 is the standard port).
    pub address: SocketAddrV4,
    /// The local address to send from; any interface, an ephemeral port when absent.
    #[serde(default)]
    pub bind: Option<SocketAddrV4>,
}

/// A BACnet/IP device, reached by unicast at its address (no discovery, no routing).
pub struct BacnetDevice {
    target: BacnetTarget,
    timeout: Duration,
    client: Option<BACnetClient<BipTransport>>,
    /// Cleared when the device turns ReadPropertyMultiple down; polls then read one by one.
    rpm: bool,
}

impl std::fmt::Debug for BacnetDevice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BacnetDevice")
            .field("target", &self.target)
            .field("timeout", &self.timeout)
            .field("open", &self.client.is_some())
            .field("rpm", &self.rpm)
            .finish()
    }
}

/// A BACnet/IP MAC: the IPv4 address and the port, big-endian.
fn mac(addr: SocketAddrV4) -> [u8; 6] {
    let [a, b, c, d] = addr.ip().octets();
    let [p, q] = addr.port().to_be_bytes();
    [a, b, c, d, p, q]
}

fn property_value(v: &BacnetValue) -> PropertyValue {
    match v {
        BacnetValue::Null => PropertyValue::Null,
        BacnetValue::Boolean(b) => PropertyValue::Boolean(*b),
        BacnetValue::Unsigned(u) => PropertyValue::Unsigned(*u),
        BacnetValue::Signed(s) => {
            PropertyValue::Signed((*s).clamp(i32::MIN.into(), i32::MAX.into()) as i32)
        }
        BacnetValue::Real(r) => PropertyValue::Real(*r),
        BacnetValue::Double(d) => PropertyValue::Double(*d),
        BacnetValue::Enumerated(e) => PropertyValue::Enumerated(*e),
        // Never produced by the codec for a write; NULL is the harmless stand-in.
        BacnetValue::Other(_) => PropertyValue::Null,
    }
}

fn bacnet_value(v: PropertyValue) -> BacnetValue {
    match v {
        PropertyValue::Null => BacnetValue::Null,
        PropertyValue::Boolean(b) => BacnetValue::Boolean(b),
        PropertyValue::Unsigned(u) => BacnetValue::Unsigned(u),
        PropertyValue::Signed(s) => BacnetValue::Signed(s.into()),
        PropertyValue::Real(r) => BacnetValue::Real(r),
        PropertyValue::Double(d) => BacnetValue::Double(d),
        PropertyValue::Enumerated(e) => BacnetValue::Enumerated(e),
        PropertyValue::OctetString(_) => BacnetValue::Other("an octet string".into()),
        PropertyValue::CharacterString(_) => BacnetValue::Other("a character string".into()),
        PropertyValue::BitString { .. } => BacnetValue::Other("a bit string".into()),
        PropertyValue::Date(_) => BacnetValue::Other("a date".into()),
        PropertyValue::Time(_) => BacnetValue::Other("a time".into()),
        PropertyValue::ObjectIdentifier(_) => BacnetValue::Other("an object identifier".into()),
        _ => BacnetValue::Other("a constructed value".into()),
    }
}

/// Every application value in an encoded property value, in order.
fn decode_all(data: &[u8]) -> Result<Vec<BacnetValue>, String> {
    let mut out = Vec::new();
    let mut offset = 0;
    while offset < data.len() {
        let (v, next) = decode_application_value(data, offset).map_err(|e| e.to_string())?;
        if next <= offset {
            return Err("the value's encoding does not advance".into());
        }
        out.push(bacnet_value(v));
        offset = next;
    }
    Ok(out)
}

/// One value: a list or nothing is the wrong shape for a point.
fn single(values: Vec<BacnetValue>) -> BacnetValue {
    match values.len() {
        1 => values.into_iter().next().unwrap_or(BacnetValue::Null),
        0 => BacnetValue::Other("an empty value".into()),
        n => BacnetValue::Other(format!("a list of {n} values")),
    }
}

impl BacnetDevice {
    /// A client of the device (its socket opens on first use).
    pub fn new(target: BacnetTarget, options: ClientOptions) -> Self {
        BacnetDevice {
            target,
            timeout: options.timeout(),
            client: None,
            rpm: true,
        }
    }

    /// Where the device is.
    pub fn target(&self) -> BacnetTarget {
        self.target
    }

    fn name(&self) -> String {
        format!("BACnet device {}", self.target.address)
    }

    fn error(&self, e: BacnetErr) -> DeviceError {
        let device = self.name();
        match e {
            BacnetErr::Remote(RemoteError::Abort { reason })
                if reason == AbortReason::TSM_TIMEOUT =>
            {
                DeviceError::Timeout {
                    device,
                    timeout: self.timeout,
                }
            }
            BacnetErr::Timeout(_) => DeviceError::Timeout {
                device,
                timeout: self.timeout,
            },
            BacnetErr::Remote(RemoteError::Abort { reason }) => DeviceError::BacnetAbort {
                device,
                reason: reason.to_raw(),
            },
            BacnetErr::Remote(RemoteError::Reject { reason }) => DeviceError::BacnetReject {
                device,
                reason: reason.to_raw(),
            },
            BacnetErr::Remote(RemoteError::Error { class, code })
            | BacnetErr::Structured { class, code, .. } => DeviceError::BacnetError {
                device,
                class: class_name(class),
                code: code_name(code),
            },
            BacnetErr::Transport(io) if io.kind() == std::io::ErrorKind::ConnectionRefused => {
                DeviceError::Refused { device }
            }
            BacnetErr::Transport(io) => DeviceError::Io {
                device,
                reason: io.to_string(),
            },
            other => DeviceError::Malformed {
                device,
                detail: other.to_string(),
            },
        }
    }

    async fn open(&mut self) -> Result<&BACnetClient<BipTransport>, DeviceError> {
        if self.client.is_none() {
            let bind = self
                .target
                .bind
                .unwrap_or(SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, 0));
            let timeout_ms = u64::try_from(self.timeout.as_millis()).unwrap_or(u64::MAX);
            let build = BACnetClient::bip_builder()
                .interface(*bind.ip())
                .port(bind.port())
                .apdu_timeout_ms(timeout_ms)
                .apdu_retries(0)
                .build();
            let client = match tokio::time::timeout(self.timeout, build).await {
                Err(_) => {
                    return Err(DeviceError::Timeout {
                        device: self.name(),
                        timeout: self.timeout,
                    });
                }
                Ok(Err(e)) => {
                    return Err(DeviceError::Io {
                        device: self.name(),
                        reason: format!("cannot open a BACnet/IP socket on {bind}: {e}"),
                    });
                }
                Ok(Ok(c)) => c,
            };
            self.client = Some(client);
        }
        self.client.as_ref().ok_or_else(|| DeviceError::Io {
            device: format!("BACnet device {}", self.target.address),
            reason: "no socket".into(),
        })
    }

    fn address(point: &Point) -> Result<(&BacnetAddress, ObjectIdentifier), DeviceError> {
        let a = point.bacnet().ok_or_else(|| DeviceError::Unsupported {
            point: point.name.clone(),
            what: "is not a BACnet point".into(),
        })?;
        let oid = ObjectIdentifier::new(ObjectType::from_raw(a.object_type.number()), a.instance)
            .map_err(|e| DeviceError::Unsupported {
            point: point.name.clone(),
            what: format!("has no valid object identifier: {e}"),
        })?;
        Ok((a, oid))
    }

    /// Reads one property (an array element when `index` is given), as its values.
    async fn read_property(
        &mut self,
        oid: ObjectIdentifier,
        property: PropertyId,
        index: Option<u32>,
    ) -> Result<Vec<BacnetValue>, DeviceError> {
        let device = mac(self.target.address);
        let timeout = self.timeout;
        let client = self.open().await?;
        let read = client.read_property(
            &device,
            oid,
            PropertyIdentifier::from_raw(property.0),
            index,
        );
        // The APDU time-out already bounds the request; this one bounds everything else.
        let outcome = tokio::time::timeout(timeout + timeout, read).await;
        match outcome {
            Err(_) => Err(DeviceError::Timeout {
                device: self.name(),
                timeout,
            }),
            Ok(Err(e)) => Err(self.error(e)),
            Ok(Ok(ack)) => {
                decode_all(&ack.property_value).map_err(|detail| DeviceError::Malformed {
                    device: self.name(),
                    detail,
                })
            }
        }
    }

    async fn write_property(
        &mut self,
        oid: ObjectIdentifier,
        property: PropertyId,
        value: &BacnetValue,
        priority: Option<u8>,
    ) -> Result<(), DeviceError> {
        let mut buf = BytesMut::new();
        encode_property_value(&mut buf, &property_value(value)).map_err(|e| {
            DeviceError::Malformed {
                device: self.name(),
                detail: format!("cannot encode {value:?}: {e}"),
            }
        })?;
        let device = mac(self.target.address);
        let timeout = self.timeout;
        let client = self.open().await?;
        let write = client.write_property(
            &device,
            oid,
            PropertyIdentifier::from_raw(property.0),
            None,
            buf.to_vec(),
            priority,
        );
        match tokio::time::timeout(timeout + timeout, write).await {
            Err(_) => Err(DeviceError::Timeout {
                device: self.name(),
                timeout,
            }),
            Ok(Err(e)) => Err(self.error(e)),
            Ok(Ok(())) => Ok(()),
        }
    }

    async fn read_multiple(
        &mut self,
        points: &[&Point],
    ) -> Result<Vec<Result<RawValue, DeviceError>>, DeviceError> {
        let mut specs = Vec::with_capacity(points.len());
        for p in points {
            let (a, oid) = Self::address(p)?;
            specs.push(ReadAccessSpecification {
                object_identifier: oid,
                list_of_property_references: vec![PropertyReference {
                    property_identifier: PropertyIdentifier::from_raw(a.property.0),
                    property_array_index: None,
                }],
            });
        }
        let device = mac(self.target.address);
        let timeout = self.timeout;
        let client = self.open().await?;
        let read = client.read_property_multiple(&device, specs);
        let ack = match tokio::time::timeout(timeout + timeout, read).await {
            Err(_) => {
                return Err(DeviceError::Timeout {
                    device: self.name(),
                    timeout,
                });
            }
            Ok(Err(e)) => return Err(self.error(e)),
            Ok(Ok(ack)) => ack,
        };
        let results = ack.list_of_read_access_results;
        let mut out = Vec::with_capacity(points.len());
        for (i, p) in points.iter().enumerate() {
            let (_, oid) = Self::address(p)?;
            let element = results
                .get(i)
                .filter(|r| r.object_identifier == oid)
                .and_then(|r| r.list_of_results.first());
            let Some(element) = element else {
                out.push(Err(DeviceError::Malformed {
                    device: self.name(),
                    detail: format!(
                        "no result for \"{}\" in the ReadPropertyMultiple reply",
                        p.name
                    ),
                }));
                continue;
            };
            out.push(match (&element.property_value, element.error) {
                (Some(bytes), _) => decode_all(bytes)
                    .map(|v| RawValue::Bacnet(single(v)))
                    .map_err(|detail| DeviceError::Malformed {
                        device: self.name(),
                        detail,
                    }),
                (None, Some((class, code))) => Err(DeviceError::BacnetError {
                    device: self.name(),
                    class: class_name(class),
                    code: code_name(code),
                }),
                (None, None) => Err(DeviceError::Malformed {
                    device: self.name(),
                    detail: format!("an empty result for \"{}\"", p.name),
                }),
            });
        }
        Ok(out)
    }
}

fn class_name(c: ErrorClass) -> String {
    c.name()
        .map(|n| n.to_ascii_lowercase().replace('_', "-"))
        .unwrap_or_else(|| c.to_raw().to_string())
}

fn code_name(c: ErrorCode) -> String {
    c.name()
        .map(|n| n.to_ascii_lowercase().replace('_', "-"))
        .unwrap_or_else(|| c.to_raw().to_string())
}

impl FieldDevice for BacnetDevice {
    async fn connect(&mut self) -> Result<(), DeviceError> {
        self.open().await.map(|_| ())
    }

    async fn disconnect(&mut self) {
        if let Some(mut client) = self.client.take() {
            // Best effort: stopping only releases our own socket and tasks.
            let _ = tokio::time::timeout(self.timeout, client.stop()).await;
        }
    }

    async fn read(&mut self, point: &Point) -> Result<RawValue, DeviceError> {
        let (a, oid) = Self::address(point)?;
        let property = a.property;
        self.read_property(oid, property, None)
            .await
            .map(|v| RawValue::Bacnet(single(v)))
    }

    async fn read_all(
        &mut self,
        points: &[&Point],
    ) -> Result<Vec<Result<RawValue, DeviceError>>, DeviceError> {
        if self.rpm && points.len() > 1 {
            match self.read_multiple(points).await {
                // A device without ReadPropertyMultiple rejects it or calls it unsupported.
                Err(DeviceError::BacnetReject { .. }) => self.rpm = false,
                Err(DeviceError::BacnetError { ref code, .. })
                    if code == "service-request-denied"
                        || code == "optional-functionality-not-supported" =>
                {
                    self.rpm = false
                }
                other => return other,
            }
            tracing::info!(device = %self.name(), "no ReadPropertyMultiple; reading points one by one");
        }
        let mut out = Vec::with_capacity(points.len());
        for p in points {
            match self.read(p).await {
                Err(e) if e.is_unreachable() => return Err(e),
                r => out.push(r),
            }
        }
        Ok(out)
    }

    async fn write(&mut self, point: &Point, value: &RawValue) -> Result<(), DeviceError> {
        let (a, oid) = Self::address(point)?;
        let (property, priority) = (a.property, a.priority);
        let RawValue::Bacnet(v) = value else {
            return Err(DeviceError::Unsupported {
                point: point.name.clone(),
                what: format!("cannot write {value:?} to a BACnet property"),
            });
        };
        self.write_property(oid, property, v, priority).await
    }

    async fn relinquish(&mut self, point: &Point) -> Result<(), DeviceError> {
        let (a, oid) = Self::address(point)?;
        match a.priority {
            Some(p) => {
                let property = a.property;
                self.write_property(oid, property, &BacnetValue::Null, Some(p))
                    .await
            }
            // Written without a priority: there is no slot to give back.
            None => Ok(()),
        }
    }

    async fn read_command_slot(&mut self, point: &Point) -> Result<Option<RawValue>, DeviceError> {
        let (a, oid) = Self::address(point)?;
        let Some(p) = a.priority else {
            return Ok(None);
        };
        self.read_property(oid, PropertyId::PRIORITY_ARRAY, Some(u32::from(p)))
            .await
            .map(|v| Some(RawValue::Bacnet(single(v))))
    }

    async fn priority_array(
        &mut self,
        point: &Point,
    ) -> Result<Option<Vec<RawValue>>, DeviceError> {
        let (_, oid) = Self::address(point)?;
        let values = self
            .read_property(oid, PropertyId::PRIORITY_ARRAY, None)
            .await?;
        if values.len() != 16 {
            return Err(DeviceError::Malformed {
                device: self.name(),
                detail: format!(
                    "the priority array of \"{}\" has {} entries, not 16",
                    point.name,
                    values.len()
                ),
            });
        }
        Ok(Some(values.into_iter().map(RawValue::Bacnet).collect()))
    }
}
