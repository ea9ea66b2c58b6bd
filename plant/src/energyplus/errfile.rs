//! Reading EnergyPlus's `eplusout.err`: the severe and fatal messages a user must see.

/// The severe and fatal messages of an `.err` file, each joined with its `~~~` continuation
/// lines, in order.
pub fn severe_lines(err_text: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut in_severe = false;
    for line in err_text.lines() {
        let line = line.trim();
        if let Some(rest) = line
            .strip_prefix("** Severe  **")
            .or_else(|| line.strip_prefix("**  Fatal  **"))
        {
            let kind = if line.contains("Fatal") {
                "Fatal"
            } else {
                "Severe"
            };
            out.push(format!("{kind}: {}", rest.trim()));
            in_severe = true;
        } else if let Some(rest) = line.strip_prefix("**   ~~~   **") {
            if in_severe && let Some(last) = out.last_mut() {
                last.push(' ');
                last.push_str(rest.trim());
            }
        } else {
            in_severe = false;
        }
    }
    out
}

/// Number of warnings in an `.err` file.
pub fn warning_count(err_text: &str) -> u32 {
    err_text
        .lines()
        .filter(|l| l.trim_start().starts_with("** Warning **"))
        .count() as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "Program Version,EnergyPlus, Version 25.2.0
   ** Warning ** Weather file location will be used rather than entered Location object.
   **   ~~~   ** ..Location object=GREENVILLE
   ** Severe  ** <root>[Zone][Zone 1] - Missing required property 'x_origin'.
   **   ~~~   ** detail one
   **  Fatal  ** Errors occurred on processing input file. Preceding condition(s) cause termination.
   ************* EnergyPlus Terminated--Fatal Error Detected. 1 Warning; 1 Severe Errors;";

    #[test]
    fn severe_and_fatal_lines_carry_their_continuations() {
        let lines = severe_lines(SAMPLE);
        assert_eq!(lines.len(), 2);
        assert!(lines[0].starts_with("Severe: <root>[Zone][Zone 1]"));
        assert!(lines[0].ends_with("detail one"));
        assert!(lines[1].starts_with("Fatal: Errors occurred"));
        assert_eq!(warning_count(SAMPLE), 1);
    }
}
