//! The Slurm backend: an `sbatch` job array with one task per point x seed that is not done
//! yet, each running `vavswarm study FILE --task $SLURM_ARRAY_TASK_ID` (the local backend's
//! code path), its output in `<out>/slurm/<job>_<task>.log`.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{Context, Result, bail};

use super::file::Study;
use super::task::RunMode;

/// What each array task asks of the cluster.
#[derive(Debug, Clone, Default)]
pub(super) struct Resources {
    /// The array's `%K` limit: at most this many tasks at once (none: the cluster decides).
    pub jobs: Option<usize>,
    pub cpus_per_task: u32,
    /// `--mem`, e.g. `4G`.
    pub mem: Option<String>,
    /// `--time`, e.g. `2:00:00`.
    pub time: Option<String>,
    pub partition: Option<String>,
}

/// `0-3,5,7-9`: the indices as Slurm's `--array` ranges.
pub(super) fn array_ranges(indices: &[usize]) -> String {
    let mut sorted = indices.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    let mut parts = Vec::new();
    let mut k = 0;
    while k < sorted.len() {
        let first = sorted[k];
        let mut last = first;
        while k + 1 < sorted.len() && sorted[k + 1] == last + 1 {
            k += 1;
            last = sorted[k];
        }
        parts.push(if first == last {
            first.to_string()
        } else {
            format!("{first}-{last}")
        });
        k += 1;
    }
    parts.join(",")
}

/// A value for an `#SBATCH` line, which sbatch splits at white space.
fn sbatch_word<'a>(option: &str, value: &'a str) -> Result<&'a str> {
    if value.is_empty()
        || value
            .chars()
            .any(|c| c.is_whitespace() || c == '"' || c == '\'')
    {
        bail!(
            "{option}: {value:?} cannot go on an #SBATCH line (no spaces or quotes); choose another"
        );
    }
    Ok(value)
}

fn shell_word(path: &Path) -> Result<String> {
    let text = path.to_str().with_context(|| {
        format!(
            "{} is not UTF-8, which a job script cannot hold",
            path.display()
        )
    })?;
    Ok(shlex::try_quote(text)
        .with_context(|| format!("{} cannot be quoted for the shell", path.display()))?
        .into_owned())
}

/// The job script for the tasks `todo` of `study` in `out`, run as `exe` from `cwd`.
pub(super) fn script(
    study: &Study,
    out: &Path,
    todo: &[usize],
    resources: &Resources,
    mode: RunMode,
    exe: &Path,
    cwd: &Path,
) -> Result<String> {
    if todo.is_empty() {
        bail!("no task to submit");
    }
    let logs = out.join("slurm");
    let logs_text = logs.to_string_lossy();
    let cwd_text = cwd.to_string_lossy();
    let mut s = String::from("#!/bin/bash\n");
    s.push_str(&format!(
        "# vavswarm study {}: one array task per point x seed not yet done ({} of {}).\n",
        study.name,
        todo.len(),
        study.tasks.len()
    ));
    s.push_str(
        "# Written by `vavswarm study FILE --slurm`; task i runs the study's i-th point x seed,\n\
         # as `vavswarm study FILE --task i` does on any machine. Submit again to run what is left.\n",
    );
    s.push_str(&format!("#SBATCH --job-name=vavswarm-{}\n", study.name));
    let limit = resources.jobs.map(|k| format!("%{k}")).unwrap_or_default();
    s.push_str(&format!("#SBATCH --array={}{limit}\n", array_ranges(todo)));
    s.push_str("#SBATCH --ntasks=1\n");
    s.push_str(&format!(
        "#SBATCH --cpus-per-task={}\n",
        resources.cpus_per_task
    ));
    if let Some(mem) = &resources.mem {
        s.push_str(&format!("#SBATCH --mem={}\n", sbatch_word("--mem", mem)?));
    }
    if let Some(time) = &resources.time {
        s.push_str(&format!(
            "#SBATCH --time={}\n",
            sbatch_word("--time", time)?
        ));
    }
    if let Some(partition) = &resources.partition {
        s.push_str(&format!(
            "#SBATCH --partition={}\n",
            sbatch_word("--partition", partition)?
        ));
    }
    s.push_str(&format!(
        "#SBATCH --output={}/%A_%a.log\n",
        sbatch_word("the study folder", &logs_text)?
    ));
    // Relative paths in the swarm files (plans, weather, models) resolve as they did here.
    s.push_str(&format!(
        "#SBATCH --chdir={}\n",
        sbatch_word("the current folder", &cwd_text)?
    ));
    s.push_str("set -eu\n");
    let mut line = format!(
        "exec {} study {} --out {} --task \"$SLURM_ARRAY_TASK_ID\"",
        shell_word(exe)?,
        shell_word(&study.file)?,
        shell_word(out)?
    );
    // The same tasks as here: `--seeds N` renumbers them.
    if let Some(n) = study.first_seeds {
        line.push_str(&format!(" --seeds {n}"));
    }
    if mode.swarm {
        line.push_str(" --swarm");
    }
    s.push_str(&line);
    s.push('\n');
    Ok(s)
}

/// Writes the script to `<out>/slurm/<name>.sbatch` and returns its path.
pub(super) fn write(study: &Study, out: &Path, script: &str) -> Result<PathBuf> {
    let dir = out.join("slurm");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let path = dir.join(format!("{}.sbatch", study.name));
    std::fs::write(&path, script).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path)
}

/// `sbatch` on the script: with `wait`, it returns once the job has ended (`sbatch --wait`),
/// `watch` called meanwhile. Returns the job id.
pub(super) fn submit(
    path: &Path,
    wait: bool,
    watch: impl FnOnce(&mut dyn FnMut() -> bool),
) -> Result<String> {
    let mut command = Command::new("sbatch");
    command.arg("--parsable");
    if wait {
        command.arg("--wait");
    }
    let mut child = command
        .arg(path)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("cannot run sbatch: is Slurm installed here (see docs/studies.md)?")?;
    let mut ended = None;
    watch(&mut || {
        if ended.is_none() {
            ended = child.try_wait().ok().flatten();
        }
        ended.is_some()
    });
    let output = child.wait_with_output().context("sbatch did not finish")?;
    let stdout = String::from_utf8_lossy(&output.stdout);
    let id = stdout
        .lines()
        .next()
        .unwrap_or("")
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_string();
    if !output.status.success() {
        let stderr = String::from_utf8_lossy(&output.stderr);
        if wait && !id.is_empty() {
            bail!(
                "Slurm job {id} ended with a failed task ({}): see the logs in {}",
                output.status,
                path.parent().unwrap_or(Path::new(".")).display()
            );
        }
        bail!("sbatch {} failed: {}", path.display(), stderr.trim());
    }
    Ok(id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_become_ranges() {
        assert_eq!(array_ranges(&[0, 1, 2, 3]), "0-3");
        assert_eq!(array_ranges(&[7, 0, 1, 3, 5, 6]), "0-1,3,5-7");
        assert_eq!(array_ranges(&[4]), "4");
    }

    #[test]
    fn sbatch_values_have_no_spaces() {
        assert!(sbatch_word("--mem", "4G").is_ok());
        let err = sbatch_word("--mem", "4 G").unwrap_err().to_string();
        assert!(err.contains("--mem"), "{err}");
    }
}
