//! Weather: the seven embedded TMY locations by short name, or a user's EPW with its DDY.

use std::io::Read;
use std::path::{Path, PathBuf};

use flate2::read::GzDecoder;

/// Weather that cannot be found or read.
#[derive(Debug, thiserror::Error)]
pub enum WeatherError {
    /// Neither a known short name nor an existing `.epw` file.
    #[error("weather {given:?} is neither a known location ({known}) nor an existing .epw file")]
    Unknown {
        /// What the user gave.
        given: String,
        /// Comma-separated short names.
        known: String,
    },
    /// The EPW exists but its design-day file does not.
    #[error("weather file {epw} has no design-day file next to it: put the matching {ddy} there")]
    MissingDdy {
        /// The EPW path.
        epw: String,
        /// The expected DDY path.
        ddy: String,
    },
    /// The DDY lacks an object sizing needs.
    #[error("{ddy}: no {what} found; the model needs it for HVAC sizing")]
    MissingDesignDay {
        /// The DDY that was searched.
        ddy: String,
        /// The missing object, e.g. "Site:Location".
        what: String,
    },
    /// Reading, decompressing or writing failed.
    #[error("{path}: {source}")]
    Io {
        /// The file involved.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
}

macro_rules! embedded {
    ($short:literal, $stem:literal) => {
        (
            $short,
            $stem,
            include_bytes!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/data/weather/",
                $stem,
                ".epw.gz"
            ))
            .as_slice(),
            include_bytes!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/data/weather/",
                $stem,
                ".ddy.gz"
            ))
            .as_slice(),
        )
    };
}

/// (short name, file stem, gzipped EPW, gzipped DDY).
type Embedded = (&'static str, &'static str, &'static [u8], &'static [u8]);

const EMBEDDED: [Embedded; 7] = [
    embedded!(
        "greenville",
        "USA_SC_Greenville-Spartanburg.Intl.AP.723120_TMY3"
    ),
    embedded!("phoenix", "USA_AZ_Phoenix-Sky.Harbor.Intl.AP.722780_TMY3"),
    embedded!("los-angeles", "USA_CA_Los.Angeles.722950_TMY2"),
    embedded!("miami", "USA_FL_Miami.Intl.AP.722020_TMY3"),
    embedded!("boston", "USA_MA_Boston-Logan.Intl.AP.725090_TMY3"),
    embedded!(
        "international-falls",
        "USA_MN_International.Falls.Intl.AP.727470_TMY3"
    ),
    embedded!("houston", "USA_TX_Houston-William.P.Hobby.AP.722435_TMY3"),
];

#[derive(Debug, Clone)]
enum Source {
    Embedded {
        stem: &'static str,
        epw_gz: &'static [u8],
        ddy_gz: &'static [u8],
    },
    File {
        epw: PathBuf,
        ddy: PathBuf,
    },
}

/// A resolved weather location.
#[derive(Debug, Clone)]
pub struct Weather {
    name: String,
    source: Source,
}

impl Weather {
    /// The short names of the embedded locations.
    pub fn known_names() -> Vec<&'static str> {
        EMBEDDED.iter().map(|e| e.0).collect()
    }

    /// A short name (`greenville`, `phoenix`, ...) or a path to an `.epw` whose `.ddy` sits
    /// next to it with the same stem.
    pub fn resolve(name_or_path: &str) -> Result<Weather, WeatherError> {
        let key = name_or_path.trim().to_ascii_lowercase();
        if let Some(&(short, stem, epw_gz, ddy_gz)) = EMBEDDED.iter().find(|e| e.0 == key) {
            return Ok(Weather {
                name: short.into(),
                source: Source::Embedded {
                    stem,
                    epw_gz,
                    ddy_gz,
                },
            });
        }
        let epw = PathBuf::from(name_or_path);
        if !epw.is_file() {
            return Err(WeatherError::Unknown {
                given: name_or_path.into(),
                known: Self::known_names().join(", "),
            });
        }
        let ddy = epw.with_extension("ddy");
        if !ddy.is_file() {
            return Err(WeatherError::MissingDdy {
                epw: epw.display().to_string(),
                ddy: ddy.display().to_string(),
            });
        }
        let name = epw
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        Ok(Weather {
            name,
            source: Source::File { epw, ddy },
        })
    }

    /// The short name, or the EPW's file stem for a user's file.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Makes the EPW available as a file in `dir` and returns its path. An embedded file is
    /// decompressed there unless an equally sized copy is present; a user's file is returned
    /// where it is.
    pub fn write_epw(&self, dir: &Path) -> Result<PathBuf, WeatherError> {
        let (stem, gz) = match &self.source {
            Source::File { epw, .. } => return Ok(epw.clone()),
            Source::Embedded { stem, epw_gz, .. } => (*stem, *epw_gz),
        };
        let path = dir.join(format!("{stem}.epw"));
        let io = |source| WeatherError::Io {
            path: path.display().to_string(),
            source,
        };
        if let Ok(meta) = std::fs::metadata(&path)
            && Some(meta.len()) == gzip_size(gz)
        {
            return Ok(path);
        }
        let bytes = gunzip(gz).map_err(io)?;
        std::fs::create_dir_all(dir).map_err(io)?;
        // Whole or not at all, so a concurrent run never reads a half-written file.
        crate::files::write_whole(&path, &bytes).map_err(io)?;
        Ok(path)
    }

    /// The DDY text (lossily decoded: some DDYs carry Latin-1 degree signs in comments).
    pub fn ddy_text(&self) -> Result<String, WeatherError> {
        let (_, bytes) = self.ddy_bytes()?;
        Ok(String::from_utf8_lossy(&bytes).into_owned())
    }

    fn ddy_bytes(&self) -> Result<(String, Vec<u8>), WeatherError> {
        match &self.source {
            Source::Embedded { stem, ddy_gz, .. } => {
                let label = format!("{stem}.ddy");
                let bytes = gunzip(ddy_gz).map_err(|source| WeatherError::Io {
                    path: label.clone(),
                    source,
                })?;
                Ok((label, bytes))
            }
            Source::File { ddy, .. } => {
                let label = ddy.display().to_string();
                let bytes = std::fs::read(ddy).map_err(|source| WeatherError::Io {
                    path: label.clone(),
                    source,
                })?;
                Ok((label, bytes))
            }
        }
    }

    /// IDF text with the DDY's `Site:Location`, its annual heating 99.6 % dry-bulb design
    /// day and its annual cooling 0.4 % dry-bulb (=> mean coincident wet-bulb) design day.
    pub fn design_days_idf(&self) -> Result<String, WeatherError> {
        let (label, bytes) = self.ddy_bytes()?;
        let text = String::from_utf8_lossy(&bytes);
        let objects = parse_objects(&text);
        let missing = |what: &str| WeatherError::MissingDesignDay {
            ddy: label.clone(),
            what: what.into(),
        };
        let location = objects
            .iter()
            .find(|o| o[0].eq_ignore_ascii_case("Site:Location"))
            .ok_or_else(|| missing("Site:Location"))?;
        let design_day = |patterns: &[&str]| {
            objects.iter().find(|o| {
                o[0].eq_ignore_ascii_case("SizingPeriod:DesignDay")
                    && o.get(1).is_some_and(|n| {
                        let n = n.to_ascii_lowercase();
                        patterns.iter().any(|p| n.ends_with(p))
                    })
            })
        };
        let heating = design_day(&["htg 99.6% condns db"])
            .ok_or_else(|| missing("heating design day \"... Ann Htg 99.6% Condns DB\""))?;
        let cooling = design_day(&["clg .4% condns db=>mwb", "clg 0.4% condns db=>mwb"])
            .ok_or_else(|| missing("cooling design day \"... Ann Clg .4% Condns DB=>MWB\""))?;
        let mut out = format!("! Location and design days from {label}\n\n");
        for object in [location, heating, cooling] {
            out.push_str(&object[0]);
            out.push_str(",\n  ");
            out.push_str(&object[1..].join(",\n  "));
            out.push_str(";\n\n");
        }
        Ok(out)
    }
}

/// IDF objects as field lists (class first), comments removed.
pub(crate) fn parse_objects(text: &str) -> Vec<Vec<String>> {
    let stripped: String = text
        .lines()
        .map(|l| l.split('!').next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n");
    stripped
        .split(';')
        .map(|obj| {
            obj.split(',')
                .map(|f| f.trim().to_string())
                .collect::<Vec<_>>()
        })
        .filter(|fields| fields.len() > 1 && !fields[0].is_empty())
        .collect()
}

fn gunzip(gz: &[u8]) -> std::io::Result<Vec<u8>> {
    let mut out = Vec::new();
    GzDecoder::new(gz).read_to_end(&mut out)?;
    Ok(out)
}

/// Uncompressed size from the gzip trailer (modulo 4 GiB, ample for weather files).
fn gzip_size(gz: &[u8]) -> Option<u64> {
    let tail: [u8; 4] = gz.get(gz.len().checked_sub(4)?..)?.try_into().ok()?;
    Some(u64::from(u32::from_le_bytes(tail)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn design_days_for_every_location() {
        for name in Weather::known_names() {
            let w = Weather::resolve(name).unwrap();
            let idf = w.design_days_idf().unwrap();
            assert_eq!(idf.matches("Site:Location,").count(), 1, "{name}");
            assert_eq!(idf.matches("SizingPeriod:DesignDay,").count(), 2, "{name}");
            assert!(idf.contains("Htg 99.6% Condns DB,"), "{name}");
            assert!(idf.contains("Clg .4% Condns DB=>MWB,"), "{name}");
            assert!(
                !idf.contains('!') || idf.starts_with("! Location"),
                "{name}: comments leaked"
            );
        }
    }

    #[test]
    fn unknown_name_lists_known_ones() {
        let err = Weather::resolve("atlantis").unwrap_err().to_string();
        for name in Weather::known_names() {
            assert!(err.contains(name), "{err}");
        }
    }

    #[test]
    fn user_epw_needs_its_ddy() {
        let dir = tempfile::tempdir().unwrap();
        let epw = dir.path().join("Somewhere.epw");
        std::fs::write(&epw, "LOCATION,x\n").unwrap();
        let err = Weather::resolve(epw.to_str().unwrap())
            .unwrap_err()
            .to_string();
        assert!(err.contains("Somewhere.ddy"), "{err}");
        std::fs::write(
            dir.path().join("Somewhere.ddy"),
            "Site:Location, X, 1, 2, 3, 4;",
        )
        .unwrap();
        let w = Weather::resolve(epw.to_str().unwrap()).unwrap();
        assert_eq!(w.name(), "Somewhere");
        let err = w.design_days_idf().unwrap_err().to_string();
        assert!(err.contains("heating design day"), "{err}");
    }

    #[test]
    fn write_epw_decompresses_once() {
        let dir = tempfile::tempdir().unwrap();
        let w = Weather::resolve("Houston").unwrap();
        let p = w.write_epw(dir.path()).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with("LOCATION,"));
        let modified = std::fs::metadata(&p).unwrap().modified().unwrap();
        assert_eq!(w.write_epw(dir.path()).unwrap(), p);
        assert_eq!(std::fs::metadata(&p).unwrap().modified().unwrap(), modified);
    }
}
