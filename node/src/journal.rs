//! Append-only files of length-delimited protobuf messages: what a node keeps so that a crash
//! loses nothing (the plant's applied actuations, the recorder's step records). Each message
//! is written and flushed to the kernel before the node acts on it, so a killed process
//! leaves every message it acted on; a message torn by a kill mid-write is cut off when the
//! file is opened again.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Read, Write};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use vavswarm_proto::Message;

/// A journal of messages `M`, open for appending (or off: it keeps nothing).
pub(crate) struct Journal<M> {
    file: Option<(PathBuf, BufWriter<File>)>,
    _message: PhantomData<M>,
}

impl<M: Message + Default> Journal<M> {
    /// The journal at `path` if `on` (see [`Journal::open`]), else one that keeps nothing
    /// (a swarm file with `durable = false`).
    pub(crate) fn open_if(on: bool, path: &Path) -> Result<(Journal<M>, Vec<M>)> {
        if on {
            Journal::open(path)
        } else {
            Ok((
                Journal {
                    file: None,
                    _message: PhantomData,
                },
                Vec::new(),
            ))
        }
    }

    /// Opens (or creates) the journal at `path`; returns it with the messages already in it.
    pub(crate) fn open(path: &Path) -> Result<(Journal<M>, Vec<M>)> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        let mut bytes = Vec::new();
        if path.exists() {
            File::open(path)
                .and_then(|mut f| f.read_to_end(&mut bytes))
                .with_context(|| format!("cannot read the journal {}", path.display()))?;
        }
        let (messages, whole) = read_messages::<M>(&bytes);
        let file = OpenOptions::new()
            .create(true)
            .write(true)
            .truncate(false)
            .open(path)
            .with_context(|| format!("cannot open the journal {}", path.display()))?;
        // A message torn by a kill mid-write is not one: cut it off before appending.
        file.set_len(whole as u64)
            .with_context(|| format!("cannot trim the journal {}", path.display()))?;
        let mut file = BufWriter::new(file);
        std::io::Seek::seek(&mut file, std::io::SeekFrom::End(0))?;
        Ok((
            Journal {
                file: Some((path.to_path_buf(), file)),
                _message: PhantomData,
            },
            messages,
        ))
    }

    /// Appends `message` and hands it to the kernel (it survives the process, not the machine).
    pub(crate) fn append(&mut self, message: &M) -> Result<()> {
        let Some((path, file)) = self.file.as_mut() else {
            return Ok(());
        };
        file.write_all(&message.encode_length_delimited_to_vec())
            .and_then(|()| file.flush())
            .with_context(|| format!("cannot write the journal {}", path.display()))
    }
}

/// The whole messages at the start of `bytes`, and how many bytes they take.
fn read_messages<M: Message + Default>(bytes: &[u8]) -> (Vec<M>, usize) {
    let mut messages = Vec::new();
    let mut at = 0;
    while at < bytes.len() {
        let mut rest = &bytes[at..];
        let Ok(len) = prost::decode_length_delimiter(&mut rest) else {
            break;
        };
        let head = bytes.len() - at - rest.len();
        if rest.len() < len {
            break;
        }
        match M::decode(&rest[..len]) {
            Ok(m) => messages.push(m),
            Err(_) => break,
        }
        at += head + len;
    }
    (messages, at)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vavswarm_proto::v1::{Header, StepRecord};

    fn record(step: u64) -> StepRecord {
        StepRecord {
            header: Some(Header {
                run_id: "r".into(),
                episode: 1,
                step,
                sim_hours: step as f64 / 12.0,
            }),
            hvac_energy_j: 1e6 + step as f64 * 0.1,
            ..Default::default()
        }
    }

    #[test]
    fn a_journal_keeps_what_was_appended_and_cuts_a_torn_tail() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("j").join("records.pb");
        let (mut j, old) = Journal::<StepRecord>::open(&path).unwrap();
        assert!(old.is_empty());
        for step in 0..3 {
            j.append(&record(step)).unwrap();
        }
        drop(j);
        // A kill mid-write: half of a fourth message.
        let torn = record(3).encode_length_delimited_to_vec();
        let mut f = OpenOptions::new().append(true).open(&path).unwrap();
        f.write_all(&torn[..torn.len() / 2]).unwrap();
        drop(f);
        let (mut j, old) = Journal::<StepRecord>::open(&path).unwrap();
        assert_eq!(old, (0..3).map(record).collect::<Vec<_>>());
        j.append(&record(3)).unwrap();
        drop(j);
        let (_, all) = Journal::<StepRecord>::open(&path).unwrap();
        assert_eq!(all, (0..4).map(record).collect::<Vec<_>>());
    }
}
