//! Clients of field devices: the [`FieldDevice`] trait and its BACnet/IP and Modbus TCP
//! implementations.
//!
//! Every request has a time-out. A device that refuses the connection or does not answer
//! gives [`DeviceError::is_unreachable`] errors (the gateway then reports the zone offline);
//! a device that answers with an error reply gives the other variants (the reading is
//! rejected and counted, the device stays online).

use std::future::Future;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::codec::RawValue;
use crate::points::Point;

mod bacnet;
mod modbus;

pub use bacnet::{BacnetDevice, BacnetTarget};
pub use modbus::{ModbusDevice, ModbusTarget};

/// A request to a device that did not succeed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DeviceError {
    /// The device refused the connection.
    #[error("{device} refused the connection: is the device up, and its address and port right?")]
    Refused {
        /// The device's address.
        device: String,
    },
    /// No answer in time.
    #[error("{device} did not answer within {timeout:?}")]
    Timeout {
        /// The device's address.
        device: String,
        /// The time-out.
        timeout: Duration,
    },
    /// The connection failed otherwise.
    #[error("lost the connection to {device}: {reason}")]
    Io {
        /// The device's address.
        device: String,
        /// The operating system's message.
        reason: String,
    },
    /// A Modbus exception reply.
    #[error("{device} answered with Modbus exception {code} ({name})")]
    ModbusException {
        /// The device's address.
        device: String,
        /// The exception code.
        code: u8,
        /// Its name.
        name: String,
    },
    /// A BACnet Error PDU.
    #[error("{device} answered with BACnet error {class}/{code}")]
    BacnetError {
        /// The device's address.
        device: String,
        /// The error class.
        class: String,
        /// The error code.
        code: String,
    },
    /// A BACnet Reject PDU.
    #[error("{device} rejected the request (BACnet reject reason {reason})")]
    BacnetReject {
        /// The device's address.
        device: String,
        /// The reject reason.
        reason: u8,
    },
    /// A BACnet Abort PDU.
    #[error("{device} aborted the request (BACnet abort reason {reason})")]
    BacnetAbort {
        /// The device's address.
        device: String,
        /// The abort reason.
        reason: u8,
    },
    /// A reply that could not be understood.
    #[error("{device} sent a reply that could not be understood: {detail}")]
    Malformed {
        /// The device's address.
        device: String,
        /// What was wrong.
        detail: String,
    },
    /// The point cannot do what was asked (e.g. revert a Modbus point without a default).
    #[error("point \"{point}\": {what}")]
    Unsupported {
        /// The point.
        point: String,
        /// What it cannot do.
        what: String,
    },
}

impl DeviceError {
    /// Whether the device could not be reached (refused, time-out, broken connection), as
    /// opposed to a device that answered with an error.
    pub fn is_unreachable(&self) -> bool {
        matches!(
            self,
            DeviceError::Refused { .. } | DeviceError::Timeout { .. } | DeviceError::Io { .. }
        )
    }
}

/// Per-request settings of a client.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClientOptions {
    /// How long a request (and a connection attempt) may take, ms.
    #[serde(default = "ClientOptions::default_timeout_ms")]
    pub timeout_ms: u64,
}

impl ClientOptions {
    fn default_timeout_ms() -> u64 {
        1_000
    }

    /// The time-out as a duration.
    pub fn timeout(&self) -> Duration {
        Duration::from_millis(self.timeout_ms)
    }
}

impl Default for ClientOptions {
    fn default() -> Self {
        ClientOptions {
            timeout_ms: Self::default_timeout_ms(),
        }
    }
}

/// A field device the gateway reads and writes, protocol hidden.
///
/// Values are raw ([`RawValue`]); [`crate::codec`] decodes and encodes them. Implementations
/// must put a time-out on every request and never panic on what the device sends.
pub trait FieldDevice: Send {
    /// (Re)opens the connection (Modbus: TCP; BACnet: the UDP socket). Requests open it
    /// themselves when needed; this lets a caller probe after an outage.
    fn connect(&mut self) -> impl Future<Output = Result<(), DeviceError>> + Send;

    /// Closes the connection (requests reopen it).
    fn disconnect(&mut self) -> impl Future<Output = ()> + Send;

    /// Reads a point.
    fn read(&mut self, point: &Point)
    -> impl Future<Output = Result<RawValue, DeviceError>> + Send;

    /// Reads several points, one result each, in order; an unreachable device fails the
    /// whole call. The default reads them one by one.
    fn read_all(
        &mut self,
        points: &[&Point],
    ) -> impl Future<Output = Result<Vec<Result<RawValue, DeviceError>>, DeviceError>> + Send {
        async move {
            let mut out = Vec::with_capacity(points.len());
            for p in points {
                match self.read(p).await {
                    Err(e) if e.is_unreachable() => return Err(e),
                    r => out.push(r),
                }
            }
            Ok(out)
        }
    }

    /// Writes a point (BACnet: at the point's priority, if it has one).
    fn write(
        &mut self,
        point: &Point,
        value: &RawValue,
    ) -> impl Future<Output = Result<(), DeviceError>> + Send;

    /// Gives a written point back: BACnet writes NULL at the point's priority; Modbus writes
    /// the point's release value or its default.
    fn relinquish(&mut self, point: &Point)
    -> impl Future<Output = Result<(), DeviceError>> + Send;

    /// The value in the point's own command slot (BACnet: its priority's entry of the
    /// priority array; NULL when free), or `None` where the protocol has no slots.
    fn read_command_slot(
        &mut self,
        point: &Point,
    ) -> impl Future<Output = Result<Option<RawValue>, DeviceError>> + Send;

    /// The whole priority array of the point's object (16 entries), or `None` where the
    /// protocol has none.
    fn priority_array(
        &mut self,
        point: &Point,
    ) -> impl Future<Output = Result<Option<Vec<RawValue>>, DeviceError>> + Send;
}

/// Either protocol's client, for a gateway whose protocol is chosen by configuration.
#[derive(Debug)]
pub enum AnyDevice {
    /// A BACnet/IP device.
    Bacnet(BacnetDevice),
    /// A Modbus TCP device.
    Modbus(ModbusDevice),
}

impl FieldDevice for AnyDevice {
    async fn connect(&mut self) -> Result<(), DeviceError> {
        match self {
            AnyDevice::Bacnet(d) => d.connect().await,
            AnyDevice::Modbus(d) => d.connect().await,
        }
    }

    async fn disconnect(&mut self) {
        match self {
            AnyDevice::Bacnet(d) => d.disconnect().await,
            AnyDevice::Modbus(d) => d.disconnect().await,
        }
    }

    async fn read(&mut self, point: &Point) -> Result<RawValue, DeviceError> {
        match self {
            AnyDevice::Bacnet(d) => d.read(point).await,
            AnyDevice::Modbus(d) => d.read(point).await,
        }
    }

    async fn read_all(
        &mut self,
        points: &[&Point],
    ) -> Result<Vec<Result<RawValue, DeviceError>>, DeviceError> {
        match self {
            AnyDevice::Bacnet(d) => d.read_all(points).await,
            AnyDevice::Modbus(d) => d.read_all(points).await,
        }
    }

    async fn write(&mut self, point: &Point, value: &RawValue) -> Result<(), DeviceError> {
        match self {
            AnyDevice::Bacnet(d) => d.write(point, value).await,
            AnyDevice::Modbus(d) => d.write(point, value).await,
        }
    }

    async fn relinquish(&mut self, point: &Point) -> Result<(), DeviceError> {
        match self {
            AnyDevice::Bacnet(d) => d.relinquish(point).await,
            AnyDevice::Modbus(d) => d.relinquish(point).await,
        }
    }

    async fn read_command_slot(&mut self, point: &Point) -> Result<Option<RawValue>, DeviceError> {
        match self {
            AnyDevice::Bacnet(d) => d.read_command_slot(point).await,
            AnyDevice::Modbus(d) => d.read_command_slot(point).await,
        }
    }

    async fn priority_array(
        &mut self,
        point: &Point,
    ) -> Result<Option<Vec<RawValue>>, DeviceError> {
        match self {
            AnyDevice::Bacnet(d) => d.priority_array(point).await,
            AnyDevice::Modbus(d) => d.priority_array(point).await,
        }
    }
}
