//! Reading back figures that may be NaN: serde_json writes a non-finite number as `null`,
//! which a plain `f64` refuses. These read `null` as NaN, so a run file's KPIs read back as
//! the figures that were written.

use serde::{Deserialize, Deserializer};

/// An `f64`, `null` read as NaN.
pub(crate) fn f64<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// A list of `f64`, each `null` read as NaN.
pub(crate) fn vec<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    let values = Vec::<Option<f64>>::deserialize(d)?;
    Ok(values.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

/// A pair of `f64`, each `null` read as NaN.
pub(crate) fn pair<'de, D: Deserializer<'de>>(d: D) -> Result<(f64, f64), D::Error> {
    let (a, b) = <(Option<f64>, Option<f64>)>::deserialize(d)?;
    Ok((a.unwrap_or(f64::NAN), b.unwrap_or(f64::NAN)))
}

#[cfg(test)]
mod tests {
    #[derive(serde::Deserialize)]
    struct Figures {
        #[serde(deserialize_with = "super::f64")]
        mean: f64,
        #[serde(deserialize_with = "super::vec")]
        zones: Vec<f64>,
        #[serde(deserialize_with = "super::pair")]
        band: (f64, f64),
    }

    #[test]
    fn null_reads_back_as_nan_and_numbers_as_themselves() {
        let written = serde_json::json!({ "mean": f64::NAN, "zones": [1.5, f64::NAN], "band": [71.0, f64::INFINITY] });
        assert_eq!(written["mean"], serde_json::Value::Null);
        let back: Figures = serde_json::from_value(written).unwrap();
        assert!(back.mean.is_nan());
        assert_eq!(back.zones[0], 1.5);
        assert!(back.zones[1].is_nan());
        assert_eq!(back.band.0, 71.0);
        assert!(back.band.1.is_nan());
    }
}
