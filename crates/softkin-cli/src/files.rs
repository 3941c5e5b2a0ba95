//! Reading datasets and writing result files.

use anyhow::{Context, Result};
use softkin::{Dataset, LoadedDataset};
use std::path::{Path, PathBuf};

/// The memory available now `[bytes]` (Linux `MemAvailable`); `None` where it cannot be read.
pub fn available_memory() -> Option<f64> {
    let m = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = m.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

/// Peak memory of reading a dataset per byte of its file(s), rounded up from what was measured
/// (a 6 000-case sweep of 3 paths + backbone × 50 points, read and written as NPZ, peak RSS):
/// JSON 1.69×, the CSV pair 2.06×, NPZ 4.5× (the NPZ form is the compact one).
const READ_PEAK_PER_BYTE: [(&str, f64); 3] = [("JSON", 2.0), ("CSV", 2.5), ("NPZ", 5.0)];

/// Refuse a dataset whose files (`bytes` in all) would not fit in the memory available now,
/// before reading it (unchecked where the available memory cannot be read).
fn check_fits_in_memory(path: &Path, bytes: u64, form: &str) -> Result<()> {
    let per_byte = READ_PEAK_PER_BYTE
        .iter()
        .find(|(f, _)| *f == form)
        .map_or(5.0, |(_, k)| *k);
    let need = bytes as f64 * per_byte;
    if let Some(available) = available_memory() {
        if need > available {
            anyhow::bail!(
                "{}: the dataset is {:.1} GB as {form}; reading it needs about {:.1} GB of memory \
                 and {:.1} GB are available — split it into several files (e.g. by seed or id \
                 range) and process them one by one",
                path.display(),
                bytes as f64 / 1e9,
                need / 1e9,
                available / 1e9
            );
        }
    }
    Ok(())
}

/// The size of a file, 0 where it cannot be read (the read itself then says why).
fn file_size(path: &Path) -> u64 {
    std::fs::metadata(path).map_or(0, |m| m.len())
}

/// Read a dataset: softkin-dataset JSON, the NumPy form (`.npz`), or the CSV pair (a
/// samples.csv path with points.csv beside it, or a folder holding both). A dataset too large
/// for the memory available is refused before it is read.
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
        check_fits_in_memory(
            &dir,
            file_size(&samples_path) + file_size(&points_path),
            "CSV",
        )?;
        // Parsed as they are read: the files' text is never held whole beside the samples.
        let open = |p: &Path| std::fs::File::open(p).map(softkin::files::Utf8Reader::new);
        let samples = open(&samples_path)
            .with_context(|| format!("cannot read {}", samples_path.display()))?;
        let points = open(&points_path).with_context(|| {
            format!(
                "cannot read {} (the CSV form is samples.csv plus points.csv in the same folder)",
                points_path.display()
            )
        })?;
        return Dataset::from_csv_readers(samples, points)
            .with_context(|| format!("{} is not a valid dataset", dir.display()));
    }
    if has_extension(path, "npz") {
        check_fits_in_memory(path, file_size(path), "NPZ")?;
        // Read from the file: the arrays are decoded as they are decompressed, and the file's
        // bytes are never held whole beside them.
        let file = std::fs::File::open(path).map_err(|e| {
            if path.exists() {
                anyhow::anyhow!("cannot read {}: {e}", path.display())
            } else {
                anyhow::anyhow!("cannot read dataset {}: no such file", path.display())
            }
        })?;
        return Dataset::from_npz_reader(std::io::BufReader::new(file))
            .with_context(|| format!("{}", path.display()));
    }
    check_fits_in_memory(path, file_size(path), "JSON")?;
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

/// Read a text file (`what` names it in an I/O error: "cannot read design …"), naming the
/// byte where it stops being UTF-8.
pub fn read_text(path: &Path, what: &str) -> Result<String> {
    let bytes =
        std::fs::read(path).with_context(|| format!("cannot read {what} {}", path.display()))?;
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
             samples; a robot is fitted with `softkin fit`, rebuilt with `softkin fk`, and \
             learned by `softkin train` into a robot model that predict and evaluate read \
             (docs/robot.md)",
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

/// Checks an output path before any work: `flag` names it in messages; refused when it is one
/// of `inputs` (what each is, and its path), or when its folder does not exist.
pub fn check_output(flag: &str, output: &Path, inputs: &[(&str, &Path)]) -> Result<()> {
    if let Some((what, input)) = inputs.iter().find(|(_, i)| same_file(i, output)) {
        anyhow::bail!(
            "{flag} {} would overwrite the {what} {}; give another file name",
            output.display(),
            input.display()
        );
    }
    if output.is_dir() {
        // A folder is an output for the CSV pair only; the writers say so where it matters.
        return Ok(());
    }
    softkin::files::AtomicFile::new(output)
        .map(drop)
        .with_context(|| format!("cannot write {flag} {}", output.display()))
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
