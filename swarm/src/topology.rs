//! The swarm's nodes as roles: which node processes a swarm has, their names, the kind of
//! process that plays each and the role its certificate and the access control know it by.

use clap::ValueEnum;

/// The kinds of node process (`vavswarm node <kind>`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum NodeKind {
    Plant,
    Zone,
    Controller,
    Recorder,
    Site,
    Shadows,
    /// A joining host's zenoh router (`--host NAME`).
    Router,
}

/// One node of a swarm: its kind and, for a zone, which one. Its name (`plant`, `zone-3`,
/// ...) is its liveliness token's and its log file's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    Plant,
    Zone(u32),
    Controller,
    Recorder,
    /// The plant's stand-in when the zones are field devices: the clock and the records.
    Site,
    /// Every `[[shadow]]` controller of the swarm file.
    Shadows,
}

impl Role {
    /// The node's name.
    pub fn name(&self) -> String {
        match self {
            Role::Plant => "plant".into(),
            Role::Zone(i) => format!("zone-{i}"),
            Role::Controller => "controller".into(),
            Role::Recorder => "recorder".into(),
            Role::Site => "site".into(),
            Role::Shadows => "shadows".into(),
        }
    }

    /// The role its certificate and the access control know it by.
    pub fn security_role(&self) -> vavswarm_security::Role {
        use vavswarm_security::Role as S;
        match self {
            Role::Plant => S::Plant,
            Role::Zone(_) => S::Zone,
            Role::Controller => S::Controller,
            Role::Recorder => S::Recorder,
            Role::Site => S::Site,
            Role::Shadows => S::Shadows,
        }
    }

    /// The kind of process that plays it.
    pub fn kind(&self) -> NodeKind {
        match self {
            Role::Plant => NodeKind::Plant,
            Role::Zone(_) => NodeKind::Zone,
            Role::Controller => NodeKind::Controller,
            Role::Recorder => NodeKind::Recorder,
            Role::Site => NodeKind::Site,
            Role::Shadows => NodeKind::Shadows,
        }
    }

    /// The arguments of `vavswarm` that start it, before the bus flags.
    pub fn args(&self, swarm_file: &std::path::Path) -> Vec<String> {
        let kind = self
            .kind()
            .to_possible_value()
            .map(|v| v.get_name().to_string());
        let mut args = vec![
            "node".to_string(),
            kind.unwrap_or_default(),
            "--swarm".into(),
            swarm_file.display().to_string(),
        ];
        if let Role::Zone(i) = self {
            args.extend(["--zone".to_string(), i.to_string()]);
        }
        args
    }
}
