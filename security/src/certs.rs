//! `vavswarm certs`: a development CA and per-host, per-role certificates, for tests and
//! trials (a site with its own PKI makes the same files with its own tools: see
//! docs/multi-machine.md).
//!
//! The folder's layout ([`Layout`]):
//!
//! ```text
//! DIR/ca.pem                  the CA's certificate
//! DIR/ca.key                  the CA's private key (0600; stays on the host that makes certificates)
//! DIR/<host>/ca.pem           a copy of the CA's certificate, so that DIR/<host>/ is all a host needs
//! DIR/<host>/<role>.pem       the certificate of <role> on <host>, common name <role>.<host>
//! DIR/<host>/<role>.key       its private key (0600)
//! ```
//!
//! Every certificate serves both ends of a link (server and client authentication), since a
//! router listens and dials, and its subject alternative names are the host's name, its
//! addresses and the loopback names, so that TLS hostname checks pass whichever of them a
//! node dials (its own router on 127.0.0.1, another host's on its LAN address).

use std::collections::BTreeSet;
use std::fs;
use std::io::Write;
use std::net::IpAddr;
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa,
    Issuer, KeyPair, KeyUsagePurpose, SanType,
};
use time::{Duration, OffsetDateTime};

use super::{HostNameError, Role, check_host_name, common_name};

/// The CA's common name (its subject is this name alone).
pub(crate) const CA_COMMON_NAME: &str = "vavswarm development CA";

/// How long a new CA is valid, in days.
pub(crate) const CA_DAYS: u32 = 3650;

/// Where the files of a certificates folder are.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    root: PathBuf,
}

impl Layout {
    pub fn new(root: impl Into<PathBuf>) -> Layout {
        Layout { root: root.into() }
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The CA's certificate.
    pub(crate) fn ca_cert(&self) -> PathBuf {
        self.root.join("ca.pem")
    }

    /// The CA's private key.
    pub(crate) fn ca_key(&self) -> PathBuf {
        self.root.join("ca.key")
    }

    /// The folder of one host's files (all that host needs).
    pub(crate) fn host_dir(&self, host: &str) -> PathBuf {
        self.root.join(host)
    }

    /// The copy of the CA's certificate in a host's folder.
    pub(crate) fn host_ca_cert(&self, host: &str) -> PathBuf {
        self.host_dir(host).join("ca.pem")
    }

    /// The certificate of `role` on `host`.
    pub(crate) fn cert(&self, host: &str, role: Role) -> PathBuf {
        self.host_dir(host).join(format!("{role}.pem"))
    }

    /// The private key of `role` on `host`.
    pub(crate) fn key(&self, host: &str, role: Role) -> PathBuf {
        self.host_dir(host).join(format!("{role}.key"))
    }
}

/// A host and the addresses and names other hosts reach it by.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HostSpec {
    pub name: String,
    pub addresses: Vec<Address>,
}

/// An address of a host: an IP address or a DNS name.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum Address {
    Ip(IpAddr),
    Dns(String),
}

impl std::str::FromStr for HostSpec {
    type Err = CertsError;

    /// `NAME=ADDR[,ADDR...]`, each address an IP address or a DNS name; `NAME` alone is a host
    /// reached by its name.
    fn from_str(text: &str) -> Result<HostSpec, CertsError> {
        let (name, addresses) = match text.split_once('=') {
            Some((name, addresses)) => (name, addresses),
            None => (text, ""),
        };
        check_host_name(name)?;
        let mut parsed = Vec::new();
        for address in addresses
            .split(',')
            .map(str::trim)
            .filter(|a| !a.is_empty())
        {
            parsed.push(match address.parse::<IpAddr>() {
                Ok(ip) => Address::Ip(ip),
                Err(_) => {
                    check_host_name(address).map_err(|_| CertsError::BadAddress {
                        host: name.to_string(),
                        address: address.to_string(),
                    })?;
                    Address::Dns(address.to_string())
                }
            });
        }
        Ok(HostSpec {
            name: name.to_string(),
            addresses: parsed,
        })
    }
}

impl HostSpec {
    /// The subject alternative names of a certificate of this host: its name, its addresses,
    /// and the loopback names (a host's nodes dial their own router on loopback).
    fn subject_alt_names(&self) -> Result<Vec<SanType>, CertsError> {
        let mut names: BTreeSet<Address> = self.addresses.iter().cloned().collect();
        names.insert(Address::Dns(self.name.clone()));
        names.insert(Address::Dns("localhost".into()));
        names.insert(Address::Ip(IpAddr::from([127, 0, 0, 1])));
        names.insert(Address::Ip(IpAddr::from(std::net::Ipv6Addr::LOCALHOST)));
        names
            .into_iter()
            .map(|name| match name {
                Address::Ip(ip) => Ok(SanType::IpAddress(ip)),
                Address::Dns(dns) => {
                    Ok(SanType::DnsName(dns.as_str().try_into().map_err(|_| {
                        CertsError::BadAddress {
                            host: self.name.clone(),
                            address: dns.clone(),
                        }
                    })?))
                }
            })
            .collect()
    }
}

/// What went wrong making certificates.
#[derive(Debug, thiserror::Error)]
pub enum CertsError {
    #[error(transparent)]
    HostName(#[from] HostNameError),
    #[error(
        "address {address:?} of host {host} is neither an IP address nor a DNS name (letters, digits, '-', '.')"
    )]
    BadAddress { host: String, address: String },
    #[error("host {0} is named twice: give all its addresses in one --host {0}=ADDR,ADDR")]
    DuplicateHost(String),
    #[error("no host to make certificates for: name one with --host NAME=ADDR")]
    NoHost,
    #[error("--days must be at least 1")]
    NoDays,
    #[error(
        "{present} exists but {missing} does not: restore it, or make a new CA in an empty folder"
    )]
    HalfCa { present: PathBuf, missing: PathBuf },
    #[error("cannot use the CA in {dir}: {source}")]
    ReadCa { dir: PathBuf, source: rcgen::Error },
    #[error("cannot make a certificate for {what}: {source}")]
    Make { what: String, source: rcgen::Error },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// One certificate written.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Made {
    pub host: String,
    pub role: Role,
    pub common_name: String,
    pub certificate: PathBuf,
    pub private_key: PathBuf,
}

/// What [`make`] did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Report {
    pub ca_certificate: PathBuf,
    /// Whether the CA was made now (else an existing one in the folder signed the new files).
    pub new_ca: bool,
    pub certificates: Vec<Made>,
}

/// Makes, in `layout`'s folder, a certificate and key for each of `roles` on each of `hosts`,
/// valid for `days`, signed by the folder's CA (made first if the folder has none, so that
/// hosts added later join the same CA). Existing files of the same host and role are
/// replaced with a new key.
pub fn make(
    layout: &Layout,
    hosts: &[HostSpec],
    roles: &[Role],
    days: u32,
) -> Result<Report, CertsError> {
    if hosts.is_empty() {
        return Err(CertsError::NoHost);
    }
    if days == 0 {
        return Err(CertsError::NoDays);
    }
    let mut seen = BTreeSet::new();
    for host in hosts {
        check_host_name(&host.name)?;
        if !seen.insert(&host.name) {
            return Err(CertsError::DuplicateHost(host.name.clone()));
        }
    }
    let roles: BTreeSet<Role> = if roles.is_empty() {
        Role::ALL.into_iter().collect()
    } else {
        roles.iter().copied().collect()
    };
    create_dir(layout.root())?;
    let (ca_pem, issuer, new_ca) = ca(layout)?;
    let now = OffsetDateTime::now_utc();
    let mut certificates = Vec::new();
    for host in hosts {
        create_dir(&layout.host_dir(&host.name))?;
        write_file(&layout.host_ca_cert(&host.name), ca_pem.as_bytes(), 0o644)?;
        let names = host.subject_alt_names()?;
        for &role in &roles {
            let cn = common_name(role, &host.name);
            let make_err = |source| CertsError::Make {
                what: cn.clone(),
                source,
            };
            let mut params = CertificateParams::default();
            params.distinguished_name = DistinguishedName::new();
            params
                .distinguished_name
                .push(DnType::CommonName, cn.as_str());
            params.subject_alt_names = names.clone();
            params.is_ca = IsCa::ExplicitNoCa;
            params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
            params.extended_key_usages = vec![
                ExtendedKeyUsagePurpose::ServerAuth,
                ExtendedKeyUsagePurpose::ClientAuth,
            ];
            params.use_authority_key_identifier_extension = true;
            // An hour's grace for hosts whose clocks run a little behind this one's.
            params.not_before = now - Duration::hours(1);
            params.not_after = now + Duration::days(i64::from(days));
            let key = KeyPair::generate().map_err(make_err)?;
            let cert = params.signed_by(&key, &issuer).map_err(make_err)?;
            let (cert_path, key_path) =
                (layout.cert(&host.name, role), layout.key(&host.name, role));
            write_file(&key_path, key.serialize_pem().as_bytes(), 0o600)?;
            write_file(&cert_path, cert.pem().as_bytes(), 0o644)?;
            certificates.push(Made {
                host: host.name.clone(),
                role,
                common_name: cn,
                certificate: cert_path,
                private_key: key_path,
            });
        }
    }
    Ok(Report {
        ca_certificate: layout.ca_cert(),
        new_ca,
        certificates,
    })
}

/// The folder's CA (its certificate's PEM and its issuer), made if there is none.
fn ca(layout: &Layout) -> Result<(String, Issuer<'static, KeyPair>, bool), CertsError> {
    let (cert_path, key_path) = (layout.ca_cert(), layout.ca_key());
    match (cert_path.exists(), key_path.exists()) {
        (true, true) => {
            let read_err = |dir: &Path| {
                let dir = dir.to_path_buf();
                move |source| CertsError::ReadCa { dir, source }
            };
            let pem = read_file(&cert_path)?;
            let key = KeyPair::from_pem(&read_file(&key_path)?).map_err(read_err(layout.root()))?;
            let issuer = Issuer::from_ca_cert_pem(&pem, key).map_err(read_err(layout.root()))?;
            Ok((pem, issuer, false))
        }
        (true, false) | (false, true) => {
            let (present, missing) = if cert_path.exists() {
                (cert_path, key_path)
            } else {
                (key_path, cert_path)
            };
            Err(CertsError::HalfCa { present, missing })
        }
        (false, false) => {
            let make_err = |source| CertsError::Make {
                what: "the CA".into(),
                source,
            };
            let now = OffsetDateTime::now_utc();
            let mut params = CertificateParams::default();
            params.distinguished_name = DistinguishedName::new();
            params
                .distinguished_name
                .push(DnType::CommonName, CA_COMMON_NAME);
            // It signs end certificates only: no intermediate CAs below it.
            params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
            params.key_usages = vec![
                KeyUsagePurpose::KeyCertSign,
                KeyUsagePurpose::CrlSign,
                KeyUsagePurpose::DigitalSignature,
            ];
            params.not_before = now - Duration::hours(1);
            params.not_after = now + Duration::days(i64::from(CA_DAYS));
            let key = KeyPair::generate().map_err(make_err)?;
            let cert = params.self_signed(&key).map_err(make_err)?;
            let pem = cert.pem();
            write_file(&key_path, key.serialize_pem().as_bytes(), 0o600)?;
            write_file(&cert_path, pem.as_bytes(), 0o644)?;
            Ok((pem, Issuer::new(params, key), true))
        }
    }
}

fn create_dir(dir: &Path) -> Result<(), CertsError> {
    fs::create_dir_all(dir).map_err(|source| CertsError::Write {
        path: dir.to_path_buf(),
        source,
    })
}

fn read_file(path: &Path) -> Result<String, CertsError> {
    fs::read_to_string(path).map_err(|source| CertsError::Read {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `bytes` to `path` with permissions `mode`, whatever the file's permissions were
/// (a key file replaced keeps no wider permissions than 0600).
fn write_file(path: &Path, bytes: &[u8], mode: u32) -> Result<(), CertsError> {
    let write_err = |source| CertsError::Write {
        path: path.to_path_buf(),
        source,
    };
    let mut file = fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(mode)
        .open(path)
        .map_err(write_err)?;
    // `mode` applies only to a file created now; an existing one is narrowed before the
    // secret is written into it.
    file.set_permissions(fs::Permissions::from_mode(mode))
        .map_err(write_err)?;
    file.write_all(bytes).map_err(write_err)?;
    file.sync_all().map_err(write_err)
}

/// `vavswarm certs`: make a development CA and per-host, per-role certificates.
#[derive(clap::Args, Debug)]
pub struct CertsArgs {
    /// The folder to write into (DIR/ca.pem, DIR/ca.key, DIR/<host>/<role>.pem and .key). An
    /// existing CA there signs the new certificates, so hosts can be added later.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// A host and the addresses other hosts reach it by: NAME=ADDR[,ADDR...] (IP addresses
    /// or DNS names). Repeat for each host.
    #[arg(long = "host", value_name = "NAME=ADDR", required = true)]
    pub hosts: Vec<HostSpec>,
    /// The roles to make certificates for, on every host named (default: all of them).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub roles: Vec<Role>,
    /// How long the new certificates are valid, in days.
    #[arg(long, default_value_t = 365)]
    pub days: u32,
    /// Print what was written as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `vavswarm certs`.
pub fn run(args: CertsArgs) -> anyhow::Result<()> {
    let layout = Layout::new(&args.out);
    let report = make(&layout, &args.hosts, &args.roles, args.days)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!(
        "CA {} ({}; its key {} stays here)",
        report.ca_certificate.display(),
        if report.new_ca { "new" } else { "existing" },
        layout.ca_key().display()
    );
    for made in &report.certificates {
        println!(
            "{:<32} {}",
            made.common_name,
            made.certificate.with_extension("{pem,key}").display()
        );
    }
    let hosts: BTreeSet<&str> = report
        .certificates
        .iter()
        .map(|m| m.host.as_str())
        .collect();
    for host in hosts {
        println!("copy {} to host {host}", layout.host_dir(host).display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn host(text: &str) -> HostSpec {
        text.parse().unwrap_or_else(|e| panic!("{text}: {e}"))
    }

    #[test]
    fn host_specs_parse_addresses_and_names_and_refuse_bad_ones() {
        let spec = host("gpu-box=10.0.0.3, gpu.lab ,fd00::3");
        assert_eq!(spec.name, "gpu-box");
        assert_eq!(
            spec.addresses,
            vec![
                Address::Ip("10.0.0.3".parse().unwrap()),
                Address::Dns("gpu.lab".into()),
                Address::Ip("fd00::3".parse().unwrap()),
            ]
        );
        assert!(host("ws1").addresses.is_empty());
        assert!(matches!(
            "../x=1.2.3.4".parse::<HostSpec>(),
            Err(CertsError::HostName(_))
        ));
        let err = "ws1=10.0.0.1,not an address"
            .parse::<HostSpec>()
            .unwrap_err();
        assert!(err.to_string().contains("\"not an address\""), "{err}");
    }

    #[test]
    fn a_folder_gets_a_ca_and_per_host_per_role_files_with_private_keys_0600() {
        let dir = tempfile::tempdir().unwrap();
        let layout = Layout::new(dir.path().join("certs"));
        let report = make(
            &layout,
            &[host("ws1=10.0.0.1"), host("gpu-box=10.0.0.3")],
            &[Role::Controller, Role::Router],
            30,
        )
        .unwrap();
        assert!(report.new_ca);
        let names: Vec<&str> = report
            .certificates
            .iter()
            .map(|m| m.common_name.as_str())
            .collect();
        assert_eq!(
            names,
            [
                "controller.ws1",
                "router.ws1",
                "controller.gpu-box",
                "router.gpu-box"
            ]
        );
        let mode = |p: &Path| fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&layout.ca_key()), 0o600);
        for made in &report.certificates {
            assert_eq!(made.certificate, layout.cert(&made.host, made.role));
            assert_eq!(
                mode(&made.private_key),
                0o600,
                "{}",
                made.private_key.display()
            );
            let pem = fs::read_to_string(&made.certificate).unwrap();
            assert!(pem.starts_with("-----BEGIN CERTIFICATE-----"), "{pem}");
            assert_eq!(
                fs::read_to_string(layout.host_ca_cert(&made.host)).unwrap(),
                fs::read_to_string(layout.ca_cert()).unwrap()
            );
        }
    }

    #[test]
    fn a_second_run_reuses_the_ca_and_narrows_a_widened_key_file() {
        let dir = tempfile::tempdir().unwrap();
        let layout = Layout::new(dir.path());
        make(&layout, &[host("ws1")], &[Role::Plant], 1).unwrap();
        let ca = fs::read_to_string(layout.ca_cert()).unwrap();
        let key = layout.key("ws1", Role::Plant);
        fs::set_permissions(&key, fs::Permissions::from_mode(0o644)).unwrap();
        let report = make(&layout, &[host("ws1"), host("ws2")], &[Role::Plant], 1).unwrap();
        assert!(!report.new_ca);
        assert_eq!(fs::read_to_string(layout.ca_cert()).unwrap(), ca);
        assert_eq!(
            fs::metadata(&key).unwrap().permissions().mode() & 0o777,
            0o600
        );
    }

    #[test]
    fn bad_requests_are_refused_with_what_to_do() {
        let dir = tempfile::tempdir().unwrap();
        let layout = Layout::new(dir.path());
        let err = make(&layout, &[host("a"), host("a=1.2.3.4")], &[], 1).unwrap_err();
        assert!(err.to_string().contains("--host a=ADDR,ADDR"), "{err}");
        assert!(matches!(
            make(&layout, &[], &[], 1),
            Err(CertsError::NoHost)
        ));
        assert!(matches!(
            make(&layout, &[host("a")], &[], 0),
            Err(CertsError::NoDays)
        ));
        fs::write(layout.ca_cert(), "x").unwrap();
        let err = make(&layout, &[host("a")], &[], 1).unwrap_err();
        assert!(matches!(err, CertsError::HalfCa { .. }), "{err}");
    }
}
