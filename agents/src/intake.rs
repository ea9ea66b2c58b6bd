//! What every node does with a message before trusting it: check that its header is for this
//! run (and episode), and count what it drops, by reason.

use serde::{Deserialize, Serialize};
use vavswarm_proto::v1::Header;

/// Why a message was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DropReason {
    /// Its header names another run.
    ForeignRun,
    /// It is addressed to another zone (or to a zone that does not exist).
    WrongZone,
    /// Its header names another episode than the current one.
    WrongEpisode,
    /// Its step is older than the step being handled (or the step is already over).
    Stale,
    /// Its step (and zone) was already received.
    Duplicate,
    /// Its step is too far ahead to be kept.
    TooEarly,
    /// It has no header, or values that cannot be used (NaN, out of physical range, missing).
    Invalid,
    /// Its bytes did not decode (counted by the adapter through `count_undecodable`).
    Undecodable,
}

/// Messages dropped so far, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DropCounts {
    pub foreign_run: u64,
    pub wrong_zone: u64,
    pub wrong_episode: u64,
    pub stale: u64,
    pub duplicate: u64,
    pub too_early: u64,
    pub invalid: u64,
    pub undecodable: u64,
}

impl DropCounts {
    /// Counts `n` messages dropped for `reason`.
    pub fn add(&mut self, reason: DropReason, n: u64) {
        let slot = match reason {
            DropReason::ForeignRun => &mut self.foreign_run,
            DropReason::WrongZone => &mut self.wrong_zone,
            DropReason::WrongEpisode => &mut self.wrong_episode,
            DropReason::Stale => &mut self.stale,
            DropReason::Duplicate => &mut self.duplicate,
            DropReason::TooEarly => &mut self.too_early,
            DropReason::Invalid => &mut self.invalid,
            DropReason::Undecodable => &mut self.undecodable,
        };
        *slot = slot.saturating_add(n);
    }

    /// All dropped messages.
    pub fn total(&self) -> u64 {
        [
            self.foreign_run,
            self.wrong_zone,
            self.wrong_episode,
            self.stale,
            self.duplicate,
            self.too_early,
            self.invalid,
            self.undecodable,
        ]
        .iter()
        .fold(0u64, |sum, n| sum.saturating_add(*n))
    }
}

/// The header of a message, if it is present, of run `run_id` and (when `episode` is given)
/// of that episode.
pub(crate) fn check_header<'a>(
    header: Option<&'a Header>,
    run_id: &str,
    episode: Option<u32>,
) -> Result<&'a Header, DropReason> {
    let header = header.ok_or(DropReason::Invalid)?;
    if header.run_id != run_id {
        return Err(DropReason::ForeignRun);
    }
    if episode.is_some_and(|e| e != header.episode) {
        return Err(DropReason::WrongEpisode);
    }
    Ok(header)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_are_checked_in_order_run_then_episode() {
        let h = Header {
            run_id: "r".into(),
            episode: 2,
            step: 5,
            sim_hours: 0.0,
        };
        assert_eq!(check_header(Some(&h), "r", Some(2)), Ok(&h));
        assert_eq!(check_header(Some(&h), "r", None), Ok(&h));
        assert_eq!(
            check_header(Some(&h), "x", Some(1)),
            Err(DropReason::ForeignRun)
        );
        assert_eq!(
            check_header(Some(&h), "r", Some(1)),
            Err(DropReason::WrongEpisode)
        );
        assert_eq!(check_header(None, "r", None), Err(DropReason::Invalid));
    }

    #[test]
    fn counts_add_up() {
        let mut c = DropCounts::default();
        c.add(DropReason::Stale, 2);
        c.add(DropReason::Undecodable, 1);
        c.add(DropReason::Invalid, u64::MAX);
        assert_eq!(c.stale, 2);
        assert_eq!(c.total(), u64::MAX, "saturates instead of overflowing");
    }
}
