//! Reading EnergyPlus's own meter report (`eplusout.mtr`), to check our per-step sums
//! against the engine's run-period totals.

use std::collections::HashMap;

/// The run-period totals of every meter reported at `RunPeriod` frequency, by meter name
/// (e.g. "Electricity:HVAC"), in the meter's unit (J for energy). When several environments
/// were reported, the last one's values are kept.
pub fn run_period_totals(mtr_text: &str) -> HashMap<String, f64> {
    let mut names: HashMap<&str, String> = HashMap::new();
    let mut totals = HashMap::new();
    let mut in_dictionary = true;
    for line in mtr_text.lines() {
        if in_dictionary {
            if line.starts_with("End of Data Dictionary") {
                in_dictionary = false;
            } else if line.contains("!RunPeriod")
                && let Some((code, rest)) = line.split_once(',')
                && let Some((_count, label)) = rest.split_once(',')
            {
                // "Electricity:HVAC [J] !RunPeriod [Value,...]"
                let name = label.split(['[', '!']).next().unwrap_or("").trim();
                names.insert(code.trim(), name.to_string());
            }
            continue;
        }
        let mut fields = line.split(',');
        let (Some(code), Some(value)) = (fields.next(), fields.next()) else {
            continue;
        };
        if let Some(name) = names.get(code.trim())
            && let Ok(v) = value.trim().parse::<f64>()
        {
            totals.insert(name.clone(), v);
        }
    }
    totals
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_run_period_meters() {
        let text = "Program Version,EnergyPlus, Version 25.2.0
1,5,Environment Title[],Latitude[deg],Longitude[deg],Time Zone[],Elevation[m]
5,1,Cumulative Days of Simulation[] ! When Run Period Report Variables Requested
13,11,Electricity:HVAC [J] !RunPeriod [Value,Min,Month,Day,Hour,Minute,Max,Month,Day,Hour,Minute]
14,11,Fans:Electricity [J] !RunPeriod [Value,Min,Month,Day,Hour,Minute,Max,Month,Day,Hour,Minute]
End of Data Dictionary
1,RUN PERIOD 1,  34.90, -82.22,  -5.00, 292.00
5,3
13,1234567.5,0.0,1,4,1,5,3456.0,1,6,15,0
14,42.0,0.0,1,4,1,5,3.0,1,6,15,0
End of Data";
        let totals = run_period_totals(text);
        assert_eq!(totals["Electricity:HVAC"], 1234567.5);
        assert_eq!(totals["Fans:Electricity"], 42.0);
        assert_eq!(totals.len(), 2);
    }
}
