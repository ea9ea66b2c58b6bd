//! Times the MPC's per-step decision (run it in release mode):
//!
//! `cargo run --release -p vavswarm-agents --example mpc_decision_time`
//!
//! A simulated week of decisions of the default MPC on a six-zone model
//! ([`vavswarm_agents::bench::mpc_decision`]).

fn main() -> Result<(), vavswarm_agents::MpcError> {
    let steps = 7 * 288;
    let t = vavswarm_agents::bench::mpc_decision(steps)?;
    println!(
        "{steps} decisions: {:.1} µs each on average ({:.0} plans rolled out per decision, {:.1} s for a 105,120-step year); {} zone-steps ON",
        t.decision_us,
        t.evaluations_per_decision,
        t.decision_us * 1e-6 * 105_120.0,
        t.on_zone_steps
    );
    Ok(())
}
