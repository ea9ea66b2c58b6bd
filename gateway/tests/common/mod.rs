//! Shared set-up of the gateway's socket tests: emulated devices on loopback, and clients.
#![allow(dead_code)]

use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};
use std::time::Duration;

use vavswarm_gateway::device::{
    BacnetDevice, BacnetTarget, ClientOptions, ModbusDevice, ModbusTarget,
};
use vavswarm_gateway::emulator::{
    BacnetServer, EmulatedZone, ModbusServer, ZoneInit, zone_bacnet_points, zone_modbus_layout,
};
use vavswarm_gateway::gateway::{Gateway, GatewayConfig};
use vavswarm_gateway::points::{DeviceKind, PointMap};

pub mod python;

/// The priority the tests' gateways write at.
pub const PRIORITY: u8 = 12;
/// The BACnet device instance of an emulated zone.
pub const INSTANCE: u32 = 1001;

pub fn loopback(port: u16) -> SocketAddrV4 {
    SocketAddrV4::new(Ipv4Addr::LOCALHOST, port)
}

/// Short, so a test of an absent device does not wait long; loopback answers in well under it.
pub fn options() -> ClientOptions {
    ClientOptions { timeout_ms: 300 }
}

/// A zone as an office at 22.5 °C, 45 %RH, 1.2 kW, the schedule's 65–80 °F in force.
pub fn zone() -> EmulatedZone {
    EmulatedZone::new(ZoneInit {
        temperature_c: 22.5,
        rh_pct: 45.0,
        power_w: 1200.0,
        ..ZoneInit::default()
    })
}

pub async fn bacnet_zone(zone: &EmulatedZone, port: u16) -> BacnetServer {
    BacnetServer::start(
        zone.device(),
        &zone_bacnet_points(PRIORITY),
        INSTANCE,
        loopback(port),
    )
    .await
    .expect("the emulated BACnet device starts")
}

pub async fn modbus_zone(zone: &EmulatedZone, port: u16) -> ModbusServer {
    ModbusServer::start(
        zone.device(),
        &zone_modbus_layout(),
        SocketAddr::V4(loopback(port)),
    )
    .await
    .expect("the emulated Modbus device starts")
}

pub fn bacnet_device(at: SocketAddrV4) -> BacnetDevice {
    BacnetDevice::new(
        BacnetTarget {
            address: at,
            bind: Some(loopback(0)),
        },
        options(),
    )
}

pub fn modbus_device(at: SocketAddr) -> ModbusDevice {
    ModbusDevice::new(
        ModbusTarget {
            address: at,
            unit_id: 1,
        },
        options(),
    )
}

pub fn fast_backoff() -> GatewayConfig {
    GatewayConfig {
        backoff_initial_ms: 1,
        backoff_max_ms: 20,
        ..GatewayConfig::default()
    }
}

pub fn bacnet_gateway(at: SocketAddrV4, config: GatewayConfig) -> Gateway<BacnetDevice> {
    let map = PointMap::bacnet(DeviceKind::Zone, &zone_bacnet_points(PRIORITY)).expect("valid map");
    Gateway::new(bacnet_device(at), map, config)
}

pub fn modbus_gateway(at: SocketAddr, config: GatewayConfig) -> Gateway<ModbusDevice> {
    let map = PointMap::modbus(
        DeviceKind::Zone,
        &vavswarm_gateway::emulator::zone_modbus_points(),
    )
    .expect("valid map");
    Gateway::new(modbus_device(at), map, config)
}

/// Waits out a back-off of at most `max`.
pub async fn wait_backoff(max: Duration) {
    tokio::time::sleep(max + Duration::from_millis(5)).await;
}
