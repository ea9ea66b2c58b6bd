//! Files written whole or not at all, for readers in other threads and processes.

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// A name part no other thread or process uses at the same time.
pub fn unique_suffix() -> String {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    format!("{}-{n}", std::process::id())
}

/// Writes `bytes` to `path` whole or not at all: into a file beside it, then renamed over
/// it. A reader sees the old file or the new one, and a crash or a full disk leaves the old
/// file (or none), never half of one.
pub fn write_whole(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    let partial = path.with_file_name(format!(".{name}.{}.partial", unique_suffix()));
    let written = std::fs::write(&partial, bytes).and_then(|()| std::fs::rename(&partial, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&partial);
    }
    written
}
