//! A run's side of the callbacks: the model's handles, and what happens at each step.
//!
//! At the start of every zone time step of the weather run period (never sizing, never
//! warm-up) the context reads the zones and the site, asks the step handler, and writes the
//! set-point actuators; at the end of the step it reads the meters.

use super::callbacks::Callbacks;
use super::{Decision, StepHandler, validate};
use crate::energyplus::EnergyPlusError;
use crate::energyplus::api::State;
use crate::energyplus::types::*;

const WEATHER_RUN_PERIOD: i32 = 3;
const ZONE_CONTROL: &str = "Zone Temperature Control";
const HEATING_SETPOINT: &str = "Heating Setpoint";
const COOLING_SETPOINT: &str = "Cooling Setpoint";
/// Read for every zone at every step, in [`ZoneReading`] field order.
pub(super) const ZONE_VARIABLES: [&str; 4] = [
    "Zone Mean Air Temperature",
    "Zone Air Relative Humidity",
    "Zone Thermostat Heating Setpoint Temperature",
    "Zone Thermostat Cooling Setpoint Temperature",
];
/// Read at every step, in [`Site`] field order.
pub(super) const SITE_VARIABLES: [&str; 2] = [
    "Site Outdoor Air Drybulb Temperature",
    "Site Outdoor Air Relative Humidity",
];
/// `Electricity:HVAC` and its split, in [`StepEnergy`] field order.
pub const METERS: [&str; 4] = [
    "Electricity:HVAC",
    "Heating:Electricity",
    "Cooling:Electricity",
    "Fans:Electricity",
];

/// Handles bound at the first step of the run period.
pub(super) struct Bound {
    /// The controlled zones, in observation order.
    pub(super) zones: Vec<ZoneInfo>,
    /// Per zone: the four [`ZONE_VARIABLES`].
    zone_vars: Vec<[i32; 4]>,
    /// Per zone: heating and cooling set-point actuators.
    actuators: Vec<[i32; 2]>,
    site_vars: [i32; 2],
    meters: [i32; 4],
}

/// A run's side of the callbacks: binds the model at the first step of the run period, then at
/// each step reads the zones and the site, asks the handler, writes the set-point actuators,
/// and reads the meters at the step's end.
pub(super) struct Context<H> {
    spec: RunSpec,
    pub(super) handler: H,
    /// The model's handles, once bound.
    pub(super) bound: Option<Bound>,
    /// What each zone's actuators currently hold.
    applied: Vec<Option<ZoneSetpoints>>,
    /// Control steps taken so far.
    pub(super) step: u64,
    pub(super) steps_per_hour: u32,
    last_energy: StepEnergy,
    /// Electricity over every step so far.
    pub(super) total: StepEnergy,
    pub(super) stopped_early: bool,
    /// The first error, which stopped the run.
    pub(super) error: Option<EnergyPlusError>,
}

impl<H: StepHandler> Context<H> {
    pub(super) fn new(spec: RunSpec, handler: H) -> Self {
        Context {
            spec,
            handler,
            bound: None,
            applied: Vec::new(),
            step: 0,
            steps_per_hour: 0,
            last_energy: StepEnergy::default(),
            total: StepEnergy::default(),
            stopped_early: false,
            error: None,
        }
    }

    fn in_run_period(&self, state: &State) -> bool {
        state.data_ready() && state.kind_of_sim() == WEATHER_RUN_PERIOD && !state.warming_up()
    }

    fn fail(&mut self, state: &State, error: EnergyPlusError) {
        if self.error.is_none() {
            self.error = Some(error);
        }
        state.stop();
    }

    fn bind(&self, state: &State) -> Result<Bound, EnergyPlusError> {
        let uncontrollable = |reason: String| EnergyPlusError::Uncontrollable {
            model: self.spec.model.clone(),
            reason,
        };
        let in_model = state.object_names("Zone");
        let actuators_of = |zone: &str| {
            [HEATING_SETPOINT, COOLING_SETPOINT]
                .map(|control| state.actuator_handle(ZONE_CONTROL, control, zone))
        };
        // Each zone's handles are asked for once: EnergyPlus warns in its err file about an
        // actuator handle requested twice.
        let names: Vec<(String, [i32; 2])> = match &self.spec.zones {
            Some(wanted) => {
                let mut named = Vec::new();
                for zone in wanted {
                    if !in_model.iter().any(|z| z.eq_ignore_ascii_case(zone)) {
                        return Err(uncontrollable(format!(
                            "it has no zone named {zone:?}; its zones are: {}",
                            in_model.join(", ")
                        )));
                    }
                    let actuators = actuators_of(zone);
                    if actuators.contains(&-1) {
                        return Err(uncontrollable(format!(
                            "zone {zone:?} has no dual set-point thermostat (no '{ZONE_CONTROL}' \
                             actuators '{HEATING_SETPOINT}' and '{COOLING_SETPOINT}'); add a \
                             ZoneControl:Thermostat with ThermostatSetpoint:DualSetpoint"
                        )));
                    }
                    named.push((zone.clone(), actuators));
                }
                named
            }
            None => {
                let controllable: Vec<(String, [i32; 2])> = in_model
                    .iter()
                    .map(|z| (z.clone(), actuators_of(z)))
                    .filter(|(_, actuators)| !actuators.contains(&-1))
                    .collect();
                if controllable.is_empty() {
                    let offered: Vec<String> = state
                        .api_data()
                        .into_iter()
                        .filter(|p| p.what == "Actuator" && p.name == ZONE_CONTROL)
                        .map(|p| format!("{} / {}", p.key, p.kind))
                        .collect();
                    return Err(uncontrollable(format!(
                        "none of its {} zones ({}) has a dual set-point thermostat: EnergyPlus \
                         offers no '{ZONE_CONTROL}' actuators with both '{HEATING_SETPOINT}' and \
                         '{COOLING_SETPOINT}'{}; add ZoneControl:Thermostat with \
                         ThermostatSetpoint:DualSetpoint to the zones to control",
                        in_model.len(),
                        in_model.join(", "),
                        if offered.is_empty() {
                            String::new()
                        } else {
                            format!(" (it offers: {})", offered.join(", "))
                        }
                    )));
                }
                controllable
            }
        };
        let mut bound = Bound {
            zones: Vec::new(),
            zone_vars: Vec::new(),
            actuators: Vec::new(),
            site_vars: SITE_VARIABLES.map(|v| state.variable_handle(v, "Environment")),
            meters: METERS.map(|m| state.meter_handle(m)),
        };
        if let Some(i) = bound.site_vars.iter().position(|&h| h < 0) {
            return Err(uncontrollable(format!(
                "output variable {:?} is unavailable",
                SITE_VARIABLES[i]
            )));
        }
        if let Some(i) = bound.meters.iter().position(|&h| h < 0) {
            return Err(uncontrollable(format!(
                "meter {:?} is unavailable (the model needs electric HVAC equipment; note that \
                 EnergyPlus 25.2 cannot hand out whichever meter it created first)",
                METERS[i]
            )));
        }
        for (name, actuators) in names {
            let vars = ZONE_VARIABLES.map(|v| state.variable_handle(v, &name));
            if let Some(i) = vars.iter().position(|&h| h < 0) {
                let offered: Vec<String> = state
                    .api_data()
                    .into_iter()
                    .filter(|p| p.what == "OutputVariable" && p.key.eq_ignore_ascii_case(&name))
                    .map(|p| p.name)
                    .collect();
                return Err(uncontrollable(format!(
                    "output variable {:?} of zone {name:?} is unavailable (it offers: {})",
                    ZONE_VARIABLES[i],
                    offered.join(", ")
                )));
            }
            let area = state.internal_variable_handle("Zone Floor Area", &name);
            let volume = state.internal_variable_handle("Zone Air Volume", &name);
            bound.zones.push(ZoneInfo {
                floor_area_m2: if area >= 0 {
                    state.internal_variable(area)
                } else {
                    f64::NAN
                },
                volume_m3: if volume >= 0 {
                    state.internal_variable(volume)
                } else {
                    f64::NAN
                },
                name: name.clone(),
            });
            bound.zone_vars.push(vars);
            bound.actuators.push(actuators);
        }
        Ok(bound)
    }

    fn observe(&mut self, state: &State) -> Option<Observation> {
        let bound = self.bound.as_ref()?;
        let clock = state.clock();
        let step_hours = 1.0 / f64::from(clock.steps_per_hour.max(1));
        let time = SimTime {
            month: clock.month,
            day: clock.day,
            day_of_week: clock.day_of_week,
            holiday: clock.holiday != 0,
            day_of_year: clock.day_of_year,
            hour_of_day: f64::from(clock.hour)
                + f64::from(clock.step_in_hour.saturating_sub(1)) * step_hours,
            step_hours,
        };
        let [t, rh] = bound.site_vars.map(|h| state.variable(h));
        let zones = bound
            .zone_vars
            .iter()
            .map(|&[t, rh, heat, cool]| ZoneReading {
                temperature_c: state.variable(t),
                rh_pct: state.variable(rh),
                heating_setpoint_c: state.variable(heat),
                cooling_setpoint_c: state.variable(cool),
            })
            .collect();
        Some(Observation {
            step: self.step,
            time,
            site: Site {
                outdoor_drybulb_c: t,
                outdoor_rh_pct: rh,
            },
            zones,
            last_step_energy: std::mem::take(&mut self.last_energy),
        })
    }

    fn apply(&mut self, state: &State, actuation: &Actuation) -> Result<(), EnergyPlusError> {
        let Some(bound) = self.bound.as_ref() else {
            return Ok(());
        };
        validate(self.step, actuation, bound.actuators.len())?;
        for ((command, handles), applied) in actuation
            .iter()
            .zip(&bound.actuators)
            .zip(self.applied.iter_mut())
        {
            if command == applied {
                continue;
            }
            match command {
                Some(sp) => {
                    state.set_actuator(handles[0], sp.heating_c);
                    state.set_actuator(handles[1], sp.cooling_c);
                }
                None => handles.iter().for_each(|&h| state.reset_actuator(h)),
            }
            *applied = *command;
        }
        Ok(())
    }
}

impl<H: StepHandler> Callbacks for Context<H> {
    fn begin(&mut self, state: &State) {
        if self.error.is_some() || self.stopped_early || !self.in_run_period(state) {
            return;
        }
        if self.bound.is_none() {
            match self.bind(state) {
                Ok(bound) => {
                    self.applied = vec![None; bound.zones.len()];
                    self.steps_per_hour = state.clock().steps_per_hour;
                    self.handler.start(&bound.zones);
                    self.bound = Some(bound);
                }
                Err(e) => return self.fail(state, e),
            }
        }
        let Some(obs) = self.observe(state) else {
            return;
        };
        match self.handler.decide(&obs) {
            Decision::Act(actuation) => {
                if let Err(e) = self.apply(state, &actuation) {
                    return self.fail(state, e);
                }
            }
            Decision::Hold => {}
            Decision::Stop => {
                self.stopped_early = true;
                state.stop();
            }
        }
        self.step += 1;
    }

    fn end(&mut self, state: &State) {
        let Some(bound) = self.bound.as_ref() else {
            return;
        };
        if !self.in_run_period(state) {
            return;
        }
        let [hvac_j, heating_j, cooling_j, fans_j] = bound.meters.map(|h| state.meter(h));
        self.last_energy = StepEnergy {
            hvac_j,
            heating_j,
            cooling_j,
            fans_j,
        };
        self.total += self.last_energy;
    }

    fn panicked(&mut self, state: &State, message: String) {
        let step = self.step;
        self.fail(state, EnergyPlusError::ControllerPanic { step, message });
    }
}
