//! zenoh's TLS settings (`transport/link/tls`), from a node's CA, certificate and key files,
//! and the rule on plain TCP: refused between hosts unless the swarm file says
//! `insecure = true`, always allowed on loopback.
//!
//! Every link is mutually authenticated: a listening node asks for the dialler's certificate
//! (`enable_mtls`), so a session without a certificate signed by the CA never opens, and the
//! dialler checks that the listener's certificate names the address it dialled
//! (`verify_name_on_connect`). The access control then knows each session by its
//! certificate's common name ([`super::acl`]).

use std::net::{IpAddr, SocketAddr};
use std::path::{Path, PathBuf};

use zenoh::config::EndPoint;

use super::Role;
use super::certs::Layout;

/// A node's TLS files: the CA that signs every certificate of the swarm, and the node's own
/// certificate and private key (PEM).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    pub root_ca: PathBuf,
    pub certificate: PathBuf,
    pub private_key: PathBuf,
}

impl TlsFiles {
    /// The files of `role` on `host` in a folder made by `vavswarm certs` (or laid out alike).
    pub fn in_layout(layout: &Layout, host: &str, role: Role) -> TlsFiles {
        TlsFiles {
            root_ca: layout.host_ca_cert(host),
            certificate: layout.cert(host, role),
            private_key: layout.key(host, role),
        }
    }

    /// Checks that each file can be read, so that a missing one is named before zenoh fails
    /// with a less helpful message.
    pub fn check(&self) -> Result<(), TlsError> {
        for (what, path) in [
            ("CA certificate", &self.root_ca),
            ("certificate", &self.certificate),
            ("private key", &self.private_key),
        ] {
            std::fs::File::open(path).map_err(|source| TlsError::Unreadable {
                what,
                path: path.clone(),
                source,
            })?;
        }
        Ok(())
    }
}

/// What went wrong setting up TLS or checking endpoints.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    #[error("cannot read the {what} {path}: {source} (make the files with `vavswarm certs`)")]
    Unreadable {
        what: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("the path {0} is not UTF-8, which zenoh's configuration cannot hold: move the file")]
    NotUtf8(PathBuf),
    #[error("zenoh config {key} = {value}: {message}")]
    Config {
        key: String,
        value: String,
        message: String,
    },
    #[error("{endpoint:?} is not a zenoh endpoint (<protocol>/<address>:<port>): {message}")]
    BadEndpoint { endpoint: String, message: String },
    #[error(
        "{endpoint} is plain {protocol} to another host: use tls/ endpoints (with `vavswarm certs`), or say `insecure = true` in the swarm file to allow unencrypted, unauthenticated links"
    )]
    PlainBetweenHosts { endpoint: String, protocol: String },
}

fn set(config: &mut zenoh::Config, key: &str, value: String) -> Result<(), TlsError> {
    config
        .insert_json5(key, &value)
        .map_err(|e| TlsError::Config {
            key: key.to_string(),
            value,
            message: e.to_string(),
        })
}

fn path_json(path: &Path) -> Result<String, TlsError> {
    let text = path
        .to_str()
        .ok_or_else(|| TlsError::NotUtf8(path.to_path_buf()))?;
    Ok(serde_json::Value::from(text).to_string())
}

/// Sets what a listening node needs: the CA that client certificates must be signed by, the
/// node's certificate and key, and mutual TLS (a dialler without a certificate is refused).
pub fn listen_tls(config: &mut zenoh::Config, files: &TlsFiles) -> Result<(), TlsError> {
    files.check()?;
    let tls = "transport/link/tls";
    set(
        config,
        &format!("{tls}/root_ca_certificate"),
        path_json(&files.root_ca)?,
    )?;
    set(
        config,
        &format!("{tls}/listen_certificate"),
        path_json(&files.certificate)?,
    )?;
    set(
        config,
        &format!("{tls}/listen_private_key"),
        path_json(&files.private_key)?,
    )?;
    set(config, &format!("{tls}/enable_mtls"), "true".into())
}

/// Sets what a dialling node needs: the CA that the listener's certificate must be signed by,
/// the node's own certificate and key to present (mutual TLS), and the check that the
/// listener's certificate names the address dialled.
pub fn connect_tls(config: &mut zenoh::Config, files: &TlsFiles) -> Result<(), TlsError> {
    files.check()?;
    let tls = "transport/link/tls";
    set(
        config,
        &format!("{tls}/root_ca_certificate"),
        path_json(&files.root_ca)?,
    )?;
    set(
        config,
        &format!("{tls}/connect_certificate"),
        path_json(&files.certificate)?,
    )?;
    set(
        config,
        &format!("{tls}/connect_private_key"),
        path_json(&files.private_key)?,
    )?;
    set(config, &format!("{tls}/enable_mtls"), "true".into())?;
    set(
        config,
        &format!("{tls}/verify_name_on_connect"),
        "true".into(),
    )
}

/// Both ends, for a node that listens and dials (a host's router, a mesh peer).
pub fn listen_and_connect_tls(
    config: &mut zenoh::Config,
    files: &TlsFiles,
) -> Result<(), TlsError> {
    listen_tls(config, files)?;
    connect_tls(config, files)
}

/// Restricts the session to TLS links: an endpoint of any other protocol is then refused by
/// zenoh itself, whatever a configuration file lists.
pub fn tls_only(config: &mut zenoh::Config) -> Result<(), TlsError> {
    set(config, "transport/link/protocols", r#"["tls"]"#.into())
}

/// The TLS endpoint of `address` (`tls/10.0.0.3:7447`, `tls/[fd00::3]:7447`).
#[cfg(test)]
fn tls_endpoint(address: SocketAddr) -> String {
    format!("tls/{address}")
}

/// Checks a swarm's endpoints: TLS anywhere; plain TCP only on loopback, unless `insecure`
/// (the swarm file's `insecure = true`) allows it between hosts too. An endpoint whose host is
/// a name other than `localhost` counts as between hosts, since it could resolve anywhere, as
/// does a wildcard listening address (`0.0.0.0` accepts other hosts). Unix sockets are local.
pub fn check_endpoints<'a>(
    endpoints: impl IntoIterator<Item = &'a str>,
    insecure: bool,
) -> Result<(), TlsError> {
    for endpoint in endpoints {
        let parsed: EndPoint = endpoint.parse().map_err(|e| TlsError::BadEndpoint {
            endpoint: endpoint.to_string(),
            message: format!("{e}"),
        })?;
        let protocol = parsed.protocol().as_str().to_string();
        let address = parsed.address().as_str().to_string();
        let secure_or_local = match protocol.as_str() {
            "tls" | "quic" => true,
            "unixsock-stream" | "unixpipe" | "vsock" => true,
            _ => is_loopback(&address),
        };
        if !secure_or_local && !insecure {
            return Err(TlsError::PlainBetweenHosts {
                endpoint: endpoint.to_string(),
                protocol,
            });
        }
    }
    Ok(())
}

/// Whether `address` (`host:port`) names this host's loopback only.
fn is_loopback(address: &str) -> bool {
    if let Ok(socket) = address.parse::<SocketAddr>() {
        return socket.ip().is_loopback();
    }
    let host = address
        .rsplit_once(':')
        .map_or(address, |(host, _port)| host);
    let host = host.trim_start_matches('[').trim_end_matches(']');
    match host.parse::<IpAddr>() {
        Ok(ip) => ip.is_loopback(),
        Err(_) => host.eq_ignore_ascii_case("localhost"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_tcp_stays_on_loopback_unless_the_file_says_insecure() {
        let local = [
            "tcp/127.0.0.1:7447",
            "tcp/127.0.0.53:10001",
            "tcp/[::1]:7447",
            "tcp/localhost:7447",
            "tls/10.0.0.3:7447",
            "tls/gpu-box:7447",
            "unixsock-stream//tmp/zenoh.sock",
        ];
        check_endpoints(local, false).unwrap();
        for remote in [
            "tcp/10.0.0.3:7447",
            "tcp/0.0.0.0:7447",
            "tcp/[::]:7447",
            "tcp/gpu-box:7447",
            "tcp/10.0.0.3:7447#iface=eth0",
        ] {
            let err = check_endpoints(["tcp/127.0.0.1:1", remote], false).unwrap_err();
            let text = err.to_string();
            assert!(
                text.contains(remote) && text.contains("insecure = true"),
                "{text}"
            );
            check_endpoints([remote], true).unwrap();
        }
    }

    #[test]
    fn a_malformed_endpoint_is_named() {
        let err = check_endpoints(["127.0.0.1:7447"], true).unwrap_err();
        assert!(matches!(err, TlsError::BadEndpoint { .. }), "{err}");
        assert!(err.to_string().contains("\"127.0.0.1:7447\""), "{err}");
    }

    #[test]
    fn tls_settings_land_in_the_config_and_missing_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let layout = Layout::new(dir.path());
        crate::certs::make(
            &layout,
            &["ws1=10.0.0.1".parse().unwrap()],
            &[Role::Router],
            1,
        )
        .unwrap();
        let files = TlsFiles::in_layout(&layout, "ws1", Role::Router);
        let mut config = zenoh::Config::default();
        listen_and_connect_tls(&mut config, &files).unwrap();
        tls_only(&mut config).unwrap();
        let get = |key: &str| config.get_json(&format!("transport/link/{key}")).unwrap();
        assert_eq!(
            get("tls/listen_certificate"),
            serde_json::Value::from(files.certificate.to_str().unwrap()).to_string()
        );
        assert_eq!(
            get("tls/connect_private_key"),
            serde_json::Value::from(files.private_key.to_str().unwrap()).to_string()
        );
        assert_eq!(get("tls/enable_mtls"), "true");
        assert_eq!(get("tls/verify_name_on_connect"), "true");
        assert_eq!(get("protocols"), r#"["tls"]"#);

        let missing = TlsFiles::in_layout(&layout, "ws2", Role::Router);
        let err = connect_tls(&mut config, &missing).unwrap_err();
        assert!(
            err.to_string().contains("ws2/ca.pem") && err.to_string().contains("vavswarm certs"),
            "{err}"
        );
        assert_eq!(
            tls_endpoint("[fd00::3]:7447".parse().unwrap()),
            "tls/[fd00::3]:7447"
        );
    }
}
