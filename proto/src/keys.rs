//! The key-expression scheme, in one place. Every key starts with `vavswarm/<run-id>/`, so
//! several swarms share one zenoh network without hearing each other.
//!
//! | key | message | from -> to |
//! |---|---|---|
//! | `vavswarm/<run>/site` | `SiteObservation` | plant -> all |
//! | `vavswarm/<run>/zone/<i>/sensors` | `ZoneSensors` | plant or gateway -> zone agent i |
//! | `vavswarm/<run>/zone/<i>/state` | `ZoneState` | zone agent i -> controllers, recorder |
//! | `vavswarm/<run>/zone/<i>/command` | `ZoneCommand` | controller -> zone agent i |
//! | `vavswarm/<run>/zone/<i>/actuation` | `ZoneActuation` | zone agent i -> plant or site |
//! | `vavswarm/<run>/zone/<i>/reading` | `ZoneReading` | gateway zone agent i -> site |
//! | `vavswarm/<run>/zone/<i>/shadow/<name>` | `ZoneCommand` | shadow controller `<name>` -> recorder (no zone applies it) |
//! | `vavswarm/<run>/episode` | `EpisodeControl` | launcher, plant -> all |
//! | `vavswarm/<run>/record` | `StepRecord` | plant -> recorder |
//! | `vavswarm/<run>/record/ack` | `RecordAck` | recorder -> plant |
//! | `vavswarm/<run>/alive/<node>` | liveliness token | each node |
//! | `vavswarm/<run>/supervised/<node>` | liveliness token | the node's supervisor, while it runs or will be restarted |
//!
//! Zones are numbered from 0 in the plant's zone order.

/// A run id that cannot be part of a key.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("run id {0:?} is not usable in keys: use 1-64 letters, digits, '-', '_' or '.'")]
pub struct KeyError(pub String);

/// Checks a run id or node name: 1-64 of `[A-Za-z0-9._-]`, so it is one plain key chunk.
pub fn valid_chunk(text: &str) -> bool {
    (1..=64).contains(&text.len())
        && text
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
}

/// The keys of one run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    prefix: String,
}

/// What a key names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Topic {
    Site,
    ZoneSensors(u32),
    ZoneState(u32),
    ZoneCommand(u32),
    ZoneActuation(u32),
    ZoneReading(u32),
    /// What shadow controller `.1` would command zone `.0` (never applied).
    ZoneShadow(u32, String),
    Episode,
    Record,
    RecordAck,
    Alive(String),
    Supervised(String),
}

impl Keys {
    /// The keys of run `run_id`.
    pub fn new(run_id: &str) -> Result<Keys, KeyError> {
        if !valid_chunk(run_id) {
            return Err(KeyError(run_id.to_string()));
        }
        Ok(Keys {
            prefix: format!("vavswarm/{run_id}"),
        })
    }

    /// The run id.
    pub fn run_id(&self) -> &str {
        &self.prefix["vavswarm/".len()..]
    }

    /// The key of a topic.
    pub fn key(&self, topic: &Topic) -> String {
        let p = &self.prefix;
        match topic {
            Topic::Site => format!("{p}/site"),
            Topic::ZoneSensors(i) => format!("{p}/zone/{i}/sensors"),
            Topic::ZoneState(i) => format!("{p}/zone/{i}/state"),
            Topic::ZoneCommand(i) => format!("{p}/zone/{i}/command"),
            Topic::ZoneActuation(i) => format!("{p}/zone/{i}/actuation"),
            Topic::ZoneReading(i) => format!("{p}/zone/{i}/reading"),
            Topic::ZoneShadow(i, name) => format!("{p}/zone/{i}/shadow/{name}"),
            Topic::Episode => format!("{p}/episode"),
            Topic::Record => format!("{p}/record"),
            Topic::RecordAck => format!("{p}/record/ack"),
            Topic::Alive(node) => format!("{p}/alive/{node}"),
            Topic::Supervised(node) => format!("{p}/supervised/{node}"),
        }
    }

    /// Every zone's key of one kind: `kind` is "sensors", "state", "command", "actuation" or
    /// "reading".
    pub fn all_zones(&self, kind: &str) -> String {
        format!("{}/zone/*/{kind}", self.prefix)
    }

    /// Every shadow controller's commands to every zone.
    pub fn all_shadows(&self) -> String {
        format!("{}/zone/*/shadow/*", self.prefix)
    }

    /// Every node's liveliness token.
    pub fn all_alive(&self) -> String {
        format!("{}/alive/*", self.prefix)
    }

    /// Every supervisor's token for its nodes.
    pub fn all_supervised(&self) -> String {
        format!("{}/supervised/*", self.prefix)
    }

    /// Everything of this run.
    pub fn everything(&self) -> String {
        format!("{}/**", self.prefix)
    }

    /// What `key` names, if it is a key of this run.
    pub fn parse(&self, key: &str) -> Option<Topic> {
        let rest = key.strip_prefix(&self.prefix)?.strip_prefix('/')?;
        let parts: Vec<&str> = rest.split('/').collect();
        match parts.as_slice() {
            ["site"] => Some(Topic::Site),
            ["episode"] => Some(Topic::Episode),
            ["record"] => Some(Topic::Record),
            ["record", "ack"] => Some(Topic::RecordAck),
            ["alive", node] if valid_chunk(node) => Some(Topic::Alive(node.to_string())),
            ["supervised", node] if valid_chunk(node) => Some(Topic::Supervised(node.to_string())),
            ["zone", i, kind] => {
                let i: u32 = i.parse().ok()?;
                match *kind {
                    "sensors" => Some(Topic::ZoneSensors(i)),
                    "state" => Some(Topic::ZoneState(i)),
                    "command" => Some(Topic::ZoneCommand(i)),
                    "actuation" => Some(Topic::ZoneActuation(i)),
                    "reading" => Some(Topic::ZoneReading(i)),
                    _ => None,
                }
            }
            ["zone", i, "shadow", name] if valid_chunk(name) => {
                Some(Topic::ZoneShadow(i.parse().ok()?, name.to_string()))
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_parses_back() {
        let keys = Keys::new("baseline-1").unwrap();
        for topic in [
            Topic::Site,
            Topic::ZoneSensors(0),
            Topic::ZoneState(5),
            Topic::ZoneCommand(12),
            Topic::ZoneActuation(3),
            Topic::ZoneReading(7),
            Topic::ZoneShadow(2, "pid".into()),
            Topic::Episode,
            Topic::Record,
            Topic::RecordAck,
            Topic::Alive("zone-2".into()),
            Topic::Supervised("plant".into()),
        ] {
            let key = keys.key(&topic);
            assert!(key.starts_with("vavswarm/baseline-1/"), "{key}");
            assert_eq!(keys.parse(&key), Some(topic));
        }
        assert_eq!(
            keys.key(&Topic::ZoneState(4)),
            "vavswarm/baseline-1/zone/4/state"
        );
        assert_eq!(keys.all_zones("state"), "vavswarm/baseline-1/zone/*/state");
        assert_eq!(
            keys.key(&Topic::ZoneShadow(1, "mpc".into())),
            "vavswarm/baseline-1/zone/1/shadow/mpc"
        );
        assert_eq!(keys.all_shadows(), "vavswarm/baseline-1/zone/*/shadow/*");
    }

    #[test]
    fn other_runs_and_malformed_keys_are_not_ours() {
        let keys = Keys::new("a").unwrap();
        assert_eq!(keys.parse("vavswarm/ab/site"), None);
        assert_eq!(keys.parse("vavswarm/b/site"), None);
        assert_eq!(keys.parse("vavswarm/a/zone/x/state"), None);
        assert_eq!(keys.parse("vavswarm/a/zone/1/temperature"), None);
        assert_eq!(keys.parse("vavswarm/a/zone/1/state/extra"), None);
        assert_eq!(keys.parse("vavswarm/a/zone/1/shadow/a*b"), None);
        assert_eq!(keys.parse("vavswarm/a/zone/x/shadow/pid"), None);
        assert_eq!(keys.parse("vavswarm/a/zone/1/shadow/pid/extra"), None);
    }

    #[test]
    fn run_ids_must_be_one_plain_chunk() {
        for bad in ["", "a/b", "a*", "$x", "with space", &"x".repeat(65)] {
            assert!(Keys::new(bad).is_err(), "{bad:?}");
        }
        assert_eq!(
            Keys::new("run_2026-12-12.1").unwrap().run_id(),
            "run_2026-12-12.1"
        );
    }
}
