//! HVAC templates: one packaged VAV system and one parallel fan-powered box per zone, and the
//! thermostat that carries the building schedule.

use super::floorplan::FloorPlan;
use super::names::zone_name;
use super::schedules as sched;
use super::text::{Idf, num};

/// Name of the thermostat template every zone uses.
pub const THERMOSTAT: &str = "Building Schedule";

pub(crate) fn write_thermostat(idf: &mut Idf) {
    idf.object(
        "HVACTemplate:Thermostat",
        &[
            (THERMOSTAT, "Name"),
            (sched::HEATING_SETPOINTS, "Heating Setpoint Schedule Name"),
            ("", "Constant Heating Setpoint {C}"),
            (sched::COOLING_SETPOINTS, "Cooling Setpoint Schedule Name"),
            ("", "Constant Cooling Setpoint {C}"),
        ],
    );
}

/// Name of the packaged VAV system serving zone `zone`.
pub fn system_name(zone: &str) -> String {
    format!("{zone} PVAV")
}

pub(crate) fn write_hvac(idf: &mut Idf, plan: &FloorPlan, i: usize) {
    let h = &plan.hvac;
    let zone = zone_name(plan, i);
    let system = system_name(zone);
    idf.object(
        "HVACTemplate:System:PackagedVAV",
        &[
            (&system, "Name"),
            (sched::ALWAYS_ON, "System Availability Schedule Name"),
            ("autosize", "Supply Fan Maximum Flow Rate {m3/s}"),
            ("autosize", "Supply Fan Minimum Flow Rate {m3/s}"),
            ("DrawThrough", "Supply Fan Placement"),
            (&num(h.supply_fan_efficiency), "Supply Fan Total Efficiency"),
            (
                &num(h.supply_fan_pressure),
                "Supply Fan Delta Pressure {Pa}",
            ),
            (
                &num(h.supply_fan_motor_efficiency),
                "Supply Fan Motor Efficiency",
            ),
            ("1", "Supply Fan Motor in Air Stream Fraction"),
            ("TwoSpeedDX", "Cooling Coil Type"),
            ("", "Cooling Coil Availability Schedule Name"),
            ("", "Cooling Coil Setpoint Schedule Name"),
            (
                &num(h.supply_air_temperature),
                "Cooling Coil Design Setpoint {C}",
            ),
            ("autosize", "Cooling Coil Gross Rated Total Capacity {W}"),
            ("autosize", "Cooling Coil Gross Rated Sensible Heat Ratio"),
            (&num(h.cooling_cop), "Cooling Coil Gross Rated COP {W/W}"),
            ("Electric", "Heating Coil Type"),
            ("", "Heating Coil Availability Schedule Name"),
            ("", "Heating Coil Setpoint Schedule Name"),
            (
                &num(h.heating_coil_setpoint),
                "Heating Coil Design Setpoint {C}",
            ),
            ("autosize", "Heating Coil Capacity {W}"),
            ("", "Gas Heating Coil Efficiency"),
            ("", "Gas Heating Coil Parasitic Electric Load {W}"),
            ("autosize", "Maximum Outdoor Air Flow Rate {m3/s}"),
            ("autosize", "Minimum Outdoor Air Flow Rate {m3/s}"),
            ("ProportionalMinimum", "Minimum Outdoor Air Control Type"),
            ("", "Minimum Outdoor Air Schedule Name"),
            ("NoEconomizer", "Economizer Type"),
            ("NoLockout", "Economizer Lockout"),
            ("", "Economizer Maximum Limit Dry-Bulb Temperature {C}"),
            ("", "Economizer Maximum Limit Enthalpy {J/kg}"),
            ("", "Economizer Maximum Limit Dewpoint Temperature {C}"),
            ("", "Economizer Minimum Limit Dry-Bulb Temperature {C}"),
            ("", "Supply Plenum Name"),
            ("", "Return Plenum Name"),
            (
                &h.supply_fan_part_load,
                "Supply Fan Part-Load Power Coefficients",
            ),
            // Fans run around the clock: the availability schedule is always on.
            ("StayOff", "Night Cycle Control"),
            ("", "Night Cycle Control Zone Name"),
            ("None", "Heat Recovery Type"),
        ],
    );
    idf.object(
        "HVACTemplate:Zone:VAV:FanPowered",
        &[
            (zone, "Zone Name"),
            (&system, "Template VAV System Name"),
            (THERMOSTAT, "Template Thermostat Name"),
            ("autosize", "Primary Supply Air Maximum Flow Rate {m3/s}"),
            ("", "Zone Heating Sizing Factor"),
            ("", "Zone Cooling Sizing Factor"),
            ("autosize", "Primary Supply Air Minimum Flow Fraction"),
            ("autosize", "Secondary Supply Air Maximum Flow Rate {m3/s}"),
            ("Parallel", "Flow Type"),
            ("autosize", "Parallel Fan On Flow Fraction"),
            ("Flow/Person", "Outdoor Air Method"),
            (
                &num(h.outdoor_air_per_person),
                "Outdoor Air Flow Rate per Person {m3/s}",
            ),
            ("0", "Outdoor Air Flow Rate per Zone Floor Area {m3/s-m2}"),
            ("0", "Outdoor Air Flow Rate per Zone {m3/s}"),
            ("Electric", "Reheat Coil Type"),
            ("", "Reheat Coil Availability Schedule Name"),
            (&num(h.box_fan_efficiency), "Fan Total Efficiency"),
            (&num(h.box_fan_pressure), "Fan Delta Pressure {Pa}"),
            ("0.9", "Fan Motor Efficiency"),
            ("", "Supply Plenum Name"),
            ("", "Return Plenum Name"),
            ("None", "Baseboard Heating Type"),
            ("", "Baseboard Heating Availability Schedule Name"),
            ("autosize", "Baseboard Heating Capacity {W}"),
            (
                "SystemSupplyAirTemperature",
                "Zone Cooling Design Supply Air Temperature Input Method",
            ),
            (
                &num(h.supply_air_temperature),
                "Zone Cooling Design Supply Air Temperature {C}",
            ),
            (
                "11.11",
                "Zone Cooling Design Supply Air Temperature Difference {deltaC}",
            ),
            (
                "SupplyAirTemperature",
                "Zone Heating Design Supply Air Temperature Input Method",
            ),
            (
                &num(h.heating_supply_air_temperature),
                "Zone Heating Design Supply Air Temperature {C}",
            ),
        ],
    );
}
