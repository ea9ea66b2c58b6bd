//! A first look at a model file before EnergyPlus reads it: is it there, and does it hold
//! HVAC templates that EnergyPlus must expand.

use std::path::Path;

use super::EnergyPlusError;

fn read(path: &Path) -> Result<String, EnergyPlusError> {
    let bad = |reason: String| EnergyPlusError::Input {
        what: "model",
        path: path.to_path_buf(),
        reason,
    };
    if !path.is_file() {
        return Err(bad(
            "not found (give an .idf or .epJSON file of EnergyPlus 25.2)".into(),
        ));
    }
    std::fs::read_to_string(path).map_err(|e| bad(format!("cannot be read: {e}")))
}

fn is_epjson(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("epjson") || e.eq_ignore_ascii_case("json"))
}

/// Objects of an IDF text as (class, fields), comments removed.
fn idf_objects(text: &str) -> impl Iterator<Item = Vec<&str>> {
    // Strip comments line by line, then split objects on ';'. Names never hold '!' or ';'.
    text.split(';').map(|object| {
        object
            .lines()
            .map(|l| l.split('!').next().unwrap_or(""))
            .flat_map(|l| l.split(','))
            .map(str::trim)
            .collect::<Vec<_>>()
    })
}

fn clean(fields: Vec<&str>) -> Vec<&str> {
    // A comment-only line leaves an empty leading field before the class name.
    let first = fields
        .iter()
        .position(|f| !f.is_empty())
        .unwrap_or(fields.len());
    fields[first..].to_vec()
}

/// Checks that the model file can be read and is of a kind EnergyPlus takes.
pub fn check_model(path: &Path) -> Result<(), EnergyPlusError> {
    let text = read(path)?;
    let bad = |reason: String| EnergyPlusError::Input {
        what: "model",
        path: path.to_path_buf(),
        reason,
    };
    if is_epjson(path) {
        serde_json::from_str::<serde_json::Value>(&text)
            .map_err(|e| bad(format!("is not valid epJSON: {e}")))?;
    } else if !path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("idf"))
    {
        return Err(bad("must be an .idf or .epJSON file".into()));
    }
    Ok(())
}

/// Whether the model uses `HVACTemplate:*` objects (then EnergyPlus must expand them).
pub fn has_templates(path: &Path) -> bool {
    std::fs::read_to_string(path)
        .map(|text| {
            if is_epjson(path) {
                text.contains("\"HVACTemplate:")
            } else {
                idf_objects(&text).map(clean).any(|f| {
                    f.first()
                        .is_some_and(|c| c.to_ascii_lowercase().starts_with("hvactemplate:"))
                })
            }
        })
        .unwrap_or(false)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn templates_are_found_in_idf_text() {
        let dir = tempfile::tempdir().unwrap();
        let idf = dir.path().join("m.idf");
        std::fs::write(
            &idf,
            "! HVACTemplate:Thermostat in a comment\nVersion,25.2;\nZone,Core;\n",
        )
        .unwrap();
        check_model(&idf).unwrap();
        assert!(!has_templates(&idf));
        std::fs::write(
            &idf,
            "Version,25.2;\n  hvactemplate:thermostat,T,,21,,24;\n",
        )
        .unwrap();
        assert!(has_templates(&idf));
    }

    #[test]
    fn bad_model_files_are_named() {
        let err = check_model(Path::new("/nonexistent/model.idf"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("/nonexistent/model.idf") && err.contains("not found"),
            "{err}"
        );
        let dir = tempfile::tempdir().unwrap();
        let json = dir.path().join("m.epJSON");
        std::fs::write(&json, "{ not json").unwrap();
        assert!(
            check_model(&json)
                .unwrap_err()
                .to_string()
                .contains("not valid epJSON")
        );
        let txt = dir.path().join("m.txt");
        std::fs::write(&txt, "Version,25.2;").unwrap();
        assert!(
            check_model(&txt)
                .unwrap_err()
                .to_string()
                .contains(".idf or .epJSON")
        );
    }
}
