//! The vavswarm wire contract: the protobuf messages every node speaks ([`v1`], from
//! `proto/vavswarm/v1/swarm.proto`) and the one key-expression scheme they travel on
//! ([`keys`]). It is the only thing nodes share: a real zone gateway, or a controller written
//! by someone else in any language, joins a swarm by speaking these messages on these keys.

pub mod keys;
pub mod paper;

/// The messages of version 1 (package `vavswarm.v1`).
#[allow(missing_docs)]
pub mod v1 {
    include!(concat!(env!("OUT_DIR"), "/vavswarm.v1.rs"));
}

pub use keys::{KeyError, Keys, Topic};
pub use prost::Message;

/// Encodes a message for the wire.
pub fn encode<M: prost::Message>(message: &M) -> Vec<u8> {
    message.encode_to_vec()
}

/// Decodes a message from the wire.
pub fn decode<M: prost::Message + Default>(bytes: &[u8]) -> Result<M, prost::DecodeError> {
    M::decode(bytes)
}

#[cfg(test)]
mod tests {
    use super::v1::*;
    use super::*;

    #[test]
    fn messages_round_trip_with_their_header() {
        let command = ZoneCommand {
            header: Some(Header {
                run_id: "r1".into(),
                episode: 2,
                step: 42,
                sim_hours: 3.5,
            }),
            zone: 3,
            command: Some(zone_command::Command::Policy(ComfortPolicy::On as i32)),
            controller: "dqn".into(),
        };
        let back: ZoneCommand = decode(&encode(&command)).unwrap();
        assert_eq!(back, command);
        assert_eq!(
            back.command,
            Some(zone_command::Command::Policy(ComfortPolicy::On.into()))
        );
    }

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        assert!(decode::<ZoneSensors>(&[0xff, 0xff, 0xff, 0xff, 0x0f]).is_err());
    }
}
