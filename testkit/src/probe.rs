//! `vavswarm bench zenoh-probe` (hidden): one zenoh session built with this module's functions,
//! for the tests that run hosts in network namespaces, where a session must be a process of
//! its own inside a namespace. It opens a router, peer or client with the TLS, user/password
//! and access-control settings its flags name, prints `OPEN <zenoh id>` once open, then
//! `SAMPLE <key> <payload>` for each sample on its subscriptions and `ALIVE <key>` or
//! `GONE <key>` for each liveliness change it watches, puts what it is told to put every
//! `--every-ms`, and exits when its standard input closes (so it never outlives its test).

use std::io::Read;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use zenoh::Wait;
use zenoh::sample::SampleKind;

use vavswarm_security::acl::{self, Identity};
use vavswarm_security::certs::Layout;
use vavswarm_security::zenoh_tls::{self, TlsFiles};
use vavswarm_security::{Role, usrpwd};

/// The session's zenoh mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    Router,
    Peer,
    Client,
}

/// A role and the name it is known by (`ROLE=NAME`).
#[derive(Clone, Debug)]
pub struct RoleName {
    pub role: Role,
    pub name: String,
}

impl std::str::FromStr for RoleName {
    type Err = anyhow::Error;
    fn from_str(text: &str) -> Result<RoleName> {
        let (role, name) = text
            .split_once('=')
            .ok_or_else(|| anyhow!("expected ROLE=NAME, not {text:?}"))?;
        let role = <Role as clap::ValueEnum>::from_str(role, true).map_err(|e| anyhow!(e))?;
        Ok(RoleName {
            role,
            name: name.to_string(),
        })
    }
}

#[derive(clap::Args, Debug)]
pub struct ProbeArgs {
    #[arg(long, value_enum)]
    pub mode: Mode,
    /// An endpoint to listen on (repeat).
    #[arg(long)]
    pub listen: Vec<String>,
    /// An endpoint to dial (repeat).
    #[arg(long)]
    pub connect: Vec<String>,
    /// Allow plain TCP to other hosts.
    #[arg(long)]
    pub insecure: bool,
    /// zenoh's low-latency transport (the swarm's default; every session must match).
    #[arg(long)]
    pub low_latency: bool,
    /// A certificates folder (`vavswarm certs`); with --host and --role, the TLS files.
    #[arg(long, requires_all = ["host", "role"])]
    pub certs: Option<PathBuf>,
    #[arg(long)]
    pub host: Option<String>,
    #[arg(long, value_enum)]
    pub role: Option<Role>,
    /// The CA certificate, instead of the folder's.
    #[arg(long)]
    pub ca: Option<PathBuf>,
    /// The certificate, instead of the folder's.
    #[arg(long, requires = "key")]
    pub cert: Option<PathBuf>,
    /// The private key, instead of the folder's.
    #[arg(long, requires = "cert")]
    pub key: Option<PathBuf>,
    /// Dial over TLS presenting no certificate (trusting the CA of --ca).
    #[arg(long, conflicts_with_all = ["certs", "cert"], requires = "ca")]
    pub no_certificate: bool,
    /// Turn on the access control of this run (a router's).
    #[arg(long)]
    pub acl_run: Option<String>,
    /// An identity for the access control: ROLE=COMMON_NAME (repeat).
    #[arg(long = "allow-cn")]
    pub allow_cn: Vec<RoleName>,
    /// An identity for the access control: ROLE=USERNAME (repeat).
    #[arg(long = "allow-user")]
    pub allow_user: Vec<RoleName>,
    /// The user this session authenticates as.
    #[arg(long, requires = "password")]
    pub user: Option<String>,
    #[arg(long, requires = "user")]
    pub password: Option<String>,
    /// Require a user and password in this dictionary from every session (a router's).
    #[arg(long)]
    pub dictionary: Option<PathBuf>,
    /// Subscribe to this key expression (repeat).
    #[arg(long)]
    pub sub: Vec<String>,
    /// Watch the liveliness tokens on this key expression.
    #[arg(long)]
    pub watch: Option<String>,
    /// Declare a liveliness token on this key.
    #[arg(long)]
    pub token: Option<String>,
    /// Put KEY=VALUE every --every-ms (repeat).
    #[arg(long)]
    pub put: Vec<String>,
    #[arg(long, default_value_t = 50)]
    pub every_ms: u64,
}

/// The session's zenoh config from its flags.
pub fn config(args: &ProbeArgs) -> Result<zenoh::Config> {
    zenoh_tls::check_endpoints(
        args.listen.iter().chain(&args.connect).map(String::as_str),
        args.insecure,
    )?;
    let mut config = zenoh::Config::default();
    let mut set = |key: &str, value: String| {
        config
            .insert_json5(key, &value)
            .map_err(|e| anyhow!("zenoh config {key} = {value}: {e}"))
    };
    let mode = match args.mode {
        Mode::Router => "router",
        Mode::Peer => "peer",
        Mode::Client => "client",
    };
    set("mode", serde_json::to_string(mode)?)?;
    set("scouting/multicast/enabled", "false".into())?;
    if args.low_latency {
        set("transport/unicast/lowlatency", "true".into())?;
        set("transport/unicast/qos/enabled", "false".into())?;
    }
    set("listen/endpoints", serde_json::to_string(&args.listen)?)?;
    set("connect/endpoints", serde_json::to_string(&args.connect)?)?;
    let files = match (&args.certs, args.host.as_deref(), args.role) {
        (Some(dir), Some(host), Some(role)) => {
            Some(TlsFiles::in_layout(&Layout::new(dir), host, role))
        }
        _ => None,
    };
    let files = match (files, &args.cert, &args.key) {
        (_, Some(cert), Some(key)) => Some(TlsFiles {
            root_ca: args.ca.clone().context("--cert and --key need --ca")?,
            certificate: cert.clone(),
            private_key: key.clone(),
        }),
        (Some(mut files), _, _) => {
            if let Some(ca) = &args.ca {
                files.root_ca = ca.clone();
            }
            Some(files)
        }
        _ => None,
    };
    if let Some(files) = &files {
        match (args.listen.is_empty(), args.connect.is_empty()) {
            (false, false) => zenoh_tls::listen_and_connect_tls(&mut config, files)?,
            (false, true) => zenoh_tls::listen_tls(&mut config, files)?,
            (true, false) => zenoh_tls::connect_tls(&mut config, files)?,
            (true, true) => {}
        }
        zenoh_tls::tls_only(&mut config)?;
    } else if args.no_certificate {
        let ca = args.ca.as_ref().context("--no-certificate needs --ca")?;
        let ca = ca.to_str().context("the CA's path is not UTF-8")?;
        config
            .insert_json5(
                "transport/link/tls/root_ca_certificate",
                &serde_json::to_string(ca)?,
            )
            .map_err(|e| anyhow!("{e}"))?;
    }
    if let (Some(user), Some(password)) = (&args.user, &args.password) {
        usrpwd::credentials(&mut config, user, password)?;
    }
    if let Some(dictionary) = &args.dictionary {
        usrpwd::require(&mut config, dictionary)?;
    }
    if let Some(run) = &args.acl_run {
        let identities: Vec<Identity> = args
            .allow_cn
            .iter()
            .map(|r| Identity::common_name(r.role, &r.name))
            .chain(
                args.allow_user
                    .iter()
                    .map(|r| Identity::username(r.role, &r.name)),
            )
            .collect();
        acl::apply(&mut config, run, &identities)?;
    } else if !args.allow_cn.is_empty() || !args.allow_user.is_empty() {
        bail!("--allow-cn and --allow-user need --acl-run");
    }
    Ok(config)
}

/// Runs the probe until its standard input closes.
pub fn run(args: ProbeArgs) -> Result<()> {
    let puts: Vec<(String, String)> = args
        .put
        .iter()
        .map(|p| {
            p.split_once('=')
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .ok_or_else(|| anyhow!("--put takes KEY=VALUE, not {p:?}"))
        })
        .collect::<Result<_>>()?;
    let session = zenoh::open(config(&args)?)
        .wait()
        .map_err(|e| anyhow!("cannot open the zenoh session: {e}"))?;
    let mut subscribers = Vec::new();
    for key in &args.sub {
        subscribers.push(
            session
                .declare_subscriber(key.clone())
                .callback(|sample| {
                    let payload = sample.payload().try_to_string().map_or_else(
                        |_| format!("{:?}", sample.payload().to_bytes()),
                        |p| p.into_owned(),
                    );
                    println!("SAMPLE {} {payload}", sample.key_expr());
                })
                .wait()
                .map_err(|e| anyhow!("cannot subscribe to {key}: {e}"))?,
        );
    }
    if let Some(key) = &args.watch {
        subscribers.push(
            session
                .liveliness()
                .declare_subscriber(key.clone())
                .history(true)
                .callback(|sample| {
                    let kind = if sample.kind() == SampleKind::Put {
                        "ALIVE"
                    } else {
                        "GONE"
                    };
                    println!("{kind} {}", sample.key_expr());
                })
                .wait()
                .map_err(|e| anyhow!("cannot watch {key}: {e}"))?,
        );
    }
    let _token = match &args.token {
        Some(key) => Some(
            session
                .liveliness()
                .declare_token(key.clone())
                .wait()
                .map_err(|e| anyhow!("cannot declare a token on {key}: {e}"))?,
        ),
        None => None,
    };
    println!("OPEN {}", session.zid());
    let (stop_tx, stop) = std::sync::mpsc::channel::<()>();
    std::thread::spawn(move || {
        let mut sink = Vec::new();
        let _ = std::io::stdin().read_to_end(&mut sink);
        let _ = stop_tx.send(());
    });
    let every = Duration::from_millis(args.every_ms.max(1));
    loop {
        for (key, value) in &puts {
            session
                .put(key.clone(), value.clone())
                .wait()
                .map_err(|e| anyhow!("cannot put on {key}: {e}"))?;
        }
        match stop.recv_timeout(every) {
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => continue,
            _ => break,
        }
    }
    drop(subscribers);
    session
        .close()
        .wait()
        .map_err(|e| anyhow!("cannot close the session: {e}"))
}
