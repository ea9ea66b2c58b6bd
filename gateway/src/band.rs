//! The paper's safe band and °F/°C conversion, as the gateway needs them: the constants and
//! conversions are [`vavswarm_proto::paper`]'s, so a gateway converts and checks exactly as
//! the zone agent does.

use vavswarm_proto::paper::SAFE_BAND_F;
pub use vavswarm_proto::paper::{c_to_f, f_to_c};

/// Lower edge of the safe band, °F.
pub const SAFE_LOW_F: f64 = SAFE_BAND_F.0;
/// Upper edge of the safe band, °F.
pub const SAFE_HIGH_F: f64 = SAFE_BAND_F.1;
/// A set point this close to a safe edge (°C) still counts as inside: a controller's own
/// °F → °C conversion may differ from ours in the last bits (the zone agent snaps to the edge
/// with the same tolerance).
const EDGE_TOLERANCE_C: f64 = 1e-6;

/// The safe band in °C, (low, high).
pub fn safe_band_c() -> (f64, f64) {
    (f_to_c(SAFE_LOW_F), f_to_c(SAFE_HIGH_F))
}

/// Whether a set point (°C) lies inside the safe band; NaN never does.
pub fn in_safe_band(t_c: f64) -> bool {
    let (low, high) = safe_band_c();
    t_c >= low - EDGE_TOLERANCE_C && t_c <= high + EDGE_TOLERANCE_C
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_band_edges_are_inside_and_beyond_them_is_not() {
        let (low, high) = safe_band_c();
        assert!(in_safe_band(low) && in_safe_band(high));
        assert!(in_safe_band(f_to_c(72.0)));
        assert!(!in_safe_band(f_to_c(59.9)) && !in_safe_band(f_to_c(90.1)));
        assert!(!in_safe_band(f64::NAN) && !in_safe_band(f64::INFINITY));
        assert_eq!(c_to_f(f_to_c(72.0)), 72.0);
    }
}
