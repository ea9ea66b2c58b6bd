//! vavswarm's field-device layer: real zones over BACnet/IP and Modbus TCP, and emulated
//! devices to run them against.
//!
//! Nothing here knows the bus, the swarm or EnergyPlus; the launcher wires it in. The pieces,
//! in the order data flows:
//!
//! - [`points`]: which point of a device plays which [`Role`](points::Role) (zone
//!   temperature, set points, heartbeat, meter, clock...) and how to address it. A swarm file
//!   holds a device as a [`DeviceConfig`](config::DeviceConfig) (`protocol = "bacnet"` or
//!   `"modbus"`, an address, `[[…points]]` tables or a `registry` CSV in the manner of
//!   VOLTTRON's); [`PointMap`](points::PointMap) is the validated map, whose errors name the
//!   point, the field and the CSV line.
//! - [`device`]: the [`FieldDevice`](device::FieldDevice) clients,
//!   [`BacnetDevice`](device::BacnetDevice) (rusty-bacnet) and
//!   [`ModbusDevice`](device::ModbusDevice) (tokio-modbus), or
//!   [`AnyDevice`](device::AnyDevice) chosen by configuration. Every request has a time-out;
//!   an unreachable device gives errors for which
//!   [`DeviceError::is_unreachable`](device::DeviceError::is_unreachable) holds.
//! - [`codec`]: raw values ↔ the wire contract's units (°C, %RH, W, J, hours), rejecting
//!   NaN, sentinels, implausible and wrong-units readings and error replies, counted by reason
//!   in [`RejectCounts`](codec::RejectCounts).
//! - [`gateway`]: [`Gateway`](gateway::Gateway), the logic of one device's gateway, with no
//!   loop of its own. Its owner (a zone node, the site node) calls, with a
//!   [`GatewayConfig`](gateway::GatewayConfig):
//!   - [`poll`](gateway::Gateway::poll) every `poll_interval`, then
//!     [`reading`](gateway::Gateway::reading) / [`fresh`](gateway::Gateway::fresh) per role
//!     and [`is_online`](gateway::Gateway::is_online) (offline: the zone reports itself
//!     unavailable; polls back off and reconnect by themselves);
//!   - [`command`](gateway::Gateway::command) with the zone agent's set points (refused
//!     whole outside the 60–90 °F safe band, written only on change, read back) or
//!     [`command_occupied`](gateway::Gateway::command_occupied);
//!   - [`heartbeat`](gateway::Gateway::heartbeat) while its supervisor is alive;
//!   - [`controller_lost`](gateway::Gateway::controller_lost) with the schedule's set points
//!     when the controller falls silent (relinquish, the default, or follow the schedule);
//!   - [`relinquish_all`](gateway::Gateway::relinquish_all) when it stops or hands back;
//!   - [`counters`](gateway::Gateway::counters), serialisable, for the records.
//! - [`emulator`]: [`EmulatedZone`](emulator::EmulatedZone) and
//!   [`EmulatedSite`](emulator::EmulatedSite), shared states served by
//!   [`BacnetServer`](emulator::BacnetServer) and [`ModbusServer`](emulator::ModbusServer) on
//!   the addresses given. `vavswarm emulate` sets the readings after each EnergyPlus step,
//!   the schedule as relinquish defaults, and reads the set points in force before the next;
//!   tests inject faults. [`zone_bacnet_points`](emulator::zone_bacnet_points) and its
//!   siblings are the point maps a gateway uses against them.
//!
//! `docs/gateways.md` has the point-map format with full examples, the emulated devices'
//! register layout and object list, and why rusty-bacnet rather than rustbac.
//!
//! ```no_run
//! # async fn example() -> Result<(), Box<dyn std::error::Error>> {
//! use vavswarm_gateway::device::{BacnetDevice, BacnetTarget, ClientOptions};
//! use vavswarm_gateway::emulator::zone_bacnet_points;
//! use vavswarm_gateway::gateway::{Gateway, GatewayConfig, Setpoints};
//! use vavswarm_gateway::points::{DeviceKind, PointMap, Role};
//!
//! let map = PointMap::bacnet(DeviceKind::Zone, &zone_bacnet_points(12))?;
//! let target = BacnetTarget { address: "127.0.0.1:47808".parse()?, bind: None };
//! let mut gw = Gateway::new(BacnetDevice::new(target, ClientOptions::default()), map, GatewayConfig::default());
//! gw.poll().await;
//! if let Some(t) = gw.reading(Role::ZoneTemperature) {
//!     println!("{} °C, {:?} old", t.value, t.age());
//! }
//! gw.command(Setpoints { heating_c: 21.0, cooling_c: 24.0 }).await?;
//! gw.relinquish_all().await?;
//! # Ok(()) }
//! ```

pub mod band;
pub mod codec;
pub mod config;
pub mod device;
pub mod emulator;
pub mod gateway;
pub mod points;
