//! IDF text: objects written one field per line with the field name as a comment.

use std::fmt::Write as _;

/// An IDF being written: objects with one field per line and the field name as a comment.
#[derive(Debug, Default)]
pub(crate) struct Idf {
    text: String,
}

impl Idf {
    /// An object from (value, field name) pairs.
    pub(crate) fn object(&mut self, class: &str, fields: &[(&str, &str)]) {
        let _ = writeln!(self.text, "{class},");
        for (k, (value, note)) in fields.iter().enumerate() {
            let end = if k + 1 == fields.len() { ';' } else { ',' };
            let cell = format!("{value}{end}");
            let _ = writeln!(self.text, "  {cell:<28} !- {note}");
        }
        self.text.push('\n');
    }

    /// An object from bare values (long vertex and schedule lists).
    pub(crate) fn list(&mut self, class: &str, fields: &[String]) {
        let _ = write!(self.text, "{class},\n  ");
        self.text.push_str(&fields.join(",\n  "));
        self.text.push_str(";\n\n");
    }

    /// Verbatim IDF text.
    pub(crate) fn raw(&mut self, text: &str) {
        self.text.push_str(text.trim_end());
        self.text.push_str("\n\n");
    }

    /// The finished text.
    pub(crate) fn into_text(self) -> String {
        self.text
    }

    /// A `!` comment line.
    pub(crate) fn comment(&mut self, text: &str) {
        let _ = writeln!(self.text, "! {text}\n");
    }
}

/// A number as IDF text: at most 6 decimals, no trailing zeros, never `-0`.
pub(crate) fn num(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}
