//! The joint action (section "HVAC Control Actions"): one logical action per zone, comfort
//! policy ON (1) or OFF (0), so 2^n joint actions for n zones (64 for the paper's six).
//! Bit i of the action index is zone i's policy: action 0 = every zone OFF, 2^n − 1 = all ON.

use super::{LearnError, Result};

/// The most zones a joint action can cover (2^16 = 65,536 network outputs).
pub(crate) const MAX_ZONES: usize = 16;

/// Number of joint actions for `zones` zones: 2^zones.
pub(crate) fn action_count(zones: usize) -> Result<usize> {
    if zones == 0 || zones > MAX_ZONES {
        return Err(LearnError::Input(format!(
            "joint actions cover 1 to {MAX_ZONES} zones, not {zones}"
        )));
    }
    Ok(1 << zones)
}

/// The joint action of per-zone policies (true = ON): bit i = `policies[i]`.
pub(crate) fn encode(policies: &[bool]) -> Result<usize> {
    action_count(policies.len())?;
    Ok(policies
        .iter()
        .enumerate()
        .filter(|(_, on)| **on)
        .fold(0, |action, (i, _)| action | (1 << i)))
}

/// The per-zone policies (true = ON) of joint action `action` for `zones` zones.
pub(crate) fn decode(action: usize, zones: usize) -> Result<Vec<bool>> {
    if action >= action_count(zones)? {
        return Err(LearnError::Input(format!(
            "action {action} is out of range for {zones} zones"
        )));
    }
    Ok((0..zones).map(|i| action & (1 << i) != 0).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn six_zones_have_64_actions() {
        assert_eq!(action_count(6).unwrap(), 64);
        assert_eq!(action_count(1).unwrap(), 2);
        assert!(action_count(0).is_err());
        assert!(action_count(17).is_err());
    }

    #[test]
    fn bit_i_is_zone_i() {
        assert_eq!(encode(&[false; 6]).unwrap(), 0);
        assert_eq!(encode(&[true; 6]).unwrap(), 63);
        assert_eq!(
            encode(&[true, false, false, false, false, false]).unwrap(),
            1
        );
        assert_eq!(
            encode(&[false, true, false, true, false, false]).unwrap(),
            0b1010
        );
        assert_eq!(
            decode(0b100001, 6).unwrap(),
            vec![true, false, false, false, false, true]
        );
    }

    #[test]
    fn encode_and_decode_are_inverse() {
        for action in 0..64 {
            assert_eq!(encode(&decode(action, 6).unwrap()).unwrap(), action);
        }
        assert!(decode(64, 6).is_err());
    }
}
