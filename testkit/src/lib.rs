//! Kits for the tests and the benchmarks, kept out of the product crates.
//!
//! - [`netns`]: network namespaces on a bridge as the hosts of a swarm across hosts (root).
//! - [`probe`]: one zenoh session with the swarm's security settings, as a process of its own
//!   (`vavswarm bench zenoh-probe`), for the sessions inside those namespaces.

#![warn(unreachable_pub)]

pub mod netns;
pub mod probe;
