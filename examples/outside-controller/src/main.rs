//! An outside controller, written against the wire contract alone (`vavswarm-proto`'s keys
//! and messages, and zenoh): it joins a running swarm as a zenoh client of the launcher's
//! `host:port`, and answers each zone's state with the command the building's schedule would
//! give (71-74 °F on work days 03:00-19:00, 65-80 °F otherwise).
//!
//! Run it beside a swarm whose file says `[controller] kind = "none"` and `[bus] port = 7447`.
//! Such zones do not wait for a command: they follow their schedule and take a command only
//! if it comes before they act, so on one machine nearly every one of these comes too late
//! (counted as dropped). Stepping in lock-step needs the swarm to wait for an outside
//! controller as it waits for its own, which the swarm file cannot ask for yet.
//!
//! ```sh
//! cargo run -p vavswarm-example-outside-controller -- tcp/127.0.0.1:7447 <run-id>
//! ```

use std::collections::HashMap;

use anyhow::{Context, Result};
use vavswarm_proto::v1::{SiteObservation, ZoneCommand, ZoneState, zone_command};
use vavswarm_proto::{Keys, Message, Topic, paper};
use zenoh::Wait;

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let usage = "usage: outside-controller <launcher endpoint, e.g. tcp/127.0.0.1:7447> <run id>";
    let (endpoint, run_id) = (args.next().context(usage)?, args.next().context(usage)?);
    let keys = Keys::new(&run_id)?;

    // A client of the launcher, with the swarm's default transport: low latency, no QoS.
    let mut config = zenoh::Config::default();
    for (key, value) in [
        ("mode", "\"client\"".to_string()),
        ("connect/endpoints", format!("[{endpoint:?}]")),
        ("scouting/multicast/enabled", "false".into()),
        ("transport/unicast/lowlatency", "true".into()),
        ("transport/unicast/qos/enabled", "false".into()),
    ] {
        config
            .insert_json5(key, &value)
            .map_err(|e| anyhow::anyhow!("{key}: {e}"))?;
    }
    let session = zenoh::open(config).wait().map_err(zenoh_error)?;
    let site = session
        .declare_subscriber(keys.key(&Topic::Site))
        .wait()
        .map_err(zenoh_error)?;
    let states = session
        .declare_subscriber(keys.all_zones("state"))
        .wait()
        .map_err(zenoh_error)?;

    // The site observation of each step: its calendar decides the band.
    let mut calendar: HashMap<u64, SiteObservation> = HashMap::new();
    let wait = std::time::Duration::from_millis(200);
    loop {
        let Ok(Some(sample)) = states.recv_timeout(wait) else {
            continue;
        };
        let state = ZoneState::decode(&*sample.payload().to_bytes())?;
        let Some(header) = state.header.clone() else {
            continue;
        };
        // The site's message of the step may come after a zone's, from another publisher.
        while !calendar.contains_key(&header.step) {
            let Ok(Some(sample)) = site.recv_timeout(wait) else {
                break;
            };
            let obs = SiteObservation::decode(&*sample.payload().to_bytes())?;
            let step = obs.header.as_ref().map_or(0, |h| h.step);
            calendar.retain(|s, _| *s + 2 > step);
            calendar.insert(step, obs);
        }
        let Some(time) = calendar.get(&header.step).and_then(|o| o.time) else {
            continue;
        };
        let occupied = paper::is_workday(time.day_of_week, time.holiday)
            && (3.0..19.0).contains(&(time.hour_of_day + 1e-9));
        let (heating_f, cooling_f) = if occupied { (71.0, 74.0) } else { (65.0, 80.0) };
        let command = ZoneCommand {
            header: Some(header),
            zone: state.zone,
            command: Some(zone_command::Command::Setpoints(
                vavswarm_proto::v1::Setpoints {
                    heating_c: paper::f_to_c(heating_f),
                    cooling_c: paper::f_to_c(cooling_f),
                },
            )),
            controller: "outside-example".into(),
        };
        let key = keys.key(&Topic::ZoneCommand(state.zone));
        session
            .put(key, command.encode_to_vec())
            .wait()
            .map_err(zenoh_error)?;
    }
}

fn zenoh_error(e: zenoh::Error) -> anyhow::Error {
    anyhow::anyhow!("zenoh: {e}")
}
