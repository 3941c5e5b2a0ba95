//! Writing a file so that nothing already written is lost: the one write helper of every softkin
//! tool (datasets, fits, designs, reports, figures, models, campaign records).
//!
//! The new contents go to a temporary file beside the target, `.NAME.tmpPID.EXT` (same folder,
//! so the rename is atomic; same extension, so a plotting backend picks the same format), and
//! replace the target by a rename only when complete. A failure, a panic or an early return
//! removes the temporary file and leaves the target as it was.
//!
//! **Where the data is synced to disk.** Before a rename *over an existing file*, the new file is
//! synced (`fsync`): without that, a power loss shortly after the rename may leave an empty file
//! where a good one was. A file that did not exist is renamed into place unsynced: a crash can
//! then lose only the new file (left empty or missing, which every softkin reader refuses by
//! name), never older data, and the sync would cost ~5 ms per process on ext4, more than a
//! one-case simulation. Files get the mode a plain `create` gives (0644 under the usual umask).
//!
//! Temporary files a killed process left behind are removed by the next replacement of the same
//! file (when their process is gone and they have been idle for ten minutes).

use std::io::Write;
use std::path::{Path, PathBuf};

/// A replacement of `path` in progress; dropped without [`AtomicFile::commit`], it removes its
/// temporary file.
#[derive(Debug)]
pub struct AtomicFile {
    path: PathBuf,
    tmp: PathBuf,
    committed: bool,
}

impl AtomicFile {
    /// Prepare to replace `path`. Fails, before anything is written, when its folder does not
    /// exist or it names no file.
    pub fn new(path: &Path) -> std::io::Result<AtomicFile> {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if !dir.is_dir() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("the folder {} does not exist", dir.display()),
            ));
        }
        let name = path.file_name().ok_or_else(|| {
            std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("{} is not a file path", path.display()),
            )
        })?;
        let ext = path
            .extension()
            .map_or_else(String::new, |e| format!(".{}", e.to_string_lossy()));
        let name = name.to_string_lossy();
        remove_stale(&dir, &name, &ext);
        let tmp = dir.join(format!(".{name}.tmp{}{ext}", std::process::id()));
        Ok(AtomicFile {
            path: path.to_path_buf(),
            tmp,
            committed: false,
        })
    }

    /// Where to write the new contents (for writers that open the file themselves).
    pub fn temp_path(&self) -> &Path {
        &self.tmp
    }

    /// The file being replaced.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Move the finished temporary file into place (synced first when it replaces a file).
    pub fn commit(mut self) -> std::io::Result<()> {
        if self.path.exists() {
            std::fs::File::open(&self.tmp)?.sync_all()?;
        }
        std::fs::rename(&self.tmp, &self.path)?;
        self.committed = true;
        Ok(())
    }
}

/// Remove temporary files that earlier replacements of `dir/name` left behind when their process
/// was killed: `.NAME.tmpPID[EXT]` whose process no longer exists (Linux: no `/proc/PID`) and
/// that nothing has written for ten minutes (a folder shared with other machines may hold their
/// temporary files under PIDs this machine does not know; those are being written).
fn remove_stale(dir: &Path, name: &str, ext: &str) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let prefix = format!(".{name}.tmp");
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let file = entry.file_name();
        let file = file.to_string_lossy();
        let Some(rest) = file.strip_prefix(&prefix) else {
            continue;
        };
        let Ok(pid) = rest.strip_suffix(ext).unwrap_or(rest).parse::<u32>() else {
            continue;
        };
        let idle = entry
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age > std::time::Duration::from_secs(600));
        if pid != std::process::id() && idle && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Replace `path` by `contents` atomically (see the module docs).
///
/// ```
/// let dir = std::env::temp_dir().join(format!("softkin-doc-{}", std::process::id()));
/// std::fs::create_dir_all(&dir)?;
/// let path = dir.join("fits.json");
/// softkin::files::write_atomic(&path, b"{}\n")?;
/// assert_eq!(std::fs::read(&path)?, b"{}\n");
/// // A folder that does not exist fails before anything is written.
/// assert!(softkin::files::write_atomic(&dir.join("no/such.json"), b"").is_err());
/// # std::fs::remove_dir_all(&dir)?;
/// # Ok::<(), std::io::Error>(())
/// ```
pub fn write_atomic(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let file = AtomicFile::new(path)?;
    std::fs::File::create(file.temp_path())?.write_all(contents)?;
    file.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("softkin-files-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn an_abandoned_replacement_leaves_the_old_file_and_no_temporary() {
        let dir = scratch("abandon");
        let path = dir.join("figure.svg");
        write_atomic(&path, b"old").unwrap();
        {
            let f = AtomicFile::new(&path).unwrap();
            assert_eq!(f.temp_path().extension().unwrap(), "svg");
            std::fs::write(f.temp_path(), b"half").unwrap();
            // dropped without commit
        }
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        write_atomic(&path, b"new").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn stale_temporary_files_of_dead_processes_are_removed() {
        if !Path::new("/proc/self").exists() {
            return;
        }
        let dir = scratch("stale");
        let path = dir.join("fits.json");
        // PID 4194304 exceeds Linux's largest (2^22): no such process. One file idle for an
        // hour, one just written (perhaps by another machine), one of this process.
        let dead_old = dir.join(".fits.json.tmp4194304.json");
        let dead_new = dir.join(".fits.json.tmp4194303.json");
        let other = dir.join(".other.json.tmp4194304.json");
        for f in [&dead_old, &dead_new, &other] {
            std::fs::write(f, b"half").unwrap();
        }
        let hour_ago = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
        for f in [&dead_old, &other] {
            std::fs::File::options()
                .write(true)
                .open(f)
                .unwrap()
                .set_modified(hour_ago)
                .unwrap();
        }
        write_atomic(&path, b"new").unwrap();
        assert!(!dead_old.exists(), "the idle file of a dead process stays");
        assert!(dead_new.exists(), "a file written just now was removed");
        assert!(other.exists(), "another target's file was removed");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_missing_folder_is_named() {
        let e = write_atomic(Path::new("/no/such/folder/x.json"), b"").unwrap_err();
        assert!(
            e.to_string()
                .contains("the folder /no/such/folder does not exist"),
            "{e}"
        );
    }
}
