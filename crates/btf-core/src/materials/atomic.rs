//! Atomic output, the one implementation every writer uses: a directory ([`AtomicDir`]) or a
//! file ([`write_file`]) is written under a hidden sibling name, unique per process and call (so
//! threads and processes writing the same output never share a temporary), and renamed into
//! place only when complete. An unfinished one is removed, so a failed or interrupted run leaves
//! no partial output behind, and of two concurrent writers one wins whole.

use crate::error::{BtfError, Problem};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// A hidden sibling of `out` that no other writer (thread or process) uses.
fn temporary_sibling(out: &Path) -> PathBuf {
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    parent.join(format!(
        ".{name}.partial-{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ))
}

/// Writes the file `path` atomically: `write` fills a temporary sibling, which replaces `path`
/// only when `write` and the flush succeeded; otherwise it is removed and `path` is untouched.
/// Errors name the file that failed.
///
/// # Errors
///
/// [`BtfError::Io`] when the temporary sibling cannot be created, `write` or the flush fails
/// on it, or it cannot be renamed onto `path`.
pub fn write_file(
    path: impl AsRef<Path>,
    write: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<(), BtfError> {
    let path = path.as_ref();
    let temp = temporary_sibling(path);
    let result = (|| {
        let file = File::create(&temp).map_err(|e| BtfError::io(&temp, e))?;
        let mut out = BufWriter::new(file);
        write(&mut out).map_err(|e| BtfError::io(&temp, e))?;
        out.flush().map_err(|e| BtfError::io(&temp, e))?;
        drop(out);
        std::fs::rename(&temp, path).map_err(|e| BtfError::io(path, e))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&temp);
    }
    result
}

/// A directory being written; see the module documentation.
#[derive(Debug)]
pub struct AtomicDir {
    out: PathBuf,
    temp: PathBuf,
    force: bool,
    committed: bool,
}

impl AtomicDir {
    /// Starts writing `out`. Fails with [`Problem::OutputExists`] if it exists, unless `force`.
    ///
    /// # Errors
    ///
    /// [`BtfError::BadInput`] with [`Problem::OutputExists`] when `out` exists and `force` is
    /// not set; [`BtfError::Io`] when the temporary directory cannot be created.
    pub fn create(out: impl AsRef<Path>, force: bool) -> Result<AtomicDir, BtfError> {
        let out = out.as_ref().to_path_buf();
        if out.exists() && !force {
            return Err(BtfError::bad(&out, Problem::OutputExists));
        }
        let temp = temporary_sibling(&out);
        std::fs::create_dir_all(&temp).map_err(|e| BtfError::io(&temp, e))?;
        Ok(AtomicDir {
            out,
            temp,
            force,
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

    /// Moves the finished directory into place, replacing an existing one only with `force`.
    /// Without it, an output that another writer finished in the meantime wins: this one fails
    /// with [`Problem::OutputExists`] and leaves it whole.
    ///
    /// # Errors
    ///
    /// [`BtfError::BadInput`] with [`Problem::OutputExists`] when, without `force`, the
    /// destination exists by the time of the rename; [`BtfError::Io`] when a rename fails or,
    /// with `force`, the replaced directory cannot be removed.
    pub fn commit(mut self) -> Result<PathBuf, BtfError> {
        if !self.force {
            // A rename onto an existing (non-empty) directory fails, atomically: no check and
            // rename with a window between them.
            return match std::fs::rename(&self.temp, &self.out) {
                Ok(()) => {
                    self.committed = true;
                    Ok(self.out.clone())
                }
                Err(_) if self.out.exists() => Err(BtfError::bad(&self.out, Problem::OutputExists)),
                Err(e) => Err(BtfError::io(&self.out, e)),
            };
        }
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
