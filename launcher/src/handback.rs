//! Handing field devices back when a zone's node could not: the supervisor gives back every
//! command slot of a gateway zone whose node ended without doing it (killed outright, or
//! ended by an error before it could), and `vavswarm relinquish` does it for every zone of a
//! swarm file after a crash of the whole machine.

use std::path::PathBuf;
use std::thread::JoinHandle;

use anyhow::{Context, Result, bail};
use clap::Args;
use vavswarm_gateway::device::AnyDevice;
use vavswarm_gateway::gateway::Gateway;
use vavswarm_gateway::points::DeviceKind;
use vavswarm_swarm::SwarmFile;

/// `vavswarm relinquish FILE`: give back every command slot the swarm's gateway zones write.
#[derive(Args, Debug)]
pub struct RelinquishArgs {
    /// The swarm file whose zone devices to hand back (its `[zones] source = "gateway"`).
    pub swarm: PathBuf,
    /// Only this zone (its index), not all of them.
    #[arg(long)]
    pub zone: Option<u32>,
}

/// What handing one zone's device back did.
#[derive(Debug, Clone, serde::Serialize)]
pub(crate) struct HandedBack {
    pub zone: u32,
    /// The device, as its address.
    pub device: String,
    /// Command points still held because the device refused or did not answer (empty: every
    /// slot is free).
    pub still_held: Vec<String>,
    pub errors: Vec<String>,
}

/// Gives back every command slot of zone `zone`'s device, from the swarm file's point map.
pub(crate) fn zone(swarm: &SwarmFile, zone: u32) -> Result<HandedBack> {
    let field = swarm.field_device(zone)?;
    let map = field
        .device
        .point_map(DeviceKind::Zone)
        .with_context(|| format!("zones.devices[{zone}]"))?;
    let config = field.device.config();
    let name = format!("{config:?}");
    let mut gateway: Gateway<AnyDevice> = Gateway::new(config.device(), map, field.gateway);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start an I/O runtime to hand the device back")?;
    let (still_held, errors) = match rt.block_on(gateway.relinquish_every_command()) {
        Ok(()) => (Vec::new(), Vec::new()),
        Err(e) => (
            e.pending.iter().map(|r| r.name().to_string()).collect(),
            e.errors.iter().map(ToString::to_string).collect(),
        ),
    };
    Ok(HandedBack {
        zone,
        device: name,
        still_held,
        errors,
    })
}

/// [`zone`] on a thread of its own (a device that does not answer costs its timeouts), with
/// what it did said on the console.
pub(crate) fn zone_in_background(swarm: &SwarmFile, zone_index: u32) -> JoinHandle<()> {
    let swarm = swarm.clone();
    std::thread::spawn(move || match zone(&swarm, zone_index) {
        Ok(done) if done.still_held.is_empty() => eprintln!(
            "vavswarm: zone-{zone_index} ended without handing its device back: every command slot given back"
        ),
        Ok(done) => eprintln!(
            "vavswarm: zone-{zone_index}'s device still holds {:?} ({}): run `vavswarm relinquish` once it answers",
            done.still_held,
            done.errors.join("; ")
        ),
        Err(e) => eprintln!("vavswarm: zone-{zone_index}'s device not handed back: {e:#}"),
    })
}

/// `vavswarm relinquish`: every (or one) gateway zone of the file handed back; returns whether
/// every slot is free.
pub fn run(args: &RelinquishArgs, json: bool) -> Result<bool> {
    let swarm = SwarmFile::load(&args.swarm)?;
    if !swarm.has_site() {
        bail!(
            "{}: its zones are simulated ([zones] source is not \"gateway\"): there is no device to hand back",
            args.swarm.display()
        );
    }
    let zones: Vec<u32> = match args.zone {
        Some(z) if z < swarm.zones.count => vec![z],
        Some(z) => bail!(
            "--zone {z}: the swarm has zones 0 to {}",
            swarm.zones.count - 1
        ),
        None => (0..swarm.zones.count).collect(),
    };
    let done: Vec<HandedBack> = zones
        .iter()
        .map(|&z| zone(&swarm, z))
        .collect::<Result<_>>()?;
    let free = done.iter().all(|d| d.still_held.is_empty());
    if json {
        vavswarm_run::print_json(&done)?;
    } else {
        for d in &done {
            match d.still_held.is_empty() {
                true => println!("zone {}: every command slot free ({})", d.zone, d.device),
                false => println!(
                    "zone {}: still held {:?} ({}): {}",
                    d.zone,
                    d.still_held,
                    d.device,
                    d.errors.join("; ")
                ),
            }
        }
    }
    Ok(free)
}
