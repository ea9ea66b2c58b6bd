//! What every learner's checkpoint shares: a folder of safetensors files (weights, Adam's
//! moments, the replay) and one JSON file of metadata (the configuration, the counters, the
//! RNG positions) written last, with a format version a reader checks first.
//!
//! **Checkpoints keep the replay buffer.** A training of several epochs is one launch per
//! epoch, each resumed from the last one's checkpoint: with the buffer, epoch k + 1 samples
//! the memory epoch k ended with and learns from its first step, as one long run would;
//! without it, every epoch forgets what it saw, fills the buffer again and waits for
//! `learning_starts` transitions before its first gradient step. A checkpoint without a
//! replay file (an older one) still loads, with an empty buffer. The DQN's follow this;
//! MADDPG's do not yet ([`crate::maddpg::checkpoint`] says why).

use std::collections::HashMap;
use std::path::Path;

use candle_core::{Device, Tensor, Var};
use serde::Serialize;
use serde::de::DeserializeOwned;

use super::replay::{Ring, Rows};
use super::{LearnError, Result};

/// Turns an I/O error on `path` into a [`LearnError::Io`].
pub(crate) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> LearnError + '_ {
    move |source| LearnError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A checkpoint's JSON metadata.
pub(crate) trait Meta: Serialize + DeserializeOwned {
    /// Its file's name in the checkpoint folder.
    const FILE: &'static str;
    /// The layout version this build writes and reads.
    const VERSION: u32;
    /// The version its writer wrote.
    fn format_version(&self) -> u32;
}

/// Reads the metadata of the checkpoint in folder `dir`, refusing another layout version.
pub(crate) fn read_meta<M: Meta>(dir: &Path) -> Result<M> {
    let path = dir.join(M::FILE);
    let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
    let meta: M = serde_json::from_str(&text)?;
    if meta.format_version() != M::VERSION {
        return Err(LearnError::Config(format!(
            "checkpoint format {} (this build reads {})",
            meta.format_version(),
            M::VERSION
        )));
    }
    Ok(meta)
}

/// Writes `meta` into folder `dir`: the last file of a checkpoint, so a folder with it is a
/// whole checkpoint.
pub(crate) fn write_meta<M: Meta>(dir: &Path, meta: &M) -> Result<()> {
    let path = dir.join(M::FILE);
    let json = serde_json::to_string_pretty(meta)?;
    std::fs::write(&path, json).map_err(io_err(&path))?;
    Ok(())
}

/// Creates the checkpoint folder `dir` if it is missing.
pub(crate) fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))
}

/// An RNG position as the metadata writes it (a u128 as text, which JSON numbers cannot hold).
pub(crate) fn rng_position(text: &str) -> Result<u128> {
    text.parse::<u128>()
        .map_err(|_| LearnError::Config(format!("bad RNG position {text:?}")))
}

/// Saves variables under their names into the safetensors file `path`.
pub(crate) fn save_named(vars: &[(String, Var)], path: &Path) -> Result<()> {
    let tensors: HashMap<String, Tensor> = vars
        .iter()
        .map(|(name, var)| (name.clone(), var.as_tensor().clone()))
        .collect();
    candle_core::safetensors::save(&tensors, path)?;
    Ok(())
}

/// Loads the safetensors file `file` of folder `dir` into variables by name: it must hold
/// exactly these names, each of the variable's shape.
pub(crate) fn load_named(dir: &Path, file: &str, vars: &[(String, Var)]) -> Result<()> {
    let tensors = candle_core::safetensors::load(dir.join(file), &Device::Cpu)?;
    if tensors.len() != vars.len() {
        return Err(LearnError::Config(format!(
            "{file} has {} tensors, the configuration {}",
            tensors.len(),
            vars.len()
        )));
    }
    for (name, var) in vars {
        let tensor = tensors
            .get(name)
            .ok_or_else(|| LearnError::Config(format!("{file} has no {name}")))?;
        var.set(tensor)?; // fails on a shape that does not match
    }
    Ok(())
}

/// The rows a replay file holds, oldest first: each field's values, and `flags` (terminal +
/// 2·truncated).
pub(crate) struct ReplayRows {
    /// Rows held.
    pub(crate) rows: usize,
    /// The ring's flags, oldest first.
    pub(crate) flags: Vec<u8>,
}

impl ReplayRows {
    /// The rows of `ring`.
    pub(crate) fn of(ring: &Ring) -> Self {
        let flags = ring
            .oldest_first()
            .map(|i| {
                let (terminal, truncated) = ring.flags(i);
                u8::from(terminal) + 2 * u8::from(truncated)
            })
            .collect::<Vec<_>>();
        ReplayRows {
            rows: flags.len(),
            flags,
        }
    }

    /// One field's rows, oldest first, flat.
    pub(crate) fn field<T: Copy + Default>(ring: &Ring, rows: &Rows<T>) -> Vec<T> {
        let slots: Vec<usize> = ring.oldest_first().collect();
        rows.gather(&slots)
    }

    /// (terminal, truncated) of a stored flag.
    pub(crate) fn unpack(flag: u8) -> (bool, bool) {
        (flag & 1 != 0, flag & 2 != 0)
    }
}

/// Saves the replay file `path`: the named tensors and the flags.
pub(crate) fn save_replay(
    path: &Path,
    rows: ReplayRows,
    fields: Vec<(&str, Tensor)>,
) -> Result<()> {
    let flags = Tensor::from_vec(rows.flags, rows.rows, &Device::Cpu)?;
    let tensors: HashMap<String, Tensor> = fields
        .into_iter()
        .chain([("flags", flags)])
        .map(|(k, v)| (k.to_string(), v))
        .collect();
    candle_core::safetensors::save(&tensors, path)?;
    Ok(())
}

/// The tensors of the replay file `path`, each by name (`file` names it in errors).
pub(crate) struct ReplayFile {
    file: &'static str,
    tensors: HashMap<String, Tensor>,
}

impl ReplayFile {
    /// Reads `path`.
    pub(crate) fn load(path: &Path, file: &'static str) -> Result<Self> {
        Ok(ReplayFile {
            file,
            tensors: candle_core::safetensors::load(path, &Device::Cpu)?,
        })
    }

    /// The tensor `name`.
    pub(crate) fn get(&self, name: &str) -> Result<&Tensor> {
        self.tensors
            .get(name)
            .ok_or_else(|| LearnError::Config(format!("{} has no {name}", self.file)))
    }

    /// The flags, and a check that every field has as many rows.
    pub(crate) fn flags(&self, field_rows: &[usize]) -> Result<Vec<u8>> {
        let flags = self.get("flags")?.to_vec1::<u8>()?;
        if field_rows.iter().any(|&n| n != flags.len()) {
            return Err(LearnError::Config(format!(
                "{}: its tensors have different lengths",
                self.file
            )));
        }
        Ok(flags)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Toy {
        format_version: u32,
        note: String,
    }

    impl Meta for Toy {
        const FILE: &'static str = "toy.json";
        const VERSION: u32 = 3;
        fn format_version(&self) -> u32 {
            self.format_version
        }
    }

    #[test]
    fn metadata_round_trips_and_another_version_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        assert!(matches!(
            read_meta::<Toy>(dir.path()),
            Err(LearnError::Io { .. })
        ));
        let toy = Toy {
            format_version: 3,
            note: "n".into(),
        };
        write_meta(dir.path(), &toy).unwrap();
        assert_eq!(read_meta::<Toy>(dir.path()).unwrap(), toy);
        let old = Toy {
            format_version: 2,
            ..toy
        };
        write_meta(dir.path(), &old).unwrap();
        let err = read_meta::<Toy>(dir.path()).unwrap_err().to_string();
        assert!(err.contains("format 2 (this build reads 3)"), "{err}");
        assert_eq!(
            rng_position("340282366920938463463374607431768211455").unwrap(),
            u128::MAX
        );
        assert!(rng_position("-1").is_err());
    }

    #[test]
    fn named_tensors_load_only_into_the_same_names_and_shapes() {
        let dir = tempfile::tempdir().unwrap();
        let var = |v: &[f32]| Var::from_tensor(&Tensor::new(v, &Device::Cpu).unwrap()).unwrap();
        let saved = vec![
            ("a".to_string(), var(&[1.0, 2.0])),
            ("b".into(), var(&[3.0])),
        ];
        save_named(&saved, &dir.path().join("t.safetensors")).unwrap();
        let into = vec![
            ("a".to_string(), var(&[0.0, 0.0])),
            ("b".into(), var(&[0.0])),
        ];
        load_named(dir.path(), "t.safetensors", &into).unwrap();
        assert_eq!(
            into[0].1.as_tensor().to_vec1::<f32>().unwrap(),
            vec![1.0, 2.0]
        );
        let renamed = vec![
            ("a".to_string(), var(&[0.0, 0.0])),
            ("c".into(), var(&[0.0])),
        ];
        assert!(load_named(dir.path(), "t.safetensors", &renamed).is_err());
        let fewer = vec![("a".to_string(), var(&[0.0, 0.0]))];
        assert!(load_named(dir.path(), "t.safetensors", &fewer).is_err());
        let reshaped = vec![("a".to_string(), var(&[0.0])), ("b".into(), var(&[0.0]))];
        assert!(load_named(dir.path(), "t.safetensors", &reshaped).is_err());
    }
}
