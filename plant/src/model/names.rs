//! The names plan objects get in the IDF.

use super::floorplan::FloorPlan;

/// The IDF name of plan zone `i`: the plan's name, verbatim.
pub(crate) fn zone_name(plan: &FloorPlan, i: usize) -> &str {
    &plan.zones[i].name
}
