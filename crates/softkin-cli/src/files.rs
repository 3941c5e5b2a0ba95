//! Reading datasets and writing result files.

use anyhow::{Context, Result};
use softkin::{Dataset, LoadedDataset};
use std::path::{Path, PathBuf};

/// Read a dataset: softkin-dataset JSON, the NumPy form (`.npz`), or the CSV pair (a
/// samples.csv path with points.csv beside it, or a folder holding both).
pub fn read_dataset(path: &Path) -> Result<LoadedDataset> {
    let csv_dir = if path.is_dir() {
        Some(path.to_path_buf())
    } else if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"))
    {
        Some(
            path.parent()
                .map_or_else(|| PathBuf::from("."), Path::to_path_buf),
        )
    } else {
        None
    };
    if let Some(dir) = csv_dir {
        let samples_path = if path.is_dir() {
            dir.join("samples.csv")
        } else {
            path.to_path_buf()
        };
        let points_path = dir.join("points.csv");
        let samples = read_utf8(&samples_path)?;
        let points = read_utf8(&points_path).with_context(|| {
            format!(
                "cannot read {} (the CSV form is samples.csv plus points.csv in the same folder)",
                points_path.display()
            )
        })?;
        return Dataset::from_csv_str(&samples, &points)
            .with_context(|| format!("{} is not a valid dataset", dir.display()));
    }
    if has_extension(path, "npz") {
        let bytes = std::fs::read(path).map_err(|e| {
            if path.exists() {
                anyhow::anyhow!("cannot read {}: {e}", path.display())
            } else {
                anyhow::anyhow!("cannot read dataset {}: no such file", path.display())
            }
        })?;
        return Dataset::from_npz_bytes(&bytes).with_context(|| format!("{}", path.display()));
    }
    let text = read_utf8(path).map_err(|e| {
        if path.exists() {
            e
        } else {
            anyhow::anyhow!("cannot read dataset {}: no such file", path.display())
        }
    })?;
    Dataset::from_json_str(&text).with_context(|| format!("{}", path.display()))
}

/// Read a text file, naming the byte where it stops being UTF-8.
pub fn read_utf8(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    utf8(path, bytes)
}

/// A file's bytes as text, naming the byte where they stop being UTF-8.
pub fn utf8(path: &Path, bytes: Vec<u8>) -> Result<String> {
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let b = e.as_bytes()[at];
        anyhow::anyhow!(
            "{}: byte {at} (0x{b:02x}) is not UTF-8; softkin reads UTF-8 text (re-save the file \
             as UTF-8)",
            path.display()
        )
    })
}

fn has_extension(path: &Path, ext: &str) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case(ext))
}

/// Write a dataset in the form its path names: `.npz` the NumPy form, `.csv` (or an existing
/// folder) the CSV pair `samples.csv` + `points.csv` in that folder, anything else JSON.
pub fn write_dataset(path: &Path, dataset: &Dataset) -> Result<()> {
    let refuse = |e: String| anyhow::anyhow!("cannot write {}: {e}", path.display());
    if has_extension(path, "npz") {
        let bytes = dataset.to_npz_bytes().map_err(refuse)?;
        return softkin::files::write_atomic(path, &bytes)
            .with_context(|| format!("cannot write {}", path.display()));
    }
    if has_extension(path, "csv") || path.is_dir() {
        let (samples, points) = dataset.to_csv_strings().map_err(refuse)?;
        let (samples_path, dir) = if path.is_dir() {
            (path.join("samples.csv"), path.to_path_buf())
        } else {
            let dir = path
                .parent()
                .filter(|d| !d.as_os_str().is_empty())
                .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
            (path.to_path_buf(), dir)
        };
        write_atomic(&dir.join("points.csv"), &points)?;
        return write_atomic(&samples_path, &samples);
    }
    dataset.check_kinds().map_err(refuse)?;
    write_atomic(path, &dataset.to_json_string())
}

/// Refuses a dataset of robot samples for a command that takes one actuator's (`what` says
/// what the command does).
pub fn refuse_robots(path: &Path, dataset: &softkin::Dataset, what: &str) -> Result<()> {
    if let Some(s) = dataset.samples.iter().find(|s| s.is_robot()) {
        anyhow::bail!(
            "{} holds robot samples (sample {:?} has {} segments): {what} takes one actuator's \
             samples; a robot is fitted with `softkin fit` and rebuilt with `softkin fk` \
             (docs/robot.md; learning a robot is not built yet)",
            path.display(),
            s.id,
            s.segments.len()
        );
    }
    Ok(())
}

/// Write `contents` to `path` atomically ([`softkin::files::write_atomic`]: an existing file is
/// never left half-written or lost).
pub fn write_atomic(path: &Path, contents: &str) -> Result<()> {
    softkin::files::write_atomic(path, contents.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// `fits.json` → `fits.<model>.json`.
pub fn with_model(path: &Path, model: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let name = match path.extension() {
        Some(ext) => format!("{stem}.{model}.{}", ext.to_string_lossy()),
        None => format!("{stem}.{model}"),
    };
    path.with_file_name(name)
}

/// Whether two paths name the same file (the second may not exist yet).
pub fn same_file(a: &Path, b: &Path) -> bool {
    fn canon(p: &Path) -> Option<PathBuf> {
        if let Ok(c) = p.canonicalize() {
            return Some(c);
        }
        let name = p.file_name()?;
        let dir = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        Some(dir.canonicalize().ok()?.join(name))
    }
    match (canon(a), canon(b)) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}
