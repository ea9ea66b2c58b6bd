//! zenoh's access control (`access_control`) by role, for one run's keys
//! ([`vavswarm_proto::keys`]): default deny, and each role allowed what its nodes do and
//! nothing more. Only the controller puts on `zone/<i>/command`; only zone agents on
//! `zone/<i>/state`, `actuation` and `reading`; only the plant or site on `site`,
//! `zone/<i>/sensors`, `record` and `episode` (with the launcher, through its router); only
//! the shadows node on `zone/<i>/shadow/<name>`; only the recorder on `record/ack`. Every node
//! declares its own `alive/<node>` token and watches everyone's; `supervised/<node>` tokens
//! are the launcher's. A certificate is per host and role, not per zone: any zone agent of a
//! host may put on any zone's keys of the zone role.
//!
//! zenoh enforces the rules in each router, on each of its links, by who is at the other end
//! (the certificate's common name, or the username): *ingress* is what that session sends the
//! router (its puts, subscriptions, liveliness tokens), *egress* what the router passes on to
//! it. So a role that puts on a key is allowed the put in, and to learn of that key's
//! subscribers (zenoh's publishers send only where a subscriber is declared); a role that
//! reads a key is allowed to subscribe to it and to be sent its puts. A router relays for the
//! nodes of its host to the other hosts' routers, which enforce the same rules on their own
//! nodes, so routers allow each other everything on the run's keys: a router's certificate is
//! the one trusted with all of a host's traffic. The launcher's own session is its host's
//! router, so its puts on `episode` pass through no rule of its own router, and reach other
//! hosts under the router's.
//!
//! Each node of a host connects to its router over TLS too (on loopback), so that every
//! session is known by its certificate; a session known by none of the identities given is
//! allowed nothing.

use std::collections::{BTreeMap, BTreeSet};

use serde_json::{Value, json};
use vavswarm_proto::Keys;

use super::Role;

/// What a role does with a key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Grant {
    /// Put on the key (and learn of its subscribers).
    Publish,
    /// Subscribe to the key (and be sent its puts).
    Subscribe,
    /// Declare a liveliness token on the key.
    Token,
    /// Watch the liveliness tokens on the key (and be sent them).
    WatchTokens,
    /// Relay everything on the key, both ways (a router).
    Relay,
}

/// One thing a role may do, and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Rule {
    pub grant: Grant,
    /// The key below `vavswarm/<run>/` (a zenoh key expression).
    pub key: &'static str,
    pub why: &'static str,
}

const fn rule(grant: Grant, key: &'static str, why: &'static str) -> Rule {
    Rule { grant, key, why }
}

use Grant::*;

/// Every node watches the nodes' tokens and the supervisors' (`Bus::watch_alive`).
const WATCH: &[Rule] = &[
    rule(
        WatchTokens,
        "alive/*",
        "every node sees which nodes are alive (the plant's barrier, the zones' fallback)",
    ),
    rule(
        WatchTokens,
        "supervised/*",
        "every node sees which nodes a supervisor runs or will restart",
    ),
];

const PLANT_LIKE: &[Rule] = &[
    rule(
        Publish,
        "site",
        "the step's clock and outdoor conditions come from the plant or site",
    ),
    rule(
        Publish,
        "zone/*/sensors",
        "each zone's readings come from the plant or site",
    ),
    rule(
        Publish,
        "record",
        "the step records the recorder keeps come from the plant or site",
    ),
    rule(
        Publish,
        "episode",
        "the plant or site announces START and STOP",
    ),
    rule(
        Subscribe,
        "zone/*/actuation",
        "it applies the set points the zone agents actuate",
    ),
    rule(Subscribe, "episode", "it hears the launcher's stop request"),
    rule(
        Subscribe,
        "record/ack",
        "it waits for the recorder to have kept the records",
    ),
];

const PLANT: &[Rule] = &[rule(Token, "alive/plant", "its own liveliness token")];

const SITE: &[Rule] = &[
    rule(
        Subscribe,
        "zone/*/reading",
        "it records what the gateway zones read from their field devices",
    ),
    rule(Token, "alive/site", "its own liveliness token"),
];

const ZONE: &[Rule] = &[
    rule(
        Publish,
        "zone/*/state",
        "a zone agent reports its zone's state to the controllers",
    ),
    rule(
        Publish,
        "zone/*/actuation",
        "a zone agent actuates its set points on the plant or site",
    ),
    rule(
        Publish,
        "zone/*/reading",
        "a gateway zone agent reports its field device's reading to the site",
    ),
    rule(Subscribe, "zone/*/sensors", "it reads its zone's sensors"),
    rule(
        Subscribe,
        "zone/*/command",
        "it reads the controller's commands",
    ),
    rule(Subscribe, "episode", "it starts and stops with the episode"),
    rule(
        Token,
        "alive/zone-$*",
        "its own liveliness token (zone-<i>)",
    ),
];

const CONTROLLER: &[Rule] = &[
    rule(
        Publish,
        "zone/*/command",
        "only the controller commands the zones",
    ),
    rule(
        Subscribe,
        "site",
        "it decides on the step's clock and outdoor conditions",
    ),
    rule(Subscribe, "zone/*/state", "it decides on the zones' states"),
    rule(Subscribe, "episode", "it starts and stops with the episode"),
    rule(Token, "alive/controller", "its own liveliness token"),
];

const SHADOWS: &[Rule] = &[
    rule(
        Publish,
        "zone/*/shadow/*",
        "a shadow's commands go to the recorder, on keys no zone reads",
    ),
    rule(Subscribe, "site", "it sees what the controller sees"),
    rule(
        Subscribe,
        "zone/*/state",
        "it sees what the controller sees",
    ),
    rule(Subscribe, "episode", "it starts and stops with the episode"),
    rule(Token, "alive/shadows", "its own liveliness token"),
];

const RECORDER: &[Rule] = &[
    rule(
        Publish,
        "record/ack",
        "it tells the plant or site which records it has kept",
    ),
    rule(Subscribe, "record", "it keeps the plant's step records"),
    rule(Subscribe, "episode", "it ends with the episode"),
    rule(
        Subscribe,
        "zone/*/command",
        "it keeps the commanding controller's commands beside the shadows'",
    ),
    rule(
        Subscribe,
        "zone/*/shadow/*",
        "it keeps the shadows' commands and their agreement",
    ),
    rule(Token, "alive/recorder", "its own liveliness token"),
];

const ROUTER: &[Rule] = &[rule(
    Relay,
    "**",
    "routers relay between hosts what each host's router let in under these same rules; \
     the launcher's session is its host's router",
)];

/// What `role` may do on a run's keys.
pub(crate) fn rules(role: Role) -> Vec<Rule> {
    match role {
        Role::Plant => [PLANT_LIKE, PLANT, WATCH].concat(),
        Role::Site => [PLANT_LIKE, SITE, WATCH].concat(),
        Role::Zone => [ZONE, WATCH].concat(),
        Role::Controller => [CONTROLLER, WATCH].concat(),
        Role::Shadows => [SHADOWS, WATCH].concat(),
        Role::Recorder => [RECORDER, WATCH].concat(),
        Role::Router => ROUTER.to_vec(),
    }
}

/// Who a session is: its role, known by its certificate's common name, its username, or both
/// (a session must then show both).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct Identity {
    pub role: Role,
    pub common_name: Option<String>,
    pub username: Option<String>,
}

impl Identity {
    /// `role` on `host` with a certificate from `vavswarm certs` (common name `<role>.<host>`).
    pub fn certificate(role: Role, host: &str) -> Identity {
        Identity::common_name(role, super::common_name(role, host))
    }

    /// `role`, known by a certificate's common name (your own PKI's).
    pub fn common_name(role: Role, common_name: impl Into<String>) -> Identity {
        Identity {
            role,
            common_name: Some(common_name.into()),
            username: None,
        }
    }

    /// `role`, known by the username it authenticates with.
    pub fn username(role: Role, username: impl Into<String>) -> Identity {
        Identity {
            role,
            common_name: None,
            username: Some(username.into()),
        }
    }
}

/// An access control that cannot be built.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum AclError {
    #[error("{0}")]
    Run(#[from] vavswarm_proto::KeyError),
    #[error(
        "an identity of role {0} has neither a common name nor a username: it would match every session"
    )]
    Anonymous(Role),
    #[error("an identity of role {0} has an empty common name or username")]
    Empty(Role),
    #[error(
        "{who} is given two roles ({first} and {second}): it would be allowed both; give each role its own certificate or user"
    )]
    TwoRoles {
        who: String,
        first: Role,
        second: Role,
    },
    #[error("zenoh refused the access control: {0}")]
    Config(String),
}

fn messages(grant: Grant) -> &'static [(&'static str, &'static str)] {
    match grant {
        Publish => &[("put", "ingress"), ("declare_subscriber", "egress")],
        Subscribe => &[("declare_subscriber", "ingress"), ("put", "egress")],
        Token => &[("liveliness_token", "ingress")],
        WatchTokens => &[
            ("declare_liveliness_subscriber", "ingress"),
            ("liveliness_token", "egress"),
        ],
        Relay => &[
            ("put", "ingress"),
            ("put", "egress"),
            ("declare_subscriber", "ingress"),
            ("declare_subscriber", "egress"),
            ("liveliness_token", "ingress"),
            ("liveliness_token", "egress"),
            ("declare_liveliness_subscriber", "ingress"),
            ("declare_liveliness_subscriber", "egress"),
            ("liveliness_query", "ingress"),
            ("liveliness_query", "egress"),
        ],
    }
}

/// zenoh's `access_control` section for run `run_id`, allowing each of `identities` what
/// its role may do ([`rules`]) and everything else to no one.
pub(crate) fn access_control(run_id: &str, identities: &[Identity]) -> Result<Value, AclError> {
    let keys = Keys::new(run_id)?;
    let prefix = keys.everything();
    let prefix = prefix.trim_end_matches("/**");
    let mut owner: BTreeMap<(bool, &str), Role> = BTreeMap::new();
    let mut by_role: BTreeMap<Role, Vec<&Identity>> = BTreeMap::new();
    for identity in identities {
        let names = [
            (true, identity.common_name.as_deref()),
            (false, identity.username.as_deref()),
        ];
        if names.iter().all(|(_, n)| n.is_none()) {
            return Err(AclError::Anonymous(identity.role));
        }
        for (is_cn, name) in names {
            let Some(name) = name else { continue };
            if name.trim().is_empty() {
                return Err(AclError::Empty(identity.role));
            }
            if let Some(&first) = owner.get(&(is_cn, name))
                && first != identity.role
            {
                return Err(AclError::TwoRoles {
                    who: if is_cn {
                        format!("common name {name}")
                    } else {
                        format!("user {name}")
                    },
                    first,
                    second: identity.role,
                });
            }
            owner.insert((is_cn, name), identity.role);
        }
        by_role.entry(identity.role).or_default().push(identity);
    }

    let (mut zenoh_rules, mut subjects, mut policies) = (Vec::new(), Vec::new(), Vec::new());
    for (role, identities) in by_role {
        // One zenoh rule per message and flow, listing every key the role has it on.
        let mut grouped: BTreeMap<(&str, &str), BTreeSet<String>> = BTreeMap::new();
        for rule in rules(role) {
            for &(message, flow) in messages(rule.grant) {
                grouped
                    .entry((message, flow))
                    .or_default()
                    .insert(format!("{prefix}/{}", rule.key));
            }
        }
        let mut rule_ids = Vec::new();
        for ((message, flow), key_exprs) in grouped {
            let id = format!("{role}-{message}-{flow}");
            zenoh_rules.push(json!({
                "id": id,
                "permission": "allow",
                "messages": [message],
                "flows": [flow],
                "key_exprs": key_exprs,
            }));
            rule_ids.push(id);
        }
        let mut subject_ids = Vec::new();
        for (i, identity) in identities.into_iter().enumerate() {
            let id = format!("{role}-{i}");
            let mut subject = json!({ "id": id });
            if let Some(cn) = &identity.common_name {
                subject["cert_common_names"] = json!([cn]);
            }
            if let Some(user) = &identity.username {
                subject["usernames"] = json!([user]);
            }
            subjects.push(subject);
            subject_ids.push(id);
        }
        policies.push(json!({
            "id": role.name(),
            "rules": rule_ids,
            "subjects": subject_ids,
        }));
    }
    Ok(json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": zenoh_rules,
        "subjects": subjects,
        "policies": policies,
    }))
}

/// Turns on, in `config` (a router's), the access control of `access_control`.
pub fn apply(
    config: &mut zenoh::Config,
    run_id: &str,
    identities: &[Identity],
) -> Result<(), AclError> {
    let section = access_control(run_id, identities)?;
    config
        .insert_json5("access_control", &section.to_string())
        .map_err(|e| AclError::Config(e.to_string()))
}

#[cfg(test)]
mod tests;
