//! A joining host's zenoh router as a process of its own (`vavswarm node router`), so that a
//! router that dies is started again by its host's `vavswarm join` while the host's nodes
//! live on: they are its clients, and zenoh's clients dial their router again until it
//! answers, declaring again what they had declared.

use anyhow::{Context, Result, bail};

use crate::bus::{self, RouterGuard};
use vavswarm_security::Role as SecurityRole;
use vavswarm_swarm::Role;
use vavswarm_swarm::{Host, SwarmFile};

/// The guard of `host`'s router when the swarm has certificates: its router certificate and
/// the access control. Every file the router and the nodes of `roles` (placed on `host`)
/// need is checked here, so that a missing one is named before anything starts.
pub fn guard(
    swarm: &SwarmFile,
    host: Option<&Host>,
    roles: &[Role],
    run_id: &str,
) -> Result<Option<RouterGuard>> {
    let Some(host) = host else { return Ok(None) };
    let Some(tls) = swarm.tls_files(host, SecurityRole::Router) else {
        return Ok(None);
    };
    tls.check()
        .with_context(|| format!("the router of host {} needs its certificate", host.name))?;
    for role in roles {
        if let Some(files) = swarm.tls_files(host, role.security_role()) {
            files.check().with_context(|| {
                format!(
                    "the {} node on host {} needs its certificate",
                    role.name(),
                    host.name
                )
            })?;
        }
    }
    let access = swarm
        .identities()
        .map(|identities| (run_id.to_string(), identities));
    Ok(Some(RouterGuard { tls, access }))
}

/// Runs host `name`'s router, linked to the coordinator's, until this process is stopped
/// (its launcher kills it once the host's nodes are done, and it ends with its launcher).
pub(crate) fn run(swarm: &SwarmFile, name: &str) -> Result<()> {
    let Some(host) = swarm.hosts.iter().find(|h| h.name == name) else {
        bail!("--host {name:?} is not one of the swarm file's [[hosts]]")
    };
    let Some(coordinator) = swarm.hosts.first().filter(|c| *c != host) else {
        bail!("host {name:?} is the coordinator: its router is its launcher's")
    };
    let run_id = swarm
        .run_id
        .clone()
        .context("the swarm file has no run id")?;
    let guard = guard(swarm, Some(host), &[], &run_id)?;
    let endpoint = swarm.router_endpoint(host);
    let _router = bus::start_linked_router(
        &endpoint,
        &[swarm.router_endpoint(coordinator)],
        swarm.bus.low_latency,
        guard.as_ref(),
    )?;
    tracing::info!(%endpoint, "router listening");
    loop {
        std::thread::park();
    }
}
