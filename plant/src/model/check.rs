//! The range checks of plan and envelope fields: each gives the field's name and what is
//! wrong with its value, for the caller to wrap in its own error.

pub(crate) fn positive(v: f64, field: &str) -> Result<(), (String, String)> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err((field.into(), format!("({v}) must be greater than 0")))
    }
}

pub(crate) fn non_negative(v: f64, field: &str) -> Result<(), (String, String)> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err((field.into(), format!("({v}) must be 0 or more")))
    }
}

/// Strictly inside (0, 1).
pub(crate) fn fraction(v: f64, field: &str) -> Result<(), (String, String)> {
    if v.is_finite() && v > 0.0 && v < 1.0 {
        Ok(())
    } else {
        Err((
            field.into(),
            format!("({v}) must be strictly between 0 and 1"),
        ))
    }
}

pub(crate) fn in_range(v: f64, lo: f64, hi: f64, field: &str) -> Result<(), (String, String)> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err((field.into(), format!("({v}) must be between {lo} and {hi}")))
    }
}
