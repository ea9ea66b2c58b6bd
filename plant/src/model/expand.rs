//! Runs EnergyPlus's ExpandObjects, which turns HVACTemplate objects into the detailed HVAC
//! objects the engine (and its C API) reads.

use std::path::Path;
use std::process::Command;

use super::error::ModelError;

/// Writes `idf_text` to `work_dir/in.idf`, runs `<energyplus_dir>/ExpandObjects` there and
/// returns the expanded IDF text (the input itself when it had nothing to expand).
pub fn expand_objects(
    energyplus_dir: &Path,
    idf_text: &str,
    work_dir: &Path,
) -> Result<String, ModelError> {
    let io = |path: &Path| {
        let path = path.display().to_string();
        move |source| ModelError::Io { path, source }
    };
    let exe = energyplus_dir.join("ExpandObjects");
    let idd = energyplus_dir.join("Energy+.idd");
    for needed in [&exe, &idd] {
        if !needed.is_file() {
            return Err(ModelError::Expand(format!(
                "{} not found; point energyplus_dir at an EnergyPlus 25.2 installation",
                needed.display()
            )));
        }
    }
    std::fs::create_dir_all(work_dir).map_err(io(work_dir))?;
    let input = work_dir.join("in.idf");
    let expanded = work_dir.join("expanded.idf");
    let err_file = work_dir.join("expandedidf.err");
    std::fs::write(&input, idf_text).map_err(io(&input))?;
    for stale in [&expanded, &err_file] {
        let _ = std::fs::remove_file(stale);
    }
    link_or_copy(&idd, &work_dir.join("Energy+.idd"))?;
    let output = Command::new(&exe)
        .current_dir(work_dir)
        .output()
        .map_err(|e| ModelError::Expand(format!("cannot run {}: {e}", exe.display())))?;
    let err_text = std::fs::read_to_string(&err_file).unwrap_or_default();
    let stderr = String::from_utf8_lossy(&output.stderr);
    let complaints: Vec<&str> = err_text
        .lines()
        .chain(stderr.lines())
        .filter(|l| {
            let l = l.to_ascii_lowercase();
            l.contains("error") || l.contains("severe") || l.contains("fatal")
        })
        .collect();
    if !output.status.success() || !complaints.is_empty() {
        let detail = if complaints.is_empty() {
            stderr.trim().to_string()
        } else {
            complaints.join("\n")
        };
        return Err(ModelError::Expand(format!(
            "{} ({}):\n{detail}",
            exe.display(),
            output.status
        )));
    }
    match std::fs::read_to_string(&expanded) {
        Ok(text) => Ok(text),
        // ExpandObjects writes nothing when the input has no template objects.
        Err(e)
            if e.kind() == std::io::ErrorKind::NotFound && !idf_text.contains("HVACTemplate:") =>
        {
            Ok(idf_text.to_string())
        }
        Err(e) => Err(ModelError::Expand(format!(
            "{} wrote no {} ({e}); its output was:\n{}{}",
            exe.display(),
            expanded.display(),
            String::from_utf8_lossy(&output.stdout).trim(),
            err_text.trim()
        ))),
    }
}

/// ExpandObjects looks for the IDD in its working directory.
fn link_or_copy(src: &Path, dst: &Path) -> Result<(), ModelError> {
    if dst.exists() {
        return Ok(());
    }
    #[cfg(unix)]
    if std::os::unix::fs::symlink(src, dst).is_ok() {
        return Ok(());
    }
    std::fs::copy(src, dst)
        .map(|_| ())
        .map_err(|source| ModelError::Io {
            path: dst.display().to_string(),
            source,
        })
}
