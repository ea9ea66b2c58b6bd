//! The Modbus TCP client (tokio-modbus).

use std::net::SocketAddr;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use tokio_modbus::client::{Client, Context};
use tokio_modbus::{ExceptionCode, Request, Response, Slave};

use super::{ClientOptions, DeviceError, FieldDevice};
use crate::codec::{self, RawValue};
use crate::points::{ModbusAddress, Point, RegisterKind};

/// Where a Modbus TCP device is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModbusTarget {
    /// The device's IP address and port (502 is the standard port).
    pub address: SocketAddr,
    /// The unit identifier (slave id) of the device behind the address; 1 when absent.
    #[serde(default = "ModbusTarget::default_unit_id")]
    pub unit_id: u8,
}

impl ModbusTarget {
    fn default_unit_id() -> u8 {
        1
    }
}

/// A Modbus TCP device.
pub struct ModbusDevice {
    target: ModbusTarget,
    timeout: Duration,
    ctx: Option<Context>,
}

impl std::fmt::Debug for ModbusDevice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ModbusDevice")
            .field("target", &self.target)
            .field("timeout", &self.timeout)
            .field("connected", &self.ctx.is_some())
            .finish()
    }
}

fn exception_name(code: ExceptionCode) -> String {
    match code {
        ExceptionCode::IllegalFunction => "illegal function".into(),
        ExceptionCode::IllegalDataAddress => "illegal data address".into(),
        ExceptionCode::IllegalDataValue => "illegal data value".into(),
        ExceptionCode::ServerDeviceFailure => "server device failure".into(),
        ExceptionCode::Acknowledge => "acknowledge".into(),
        ExceptionCode::ServerDeviceBusy => "server device busy".into(),
        ExceptionCode::MemoryParityError => "memory parity error".into(),
        ExceptionCode::GatewayPathUnavailable => "gateway path unavailable".into(),
        ExceptionCode::GatewayTargetDevice => "gateway target device failed to respond".into(),
        ExceptionCode::Custom(c) => format!("code {c}"),
    }
}

impl ModbusDevice {
    /// A client of the device (it connects on first use).
    pub fn new(target: ModbusTarget, options: ClientOptions) -> Self {
        ModbusDevice {
            target,
            timeout: options.timeout(),
            ctx: None,
        }
    }

    /// Where the device is.
    pub fn target(&self) -> ModbusTarget {
        self.target
    }

    fn name(&self) -> String {
        format!(
            "Modbus device {} unit {}",
            self.target.address, self.target.unit_id
        )
    }

    async fn open(&mut self) -> Result<&mut Context, DeviceError> {
        if self.ctx.is_none() {
            let connect = tokio_modbus::client::tcp::connect_slave(
                self.target.address,
                Slave(self.target.unit_id),
            );
            let ctx = match tokio::time::timeout(self.timeout, connect).await {
                Err(_) => {
                    return Err(DeviceError::Timeout {
                        device: self.name(),
                        timeout: self.timeout,
                    });
                }
                Ok(Err(e)) if e.kind() == std::io::ErrorKind::ConnectionRefused => {
                    return Err(DeviceError::Refused {
                        device: self.name(),
                    });
                }
                Ok(Err(e)) => {
                    return Err(DeviceError::Io {
                        device: self.name(),
                        reason: e.to_string(),
                    });
                }
                Ok(Ok(ctx)) => ctx,
            };
            self.ctx = Some(ctx);
        }
        // Just set when it was None.
        self.ctx.as_mut().ok_or_else(|| DeviceError::Io {
            device: format!("Modbus device {}", self.target.address),
            reason: "no connection".into(),
        })
    }

    /// Runs one request with the time-out; a time-out or a transport error drops the
    /// connection (a late reply would otherwise be taken for the next request's).
    async fn call(&mut self, request: Request<'static>) -> Result<Response, DeviceError> {
        let timeout = self.timeout;
        let name = self.name();
        let ctx = self.open().await?;
        let outcome = tokio::time::timeout(timeout, ctx.call(request)).await;
        match outcome {
            Err(_) => {
                self.ctx = None;
                Err(DeviceError::Timeout {
                    device: name,
                    timeout,
                })
            }
            Ok(Err(tokio_modbus::Error::Transport(e))) => {
                self.ctx = None;
                Err(if e.kind() == std::io::ErrorKind::ConnectionRefused {
                    DeviceError::Refused { device: name }
                } else {
                    DeviceError::Io {
                        device: name,
                        reason: e.to_string(),
                    }
                })
            }
            Ok(Err(tokio_modbus::Error::Protocol(e))) => {
                self.ctx = None;
                Err(DeviceError::Malformed {
                    device: name,
                    detail: e.to_string(),
                })
            }
            Ok(Ok(Err(code))) => Err(DeviceError::ModbusException {
                device: name,
                code: u8::from(code),
                name: exception_name(code),
            }),
            Ok(Ok(Ok(response))) => Ok(response),
        }
    }

    fn unexpected(&self, point: &Point, response: &Response) -> DeviceError {
        DeviceError::Malformed {
            device: self.name(),
            detail: format!("unexpected reply {response:?} for \"{}\"", point.name),
        }
    }

    fn address(point: &Point) -> Result<&ModbusAddress, DeviceError> {
        point.modbus().ok_or_else(|| DeviceError::Unsupported {
            point: point.name.clone(),
            what: "is not a Modbus point".into(),
        })
    }

    async fn write_raw(&mut self, point: &Point, value: &RawValue) -> Result<(), DeviceError> {
        let a = Self::address(point)?.clone();
        let request = match (a.register, value) {
            (RegisterKind::Coil, RawValue::Bit(b)) => Request::WriteSingleCoil(a.address, *b),
            (RegisterKind::Holding, RawValue::Words(w)) if w.len() == 1 => {
                Request::WriteSingleRegister(a.address, w[0])
            }
            (RegisterKind::Holding, RawValue::Words(w)) if !w.is_empty() => {
                Request::WriteMultipleRegisters(a.address, w.clone().into())
            }
            (kind, v) => {
                return Err(DeviceError::Unsupported {
                    point: point.name.clone(),
                    what: format!("cannot write {v:?} to a {}", kind.name()),
                });
            }
        };
        // tokio-modbus checks that the reply matches the request.
        self.call(request).await.map(|_| ())
    }
}

impl FieldDevice for ModbusDevice {
    async fn connect(&mut self) -> Result<(), DeviceError> {
        self.ctx = None;
        self.open().await.map(|_| ())
    }

    async fn disconnect(&mut self) {
        if let Some(mut ctx) = self.ctx.take() {
            // Best effort: the peer may already be gone.
            let _ = tokio::time::timeout(self.timeout, ctx.disconnect()).await;
        }
    }

    async fn read(&mut self, point: &Point) -> Result<RawValue, DeviceError> {
        let a = Self::address(point)?.clone();
        let n = a.data_type.words();
        let request = match a.register {
            RegisterKind::Holding => Request::ReadHoldingRegisters(a.address, n),
            RegisterKind::Input => Request::ReadInputRegisters(a.address, n),
            RegisterKind::Coil => Request::ReadCoils(a.address, 1),
            RegisterKind::DiscreteInput => Request::ReadDiscreteInputs(a.address, 1),
        };
        let response = self.call(request).await?;
        match response {
            Response::ReadHoldingRegisters(w) | Response::ReadInputRegisters(w) => {
                Ok(RawValue::Words(w))
            }
            Response::ReadCoils(ref bits) | Response::ReadDiscreteInputs(ref bits) => bits
                .first()
                .copied()
                .map(RawValue::Bit)
                .ok_or_else(|| self.unexpected(point, &response)),
            other => Err(self.unexpected(point, &other)),
        }
    }

    async fn write(&mut self, point: &Point, value: &RawValue) -> Result<(), DeviceError> {
        self.write_raw(point, value).await
    }

    async fn relinquish(&mut self, point: &Point) -> Result<(), DeviceError> {
        let a = Self::address(point)?.clone();
        let value = if let Some(raw) = a.release_raw {
            RawValue::Words(codec::raw_int_words(a.data_type, a.word_order, raw))
        } else if let Some(d) = point.default {
            codec::encode(point, point.units.to_wire(d)).map_err(|e| DeviceError::Unsupported {
                point: point.name.clone(),
                what: format!("its default cannot be written: {e}"),
            })?
        } else {
            return Err(DeviceError::Unsupported {
                point: point.name.clone(),
                what: "Modbus has no relinquish, and the point has no default or release value"
                    .into(),
            });
        };
        self.write_raw(point, &value).await
    }

    async fn read_command_slot(&mut self, _point: &Point) -> Result<Option<RawValue>, DeviceError> {
        Ok(None)
    }

    async fn priority_array(
        &mut self,
        _point: &Point,
    ) -> Result<Option<Vec<RawValue>>, DeviceError> {
        Ok(None)
    }
}
