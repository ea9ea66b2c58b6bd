//! A field device as a swarm file gives it: protocol, address, and its points inline or in a
//! registry CSV the section names.
//!
//! ```toml
//! [zones.gateway]                 # where the lead places it
//! protocol = "bacnet"
//! address = "192.168.10.21"       # :47808 when no port is given (Modbus: :502)
//! registry = "zone-1.csv"         # or [[zones.gateway.points]] tables
//! ```

use std::net::{IpAddr, SocketAddr, SocketAddrV4};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer};

use crate::device::{
    AnyDevice, BacnetDevice, BacnetTarget, ClientOptions, ModbusDevice, ModbusTarget,
};
use crate::points::{
    At, BacnetPoint, DeviceKind, ModbusPoint, PointMap, PointMapError, Problem, Protocol,
};

/// The standard BACnet/IP port.
pub const BACNET_PORT: u16 = 47808;
/// The standard Modbus TCP port.
pub const MODBUS_PORT: u16 = 502;

/// One field device of a swarm file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "protocol", rename_all = "snake_case", deny_unknown_fields)]
pub enum DeviceConfig {
    /// A BACnet/IP device.
    Bacnet {
        /// The device's IPv4 address, with its port (47808 when absent).
        #[serde(deserialize_with = "bacnet_address")]
        address: SocketAddrV4,
        /// The local address to send from (any interface, an ephemeral port when absent).
        #[serde(default)]
        bind: Option<SocketAddrV4>,
        /// How long a request may take, ms (1000 when absent).
        #[serde(default)]
        timeout_ms: Option<u64>,
        /// The points, inline.
        #[serde(default)]
        points: Vec<BacnetPoint>,
        /// Or a registry CSV with them, relative to the swarm file.
        #[serde(default)]
        registry: Option<PathBuf>,
    },
    /// A Modbus TCP device.
    Modbus {
        /// The device's address, with its port (502 when absent).
        #[serde(deserialize_with = "modbus_address")]
        address: SocketAddr,
        /// The unit identifier (1 when absent).
        #[serde(default)]
        unit_id: Option<u8>,
        /// How long a request may take, ms (1000 when absent).
        #[serde(default)]
        timeout_ms: Option<u64>,
        /// The points, inline.
        #[serde(default)]
        points: Vec<ModbusPoint>,
        /// Or a registry CSV with them, relative to the swarm file.
        #[serde(default)]
        registry: Option<PathBuf>,
    },
}

fn with_default_port(s: &str, port: u16) -> Option<SocketAddr> {
    let s = s.trim();
    s.parse::<SocketAddr>()
        .ok()
        .or_else(|| s.parse::<IpAddr>().ok().map(|ip| SocketAddr::new(ip, port)))
}

fn bacnet_address<'de, D: Deserializer<'de>>(d: D) -> Result<SocketAddrV4, D::Error> {
    let s = String::deserialize(d)?;
    match with_default_port(&s, BACNET_PORT) {
        Some(SocketAddr::V4(a)) => Ok(a),
        Some(SocketAddr::V6(_)) => Err(serde::de::Error::custom(format!(
            "`{s}`: BACnet/IP needs an IPv4 address"
        ))),
        None => Err(serde::de::Error::custom(format!(
            "`{s}` is not an IPv4 address with an optional port, e.g. 192.168.10.21:47808"
        ))),
    }
}

fn modbus_address<'de, D: Deserializer<'de>>(d: D) -> Result<SocketAddr, D::Error> {
    let s = String::deserialize(d)?;
    with_default_port(&s, MODBUS_PORT).ok_or_else(|| {
        serde::de::Error::custom(format!(
            "`{s}` is not an IP address with an optional port, e.g. 192.168.10.31:502"
        ))
    })
}

fn one_source<'a, P>(
    points: &[P],
    registry: &'a Option<PathBuf>,
) -> Result<Option<&'a PathBuf>, PointMapError> {
    match (points.is_empty(), registry) {
        (true, Some(path)) => Ok(Some(path)),
        (false, None) => Ok(None),
        (false, Some(_)) => Err(map_error(
            "give the points inline or a `registry`, not both",
        )),
        (true, None) => Err(map_error(
            "no points: give [[…points]] tables or a `registry` CSV file",
        )),
    }
}

fn map_error(message: &str) -> PointMapError {
    PointMapError {
        file: None,
        problems: vec![Problem {
            at: At::Map,
            point: None,
            field: None,
            message: message.into(),
        }],
    }
}

impl DeviceConfig {
    /// The protocol.
    pub fn protocol(&self) -> Protocol {
        match self {
            DeviceConfig::Bacnet { .. } => Protocol::Bacnet,
            DeviceConfig::Modbus { .. } => Protocol::Modbus,
        }
    }

    /// The validated point map, reading the registry (relative to `base_dir`) if one is
    /// named.
    pub fn point_map(&self, kind: DeviceKind, base_dir: &Path) -> Result<PointMap, PointMapError> {
        match self {
            DeviceConfig::Bacnet {
                points, registry, ..
            } => match one_source(points, registry)? {
                Some(path) => {
                    PointMap::from_registry_file(kind, Protocol::Bacnet, &base_dir.join(path))
                }
                None => PointMap::bacnet(kind, points),
            },
            DeviceConfig::Modbus {
                points, registry, ..
            } => match one_source(points, registry)? {
                Some(path) => {
                    PointMap::from_registry_file(kind, Protocol::Modbus, &base_dir.join(path))
                }
                None => PointMap::modbus(kind, points),
            },
        }
    }

    /// A client of the device (it connects on first use).
    pub fn device(&self) -> AnyDevice {
        let options = |t: &Option<u64>| ClientOptions {
            timeout_ms: t.unwrap_or(ClientOptions::default().timeout_ms),
        };
        match self {
            DeviceConfig::Bacnet {
                address,
                bind,
                timeout_ms,
                ..
            } => AnyDevice::Bacnet(BacnetDevice::new(
                BacnetTarget {
                    address: *address,
                    bind: *bind,
                },
                options(timeout_ms),
            )),
            DeviceConfig::Modbus {
                address,
                unit_id,
                timeout_ms,
                ..
            } => AnyDevice::Modbus(ModbusDevice::new(
                ModbusTarget {
                    address: *address,
                    unit_id: unit_id.unwrap_or(1),
                },
                options(timeout_ms),
            )),
        }
    }

    /// Checks what serde cannot: a time-out above 0.
    pub fn validate(&self) -> Result<(), String> {
        let t = match self {
            DeviceConfig::Bacnet { timeout_ms, .. } | DeviceConfig::Modbus { timeout_ms, .. } => {
                *timeout_ms
            }
        };
        if t == Some(0) {
            return Err("timeout_ms must be above 0".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize)]
    struct Zone {
        gateway: DeviceConfig,
    }

    #[test]
    fn a_bacnet_device_with_inline_points_and_a_default_port() {
        let text = r#"
[gateway]
protocol = "bacnet"
address = "192.168.10.21"

[[gateway.points]]
name = "T"
role = "zone_temperature"
object_type = "analog_input"
instance = 1
units = "degF"

[[gateway.points]]
name = "H"
role = "heating_setpoint"
object_type = "analog_value"
instance = 2
priority = 12
units = "degF"

[[gateway.points]]
name = "C"
role = "cooling_setpoint"
object_type = "analog_value"
instance = 3
priority = 12
units = "degF"
"#;
        let z: Zone = toml::from_str(text).expect("parses");
        let DeviceConfig::Bacnet { address, .. } = &z.gateway else {
            panic!("bacnet");
        };
        assert_eq!(address.port(), BACNET_PORT);
        let map = z
            .gateway
            .point_map(DeviceKind::Zone, Path::new("."))
            .expect("valid");
        assert_eq!(map.points().len(), 3);
        assert!(matches!(z.gateway.device(), AnyDevice::Bacnet(_)));
    }

    #[test]
    fn a_modbus_device_from_a_registry_file() {
        let dir = tempfile::tempdir().expect("a temp dir");
        std::fs::write(
            dir.path().join("zone.csv"),
            "Point Name,Role,Register Type,Address,Data Type,Units,Default Value\n\
             t,zone_temperature,input,0,f32,degC,\n\
             h,heating_setpoint,holding,10,f32,degC,20\n\
             c,cooling_setpoint,holding,12,f32,degC,24\n",
        )
        .expect("written");
        let z: Zone = toml::from_str(
            "[gateway]\nprotocol = \"modbus\"\naddress = \"10.0.0.5\"\nunit_id = 3\nregistry = \"zone.csv\"\n",
        )
        .expect("parses");
        let map = z
            .gateway
            .point_map(DeviceKind::Zone, dir.path())
            .expect("valid");
        assert_eq!(map.protocol(), Protocol::Modbus);
        let AnyDevice::Modbus(d) = z.gateway.device() else {
            panic!("modbus");
        };
        assert_eq!(d.target().address.port(), MODBUS_PORT);
        assert_eq!(d.target().unit_id, 3);
    }

    #[test]
    fn bad_sections_are_refused_with_the_reason() {
        let e = toml::from_str::<Zone>("[gateway]\nprotocol = \"knx\"\naddress = \"10.0.0.5\"\n")
            .err()
            .expect("refused");
        assert!(e.to_string().contains("unknown variant `knx`"), "{e}");
        let e = toml::from_str::<Zone>(
            "[gateway]\nprotocol = \"bacnet\"\naddress = \"10.0.0.5\"\nport = 1\n",
        )
        .err()
        .expect("refused");
        assert!(e.to_string().contains("unknown field `port`"), "{e}");
        let e = toml::from_str::<Zone>("[gateway]\nprotocol = \"bacnet\"\naddress = \"fe80::1\"\n")
            .err()
            .expect("refused");
        assert!(
            e.to_string().contains("BACnet/IP needs an IPv4 address"),
            "{e}"
        );
        let z: Zone = toml::from_str("[gateway]\nprotocol = \"bacnet\"\naddress = \"10.0.0.5\"\n")
            .expect("parses");
        let e = z
            .gateway
            .point_map(DeviceKind::Zone, Path::new("."))
            .expect_err("no points");
        assert!(e.to_string().contains("no points"), "{e}");
    }
}
