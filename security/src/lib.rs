//! Security for swarms that span hosts: who a node is and what it may do.
//!
//! - [`certs`]: a development CA and per-host, per-role certificates (`vavswarm certs`).
//! - [`zenoh_tls`]: the zenoh settings for TLS with mutual authentication, from those files,
//!   and the rule that plain TCP stays on loopback unless the swarm file says `insecure = true`.
//! - [`usrpwd`]: zenoh's optional user/password authentication.
//! - [`acl`]: zenoh's access control by role, with subjects by certificate common name or
//!   username: default deny, and each role allowed only what its nodes do.
//!
//! A node's identity is its role and its host: the certificate's common name is
//! `<role>.<host>` (e.g. `controller.gpu-box`), and the access control names the same. The
//! launcher and `vavswarm join` use these pieces when a swarm spans hosts; a swarm on one
//! host stays on plain loopback TCP.

#![warn(unreachable_pub)]
// The doc comments of clap arguments are the command's help text, where `<name>` is a placeholder.
#![allow(rustdoc::invalid_html_tags)]

pub mod acl;
pub mod certs;
pub mod usrpwd;
pub mod zenoh_tls;

use std::fmt;

/// What a node does in a swarm, as its certificate and the access control name it.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    clap::ValueEnum,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// The EnergyPlus plant: the lock-step's clock, sensors and records.
    Plant,
    /// A real building's site clock, in the plant's place.
    Site,
    /// Zone agents (one certificate for all the zone agents of a host).
    Zone,
    /// The controller that commands the zones.
    Controller,
    /// The shadows node: it sees what the controller sees and commands nothing.
    Shadows,
    /// The recorder of step records and KPIs.
    Recorder,
    /// A host's zenoh router, which is also the launcher's own session (`vavswarm launch`
    /// starts the router in its own process: its `supervised/<node>` tokens and its stop
    /// requests on `episode` are the router's).
    Router,
}

impl Role {
    /// Every role, in a fixed order.
    pub const ALL: [Role; 7] = [
        Role::Plant,
        Role::Site,
        Role::Zone,
        Role::Controller,
        Role::Shadows,
        Role::Recorder,
        Role::Router,
    ];

    /// The role's name in common names, file names and the access control's ids.
    pub fn name(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Site => "site",
            Role::Zone => "zone",
            Role::Controller => "controller",
            Role::Shadows => "shadows",
            Role::Recorder => "recorder",
            Role::Router => "router",
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A host name that cannot name a host here.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error(
    "host name {0:?} is not usable: use 1-63 letters, digits, '-' or '.', starting with a letter or digit"
)]
pub struct HostNameError(pub String);

/// Checks a host name: it becomes part of common names (`<role>.<host>`), a DNS name in the
/// certificates and a folder name, so it is a DNS-like name that cannot climb out of a folder.
pub fn check_host_name(name: &str) -> Result<(), HostNameError> {
    let ok = (1..=63).contains(&name.len())
        && name.starts_with(|c: char| c.is_ascii_alphanumeric())
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '.'))
        && !name.contains("..");
    if ok {
        Ok(())
    } else {
        Err(HostNameError(name.to_string()))
    }
}

/// The certificate common name of `role` on `host`: `<role>.<host>`.
pub fn common_name(role: Role, host: &str) -> String {
    format!("{role}.{host}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn common_names_say_the_role_and_the_host() {
        assert_eq!(
            common_name(Role::Controller, "gpu-box"),
            "controller.gpu-box"
        );
        assert_eq!(common_name(Role::Router, "ws1.lab"), "router.ws1.lab");
        for role in Role::ALL {
            let parsed = <Role as clap::ValueEnum>::from_str(role.name(), false).unwrap();
            assert_eq!(parsed, role);
        }
    }

    #[test]
    fn host_names_are_dns_like_and_stay_in_their_folder() {
        for good in ["gpu-box", "ws1", "floor-3.lab", "10-0-0-2"] {
            check_host_name(good).unwrap_or_else(|e| panic!("{e}"));
        }
        for bad in [
            "",
            "..",
            ".hidden",
            "-x",
            "a/b",
            "a..b",
            "with space",
            "a_b",
            &"x".repeat(64),
        ] {
            assert!(check_host_name(bad).is_err(), "{bad:?}");
        }
    }
}
