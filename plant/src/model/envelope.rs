//! Constructions: named presets or explicit material layers, and their IDF objects.

use serde::{Deserialize, Serialize};

use super::check::{fraction, positive};
use super::text::{Idf, num};

/// One material layer. Give `resistance` alone for a no-mass air gap, otherwise
/// `thickness`, `conductivity`, `density` and `specific_heat`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Layer {
    /// Material name; layers with the same name must be identical.
    pub name: String,
    /// Thickness, m.
    pub thickness: Option<f64>,
    /// Thermal conductivity, W/(m·K).
    pub conductivity: Option<f64>,
    /// Density, kg/m³.
    pub density: Option<f64>,
    /// Specific heat, J/(kg·K).
    pub specific_heat: Option<f64>,
    /// Thermal resistance of an air gap, m²·K/W.
    pub resistance: Option<f64>,
    /// EnergyPlus roughness key (default `MediumRough`).
    pub roughness: Option<String>,
    /// Thermal absorptance (default 0.9).
    pub thermal_absorptance: Option<f64>,
    /// Solar absorptance (default 0.7).
    pub solar_absorptance: Option<f64>,
    /// Visible absorptance (default 0.7).
    pub visible_absorptance: Option<f64>,
}

/// An opaque construction: a `preset` name or `layers` listed outside to inside.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstructionSpec {
    /// One of [`OPAQUE_PRESETS`].
    pub preset: Option<String>,
    /// Explicit layers, outside first.
    pub layers: Option<Vec<Layer>>,
}

/// A single glazing layer described by its spectral-average properties.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Glazing {
    /// Thickness, m.
    pub thickness: f64,
    /// Solar transmittance at normal incidence.
    pub solar_transmittance: f64,
    /// Front (outside) solar reflectance.
    pub front_solar_reflectance: f64,
    /// Back (inside) solar reflectance.
    pub back_solar_reflectance: f64,
    /// Visible transmittance.
    pub visible_transmittance: f64,
    /// Front visible reflectance.
    pub front_visible_reflectance: f64,
    /// Back visible reflectance.
    pub back_visible_reflectance: f64,
    /// Conductivity, W/(m·K) (default 0.9).
    #[serde(default = "glass_conductivity")]
    pub conductivity: f64,
    /// Infrared hemispherical emissivity of both faces (default 0.84).
    #[serde(default = "glass_emissivity")]
    pub emissivity: f64,
}

fn glass_conductivity() -> f64 {
    0.9
}
fn glass_emissivity() -> f64 {
    0.84
}

/// The window construction: a `preset` name or one `glazing` layer.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindowSpec {
    /// One of [`WINDOW_PRESETS`].
    pub preset: Option<String>,
    /// An explicit single glazing.
    pub glazing: Option<Glazing>,
}

/// The plan's constructions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Envelope {
    /// Exterior walls.
    pub exterior_wall: ConstructionSpec,
    /// Ceilings (adiabatic: the floor above is conditioned).
    pub ceiling: ConstructionSpec,
    /// Floors (adiabatic: the floor below is conditioned).
    pub floor: ConstructionSpec,
    /// Solid interzone walls of the closed variant.
    pub partition: ConstructionSpec,
    /// Windows.
    pub window: WindowSpec,
}

fn preset(name: &str) -> ConstructionSpec {
    ConstructionSpec {
        preset: Some(name.into()),
        layers: None,
    }
}

impl Default for Envelope {
    fn default() -> Self {
        Self {
            exterior_wall: preset("mass-wall-189.1-2009-cz3"),
            ceiling: preset("iead-roof-189.1-2009-cz3"),
            floor: preset("concrete-floor"),
            partition: preset("gypsum-air-gypsum"),
            window: WindowSpec {
                preset: Some("reflective-single".into()),
                glazing: None,
            },
        }
    }
}

/// Names accepted for opaque `preset`s.
pub const OPAQUE_PRESETS: [&str; 4] = [
    "mass-wall-189.1-2009-cz3",
    "iead-roof-189.1-2009-cz3",
    "concrete-floor",
    "gypsum-air-gypsum",
];
/// Names accepted for the window `preset`.
pub const WINDOW_PRESETS: [&str; 1] = ["reflective-single"];

#[allow(clippy::too_many_arguments)]
fn mat(
    name: &str,
    rough: &str,
    t: f64,
    k: f64,
    rho: f64,
    cp: f64,
    a_sol: f64,
    a_vis: f64,
) -> Layer {
    Layer {
        name: name.into(),
        thickness: Some(t),
        conductivity: Some(k),
        density: Some(rho),
        specific_heat: Some(cp),
        resistance: None,
        roughness: Some(rough.into()),
        thermal_absorptance: Some(0.9),
        solar_absorptance: Some(a_sol),
        visible_absorptance: Some(a_vis),
    }
}

fn gypsum() -> Layer {
    mat(
        "1/2IN Gypsum",
        "Smooth",
        0.0127,
        0.16,
        784.9,
        830.0,
        0.92,
        0.92,
    )
}

/// Preset layers, outside first. Insulation thicknesses meet the ASHRAE 189.1-2009 climate
/// zone 3 U-factors with ASHRAE film resistances: mass wall U-0.104 (0.591 W/m²K), roof with
/// insulation entirely above deck U-0.039 (0.221 W/m²K).
fn preset_layers(name: &str) -> Option<Vec<Layer>> {
    let insulation = |n: &str, t: f64| mat(n, "MediumRough", t, 0.049, 265.0, 836.8, 0.7, 0.7);
    Some(match name {
        "mass-wall-189.1-2009-cz3" => vec![
            mat(
                "1IN Stucco",
                "Smooth",
                0.0253,
                0.6918,
                1858.0,
                837.0,
                0.92,
                0.92,
            ),
            mat(
                "8IN Concrete HW",
                "MediumRough",
                0.2033,
                1.7296,
                2243.0,
                837.0,
                0.65,
                0.65,
            ),
            insulation("Mass Wall Insulation", 0.0642),
            gypsum(),
        ],
        "iead-roof-189.1-2009-cz3" => vec![
            mat(
                "Roof Membrane",
                "VeryRough",
                0.0095,
                0.16,
                1121.29,
                1460.0,
                0.7,
                0.7,
            ),
            insulation("Roof Insulation", 0.2116),
            mat(
                "Metal Decking",
                "MediumSmooth",
                0.0015,
                45.006,
                7680.0,
                418.4,
                0.7,
                0.3,
            ),
        ],
        "concrete-floor" => {
            vec![mat(
                "4IN Normalweight Concrete",
                "MediumRough",
                0.1016,
                2.31,
                2322.0,
                832.0,
                0.7,
                0.7,
            )]
        }
        "gypsum-air-gypsum" => {
            let gap = Layer {
                name: "Wall Air Space".into(),
                thickness: None,
                conductivity: None,
                density: None,
                specific_heat: None,
                resistance: Some(0.15),
                roughness: None,
                thermal_absorptance: None,
                solar_absorptance: None,
                visible_absorptance: None,
            };
            vec![gypsum(), gap, gypsum()]
        }
        _ => return None,
    })
}

fn preset_glazing(name: &str) -> Option<Glazing> {
    // Reflective single pane: solar T 0.23 and front R 0.72 from the case building; the
    // visible values and the back side are taken equal to the solar front values.
    (name == "reflective-single").then_some(Glazing {
        thickness: 0.006,
        solar_transmittance: 0.23,
        front_solar_reflectance: 0.72,
        back_solar_reflectance: 0.72,
        visible_transmittance: 0.23,
        front_visible_reflectance: 0.72,
        back_visible_reflectance: 0.72,
        conductivity: 0.9,
        emissivity: 0.84,
    })
}

const ROUGHNESS: [&str; 6] = [
    "VeryRough",
    "Rough",
    "MediumRough",
    "MediumSmooth",
    "Smooth",
    "VerySmooth",
];

impl ConstructionSpec {
    /// The layers, outside first. Errors are (field, message).
    fn resolve(&self, field: &str) -> Result<Vec<Layer>, (String, String)> {
        match (&self.preset, &self.layers) {
            (Some(p), None) => preset_layers(p).ok_or_else(|| {
                (
                    format!("{field}.preset"),
                    format!(
                        "({p:?}) is unknown; use one of {}",
                        OPAQUE_PRESETS.join(", ")
                    ),
                )
            }),
            (None, Some(layers)) => {
                if layers.is_empty() || layers.len() > 10 {
                    return Err((format!("{field}.layers"), "must list 1 to 10 layers".into()));
                }
                for (i, l) in layers.iter().enumerate() {
                    check_layer(l).map_err(|(k, m)| (format!("{field}.layers[{i}].{k}"), m))?;
                }
                Ok(layers.clone())
            }
            (Some(_), Some(_)) => Err((
                field.into(),
                "gives both preset and layers; keep one".into(),
            )),
            (None, None) => Err((field.into(), "needs a preset or layers".into())),
        }
    }
}

fn check_layer(l: &Layer) -> Result<(), (String, String)> {
    if l.name.trim().is_empty() || l.name.contains([',', ';', '!']) || !l.name.is_ascii() {
        return Err((
            "name".into(),
            format!("({:?}) must be plain ASCII without , ; or !", l.name),
        ));
    }
    let mass = [l.thickness, l.conductivity, l.density, l.specific_heat];
    match (
        l.resistance,
        mass.iter().all(Option::is_some),
        mass.iter().any(Option::is_some),
    ) {
        (Some(r), _, false) => positive(r, "resistance")?,
        (None, true, _) => {
            for (k, v) in ["thickness", "conductivity", "density", "specific_heat"]
                .iter()
                .zip(mass)
            {
                positive(v.unwrap_or(0.0), k)?;
            }
        }
        _ => {
            return Err((
                "resistance".into(),
                "give either resistance alone (air gap) or thickness, conductivity, density and specific_heat".into(),
            ));
        }
    }
    if let Some(r) = &l.roughness
        && !ROUGHNESS.contains(&r.as_str())
    {
        return Err((
            "roughness".into(),
            format!("({r:?}) must be one of {}", ROUGHNESS.join(", ")),
        ));
    }
    for (k, v) in [
        ("thermal_absorptance", l.thermal_absorptance),
        ("solar_absorptance", l.solar_absorptance),
        ("visible_absorptance", l.visible_absorptance),
    ] {
        if let Some(v) = v
            && !(v.is_finite() && v > 0.0 && v <= 1.0)
        {
            return Err((k.into(), format!("({v}) must be in (0, 1]")));
        }
    }
    Ok(())
}

impl WindowSpec {
    fn resolve(&self, field: &str) -> Result<Glazing, (String, String)> {
        let g = match (&self.preset, &self.glazing) {
            (Some(p), None) => preset_glazing(p).ok_or_else(|| {
                (
                    format!("{field}.preset"),
                    format!(
                        "({p:?}) is unknown; use one of {}",
                        WINDOW_PRESETS.join(", ")
                    ),
                )
            })?,
            (None, Some(g)) => g.clone(),
            (Some(_), Some(_)) => {
                return Err((
                    field.into(),
                    "gives both preset and glazing; keep one".into(),
                ));
            }
            (None, None) => return Err((field.into(), "needs a preset or glazing".into())),
        };
        let f = |k: &str| format!("{field}.glazing.{k}");
        positive(g.thickness, &f("thickness"))?;
        positive(g.conductivity, &f("conductivity"))?;
        fraction(g.emissivity, &f("emissivity"))?;
        for (k, t, r) in [
            (
                "front_solar_reflectance",
                g.solar_transmittance,
                g.front_solar_reflectance,
            ),
            (
                "back_solar_reflectance",
                g.solar_transmittance,
                g.back_solar_reflectance,
            ),
            (
                "front_visible_reflectance",
                g.visible_transmittance,
                g.front_visible_reflectance,
            ),
            (
                "back_visible_reflectance",
                g.visible_transmittance,
                g.back_visible_reflectance,
            ),
        ] {
            fraction(
                t,
                &f(if k.contains("solar") {
                    "solar_transmittance"
                } else {
                    "visible_transmittance"
                }),
            )?;
            fraction(r, &f(k))?;
            if t + r > 1.0 {
                return Err((
                    f(k),
                    format!("({r}) plus the transmittance ({t}) exceeds 1"),
                ));
            }
        }
        Ok(g)
    }
}

/// Construction names used by the surfaces.
pub(crate) const EXTERIOR_WALL: &str = "Exterior Wall";
pub(crate) const CEILING: &str = "Interior Ceiling";
pub(crate) const FLOOR: &str = "Interior Floor";
pub(crate) const PARTITION: &str = "Interior Partition";
pub(crate) const PARTITION_REVERSED: &str = "Interior Partition Reversed";
pub(crate) const WINDOW: &str = "Exterior Window";
pub(crate) const AIR_BOUNDARY: &str = "Air Boundary";

impl Envelope {
    fn opaque(&self) -> [(&'static str, &ConstructionSpec, &'static str); 4] {
        [
            (EXTERIOR_WALL, &self.exterior_wall, "envelope.exterior_wall"),
            (CEILING, &self.ceiling, "envelope.ceiling"),
            (FLOOR, &self.floor, "envelope.floor"),
            (PARTITION, &self.partition, "envelope.partition"),
        ]
    }

    /// Errors are (field, message).
    pub(crate) fn validate(&self) -> Result<(), (String, String)> {
        let mut seen: Vec<(Layer, String)> = Vec::new();
        for (_, spec, field) in self.opaque() {
            for l in spec.resolve(field)? {
                match seen.iter().find(|(s, _)| s.name == l.name) {
                    Some((s, other)) if *s != l => {
                        return Err((
                            field.into(),
                            format!(
                                "reuses material name {:?} from {other} with other properties; rename one",
                                l.name
                            ),
                        ));
                    }
                    Some(_) => {}
                    None => seen.push((l, field.to_string())),
                }
            }
        }
        self.window.resolve("envelope.window")?;
        Ok(())
    }

    /// Writes materials and constructions; the partition only if some wall is solid, the air
    /// boundary only if some wall is air (EnergyPlus warns about unused constructions).
    /// The plan was validated, so presets resolve.
    pub(crate) fn write(&self, idf: &mut Idf, air_boundary_ach: Option<f64>, partitions: bool) {
        let mut written: Vec<String> = Vec::new();
        for (construction, spec, field) in self.opaque() {
            if construction == PARTITION && !partitions {
                continue;
            }
            let Ok(layers) = spec.resolve(field) else {
                continue;
            };
            for l in &layers {
                if !written.contains(&l.name) {
                    write_material(idf, l);
                    written.push(l.name.clone());
                }
            }
            let names: Vec<String> = layers.iter().map(|l| l.name.clone()).collect();
            construction_object(idf, construction, &names);
            if construction == PARTITION {
                // The far side of an interzone pair sees the layers in reverse order.
                let reversed: Vec<String> = names.iter().rev().cloned().collect();
                construction_object(idf, PARTITION_REVERSED, &reversed);
            }
        }
        if let Ok(g) = self.window.resolve("envelope.window") {
            write_glazing(idf, &g);
            construction_object(idf, WINDOW, &["Window Glazing".to_string()]);
        }
        if let Some(ach) = air_boundary_ach {
            idf.object(
                "Construction:AirBoundary",
                &[
                    (AIR_BOUNDARY, "Name"),
                    ("SimpleMixing", "Air Exchange Method"),
                    (&num(ach), "Simple Mixing Air Changes per Hour {1/hr}"),
                    ("", "Simple Mixing Schedule Name"),
                ],
            );
        }
    }
}

fn construction_object(idf: &mut Idf, name: &str, layers: &[String]) {
    let mut fields = vec![name.to_string()];
    fields.extend(layers.iter().cloned());
    idf.list("Construction", &fields);
}

fn write_material(idf: &mut Idf, l: &Layer) {
    if let Some(r) = l.resistance {
        idf.object(
            "Material:AirGap",
            &[(&l.name, "Name"), (&num(r), "Thermal Resistance {m2-K/W}")],
        );
        return;
    }
    let v = |x: Option<f64>, d: f64| num(x.unwrap_or(d));
    idf.object(
        "Material",
        &[
            (&l.name, "Name"),
            (l.roughness.as_deref().unwrap_or("MediumRough"), "Roughness"),
            (&v(l.thickness, 0.0), "Thickness {m}"),
            (&v(l.conductivity, 0.0), "Conductivity {W/m-K}"),
            (&v(l.density, 0.0), "Density {kg/m3}"),
            (&v(l.specific_heat, 0.0), "Specific Heat {J/kg-K}"),
            (&v(l.thermal_absorptance, 0.9), "Thermal Absorptance"),
            (&v(l.solar_absorptance, 0.7), "Solar Absorptance"),
            (&v(l.visible_absorptance, 0.7), "Visible Absorptance"),
        ],
    );
}

fn write_glazing(idf: &mut Idf, g: &Glazing) {
    idf.object(
        "WindowMaterial:Glazing",
        &[
            ("Window Glazing", "Name"),
            ("SpectralAverage", "Optical Data Type"),
            ("", "Window Glass Spectral Data Set Name"),
            (&num(g.thickness), "Thickness {m}"),
            (
                &num(g.solar_transmittance),
                "Solar Transmittance at Normal Incidence",
            ),
            (
                &num(g.front_solar_reflectance),
                "Front Side Solar Reflectance at Normal Incidence",
            ),
            (
                &num(g.back_solar_reflectance),
                "Back Side Solar Reflectance at Normal Incidence",
            ),
            (
                &num(g.visible_transmittance),
                "Visible Transmittance at Normal Incidence",
            ),
            (
                &num(g.front_visible_reflectance),
                "Front Side Visible Reflectance at Normal Incidence",
            ),
            (
                &num(g.back_visible_reflectance),
                "Back Side Visible Reflectance at Normal Incidence",
            ),
            ("0", "Infrared Transmittance at Normal Incidence"),
            (
                &num(g.emissivity),
                "Front Side Infrared Hemispherical Emissivity",
            ),
            (
                &num(g.emissivity),
                "Back Side Infrared Hemispherical Emissivity",
            ),
            (&num(g.conductivity), "Conductivity {W/m-K}"),
        ],
    );
}
