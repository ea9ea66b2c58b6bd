//! An emulated device served over Modbus TCP (tokio-modbus's server), its registers views of
//! the shared [`Emulated`] state.

use std::future;
use std::net::SocketAddr;
use std::sync::Arc;

use tokio::net::TcpListener;
use tokio::sync::{mpsc, oneshot};
use tokio::task::JoinHandle;
use tokio_modbus::server::tcp::{Server, accept_tcp_connection};
use tokio_modbus::{ExceptionCode, Request, Response, SlaveRequest};

use super::{Emulated, Refusal, Served};
use crate::codec::{self, RawValue};
use crate::points::{self, DataType, ModbusPoint, Point, RegisterKind};

/// The priority slot Modbus writes command (Modbus has no priorities of its own).
pub const MODBUS_PRIORITY: u8 = 16;

/// The register map of one device: its points, read and written through the shared state.
#[derive(Clone)]
struct Service {
    device: Emulated,
    points: Arc<Vec<Point>>,
    /// Held by every copy (one per connection); `stop` waits until all are dropped, i.e.
    /// until every connection is closed.
    _alive: mpsc::Sender<()>,
}

/// One point's place in a table.
fn span(p: &Point) -> Option<(RegisterKind, u16, u16)> {
    p.modbus()
        .map(|m| (m.register, m.address, m.data_type.words()))
}

impl Service {
    /// The points of a table covering `addr..addr+count`, each once, in address order; an
    /// address no point covers is an illegal data address.
    fn covering(
        &self,
        kind: RegisterKind,
        addr: u16,
        count: u16,
    ) -> Result<Vec<&Point>, ExceptionCode> {
        if count == 0 {
            return Err(ExceptionCode::IllegalDataValue);
        }
        let end = u32::from(addr) + u32::from(count);
        let mut out: Vec<&Point> = Vec::new();
        let mut a = u32::from(addr);
        while a < end {
            let p = self
                .points
                .iter()
                .find(|p| {
                    span(p).is_some_and(|(k, start, n)| {
                        k == kind && u32::from(start) <= a && a < u32::from(start) + u32::from(n)
                    })
                })
                .ok_or(ExceptionCode::IllegalDataAddress)?;
            let (_, start, n) = span(p).ok_or(ExceptionCode::IllegalDataAddress)?;
            out.push(p);
            a = u32::from(start) + u32::from(n);
        }
        Ok(out)
    }

    /// What a point holds now, as the device encodes it.
    fn raw(&self, p: &Point) -> Result<RawValue, ExceptionCode> {
        let served = {
            let mut s = self.device.lock();
            s.count_request();
            s.serve(p.role)
        };
        match served {
            Served::Value(w) => Ok(codec::device_raw(p, Some(p.units.from_wire(w)))),
            Served::Raw(v) => Ok(codec::device_raw(p, Some(v))),
            Served::NoValue => Ok(codec::device_raw(p, None)),
            Served::Error => Err(ExceptionCode::ServerDeviceFailure),
        }
    }

    fn read_words(
        &self,
        kind: RegisterKind,
        addr: u16,
        count: u16,
    ) -> Result<Vec<u16>, ExceptionCode> {
        let mut words = Vec::with_capacity(usize::from(count));
        for p in self.covering(kind, addr, count)? {
            let Some((_, start, _)) = span(p) else {
                return Err(ExceptionCode::IllegalDataAddress);
            };
            let RawValue::Words(w) = self.raw(p)? else {
                return Err(ExceptionCode::ServerDeviceFailure);
            };
            for (i, word) in w.into_iter().enumerate() {
                let at = u32::from(start) + i as u32;
                if at >= u32::from(addr) && at < u32::from(addr) + u32::from(count) {
                    words.push(word);
                }
            }
        }
        Ok(words)
    }

    fn read_bits(
        &self,
        kind: RegisterKind,
        addr: u16,
        count: u16,
    ) -> Result<Vec<bool>, ExceptionCode> {
        self.covering(kind, addr, count)?
            .into_iter()
            .map(|p| match self.raw(p)? {
                RawValue::Bit(b) => Ok(b),
                _ => Err(ExceptionCode::ServerDeviceFailure),
            })
            .collect()
    }

    /// A write of whole points (one, or several side by side in one request, as integrators
    /// write both set points with one FC16): for each, words that release it, or a value the
    /// device accepts. Every point is checked before any is written.
    fn write(
        &self,
        kind: RegisterKind,
        addr: u16,
        raw: RawValue,
        count: u16,
    ) -> Result<(), ExceptionCode> {
        let covered = self.covering(kind, addr, count)?;
        let mut writes = Vec::with_capacity(covered.len());
        let mut at = addr;
        for p in covered {
            let Some(m) = p.modbus() else {
                return Err(ExceptionCode::IllegalDataAddress);
            };
            // Whole points only: a request starting or ending inside one is refused.
            let n = m.data_type.words();
            if m.address != at || u32::from(at) + u32::from(n) > u32::from(addr) + u32::from(count)
            {
                return Err(ExceptionCode::IllegalDataAddress);
            }
            let part = match &raw {
                RawValue::Words(w) => {
                    let from = usize::from(at - addr);
                    RawValue::Words(w[from..from + usize::from(n)].to_vec())
                }
                other => other.clone(),
            };
            writes.push((p.role, Self::value_of(p, m, &part)?));
            at += n;
        }
        let mut s = self.device.lock();
        s.count_request();
        for (role, value) in writes {
            s.write(role, MODBUS_PRIORITY, value).map_err(|r| match r {
                Refusal::ReadOnly => ExceptionCode::IllegalDataAddress,
                Refusal::OutOfRange => ExceptionCode::IllegalDataValue,
                Refusal::Failing => ExceptionCode::ServerDeviceFailure,
            })?;
        }
        Ok(())
    }

    /// What a write of `raw` to point `p` commands: `None` releases it (its release value;
    /// any NaN in a float register, quiet or signalling, whatever its sign), else the value.
    fn value_of(
        p: &Point,
        m: &crate::points::ModbusAddress,
        raw: &RawValue,
    ) -> Result<Option<f64>, ExceptionCode> {
        let release = m
            .release_raw
            .map(|r| codec::raw_int_words(m.data_type, m.word_order, r));
        if let (RawValue::Words(w), Some(rel)) = (raw, &release)
            && w == rel
        {
            return Ok(None);
        }
        match codec::decode(p, raw) {
            Ok(v) => Ok(Some(v)),
            Err(e)
                if matches!(m.data_type, DataType::F32 | DataType::F64)
                    && e.reason() == codec::RejectReason::NotANumber =>
            {
                Ok(None)
            }
            Err(_) => Err(ExceptionCode::IllegalDataValue),
        }
    }

    fn handle(&self, request: Request<'static>) -> Result<Response, ExceptionCode> {
        use RegisterKind::*;
        match request {
            Request::ReadHoldingRegisters(a, n) => self
                .read_words(Holding, a, n)
                .map(Response::ReadHoldingRegisters),
            Request::ReadInputRegisters(a, n) => self
                .read_words(Input, a, n)
                .map(Response::ReadInputRegisters),
            Request::ReadCoils(a, n) => self.read_bits(Coil, a, n).map(Response::ReadCoils),
            Request::ReadDiscreteInputs(a, n) => self
                .read_bits(DiscreteInput, a, n)
                .map(Response::ReadDiscreteInputs),
            Request::WriteSingleRegister(a, w) => self
                .write(Holding, a, RawValue::Words(vec![w]), 1)
                .map(|()| Response::WriteSingleRegister(a, w)),
            Request::WriteMultipleRegisters(a, words) => {
                let n = u16::try_from(words.len()).map_err(|_| ExceptionCode::IllegalDataValue)?;
                self.write(Holding, a, RawValue::Words(words.into_owned()), n)
                    .map(|()| Response::WriteMultipleRegisters(a, n))
            }
            Request::WriteSingleCoil(a, b) => self
                .write(Coil, a, RawValue::Bit(b), 1)
                .map(|()| Response::WriteSingleCoil(a, b)),
            _ => Err(ExceptionCode::IllegalFunction),
        }
    }
}

impl tokio_modbus::server::Service for Service {
    type Request = SlaveRequest<'static>;
    type Response = Option<Response>;
    type Exception = ExceptionCode;
    type Future = future::Ready<Result<Option<Response>, ExceptionCode>>;

    fn call(&self, req: Self::Request) -> Self::Future {
        if self.device.lock().silent() {
            return future::ready(Ok(None));
        }
        future::ready(self.handle(req.request).map(Some))
    }
}

/// An emulated device served as a Modbus TCP server (any unit id is answered).
#[derive(Debug)]
pub struct ModbusServer {
    address: SocketAddr,
    stop: Option<oneshot::Sender<()>>,
    task: Option<JoinHandle<()>>,
    connections: Option<mpsc::Receiver<()>>,
}

/// A Modbus server that did not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModbusServerError {
    /// A layout point does not validate.
    #[error("emulated device layout: {0}")]
    Layout(String),
    /// The listener did not start.
    #[error("cannot serve Modbus TCP on {address}: {reason}")]
    Start {
        /// The address.
        address: SocketAddr,
        /// Why.
        reason: String,
    },
}

impl ModbusServer {
    /// Serves `device` with the register `layout` on `address` (port 0 picks a free one).
    pub async fn start(
        device: &Emulated,
        layout: &[ModbusPoint],
        address: SocketAddr,
    ) -> Result<ModbusServer, ModbusServerError> {
        let points = layout
            .iter()
            .map(|p| points::modbus_point_unchecked(p).map_err(ModbusServerError::Layout))
            .collect::<Result<Vec<_>, _>>()?;
        let listener = TcpListener::bind(address)
            .await
            .map_err(|e| ModbusServerError::Start {
                address,
                reason: e.to_string(),
            })?;
        let bound = listener
            .local_addr()
            .map_err(|e| ModbusServerError::Start {
                address,
                reason: e.to_string(),
            })?;
        let (alive, connections) = mpsc::channel::<()>(1);
        let service = Service {
            device: device.clone(),
            points: Arc::new(points),
            _alive: alive,
        };
        let (stop, stopped) = oneshot::channel::<()>();
        let server = Server::new(listener);
        let task = tokio::spawn(async move {
            let on_connected = move |stream, peer| {
                let service = service.clone();
                future::ready(accept_tcp_connection(stream, peer, move |_| {
                    Ok(Some(service.clone()))
                }))
            };
            let on_error =
                |e| tracing::debug!(error = %e, "Modbus connection closed with an error");
            let abort = async move {
                let _ = stopped.await;
            };
            // Dropping `serve` (on abort) cancels every connection's task as well.
            if let Err(e) = server.serve_until(&on_connected, on_error, abort).await {
                tracing::warn!(error = %e, "emulated Modbus server stopped");
            }
        });
        Ok(ModbusServer {
            address: bound,
            stop: Some(stop),
            task: Some(task),
            connections: Some(connections),
        })
    }

    /// Where the device answers.
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Stops answering: closes the listener and every connection.
    pub async fn stop(mut self) {
        self.shutdown().await;
    }

    async fn shutdown(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(task) = self.task.take() {
            let _ = task.await;
        }
        // The connections' tasks end on a cancellation of their own: wait for them, so a
        // client sees the device gone as soon as `stop` returns.
        if let Some(mut connections) = self.connections.take() {
            let closed = async { while connections.recv().await.is_some() {} };
            if tokio::time::timeout(std::time::Duration::from_secs(5), closed)
                .await
                .is_err()
            {
                tracing::warn!(address = %self.address, "emulated Modbus connections still open after 5 s");
            }
        }
    }
}

impl Drop for ModbusServer {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
    }
}
