//! Atomic directory output: everything is written into a hidden sibling directory, which is
//! renamed into place only when complete. An unfinished (dropped) one is removed, so a failed or
//! interrupted run leaves no partial output behind.

use crate::error::{BtfError, Problem};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// A directory being written; see the module documentation.
#[derive(Debug)]
pub struct AtomicDir {
    out: PathBuf,
    temp: PathBuf,
    committed: bool,
}

impl AtomicDir {
    /// Starts writing `out`. Fails with [`Problem::OutputExists`] if it exists, unless `force`.
    pub fn create(out: impl AsRef<Path>, force: bool) -> Result<AtomicDir, BtfError> {
        let out = out.as_ref().to_path_buf();
        if out.exists() && !force {
            return Err(BtfError::bad(&out, Problem::OutputExists));
        }
        let name = out
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "output".into());
        let parent = out
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let temp = parent.join(format!(
            ".{name}.partial-{}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&temp).map_err(|e| BtfError::io(&temp, e))?;
        Ok(AtomicDir {
            out,
            temp,
            committed: false,
        })
    }

    /// Where to write the files now.
    pub fn path(&self) -> &Path {
        &self.temp
    }

    /// Where the directory ends up.
    pub fn destination(&self) -> &Path {
        &self.out
    }

    /// Moves the finished directory into place (replacing an existing one, which `create`
    /// allowed only with `force`).
    pub fn commit(mut self) -> Result<PathBuf, BtfError> {
        if self.out.exists() {
            let old = self.temp.with_extension("old");
            std::fs::rename(&self.out, &old).map_err(|e| BtfError::io(&self.out, e))?;
            std::fs::rename(&self.temp, &self.out).map_err(|e| BtfError::io(&self.out, e))?;
            let removed = if old.is_dir() {
                std::fs::remove_dir_all(&old)
            } else {
                std::fs::remove_file(&old)
            };
            removed.map_err(|e| BtfError::io(&old, e))?;
        } else {
            std::fs::rename(&self.temp, &self.out).map_err(|e| BtfError::io(&self.out, e))?;
        }
        self.committed = true;
        Ok(self.out.clone())
    }
}

impl Drop for AtomicDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.temp);
        }
    }
}
