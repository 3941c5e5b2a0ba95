//! Reading datasets and writing result files.

use anyhow::{Context, Result};
use softkin::{Dataset, LoadedDataset};
use std::path::{Path, PathBuf};

/// Read a dataset ([`softkin::io::read_dataset`]: softkin-dataset JSON, the NumPy form
/// (`.npz`), or the CSV pair, a samples.csv path with points.csv beside it or a folder holding
/// both), refusing a file with no usable sample.
pub fn read_dataset(path: &Path) -> Result<LoadedDataset> {
    let loaded = softkin::io::read_dataset(path)?;
    // A file with no usable sample is refused whole: there is nothing to do with it.
    if loaded.dataset.samples.is_empty() && !loaded.rejected.is_empty() {
        for r in &loaded.rejected {
            eprintln!("rejected: {r}");
        }
        anyhow::bail!(
            "{}: no usable sample — all {} rejected (listed above)",
            path.display(),
            loaded.rejected.len()
        );
    }
    Ok(loaded)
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
    Ok(softkin::io::utf8(path, bytes)?)
}

fn has_extension(path: &Path, ext: &str) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case(ext))
}

/// Write a dataset in the form its path names ([`softkin::io::write_dataset`]): `.npz` the
/// NumPy form, `.csv` (or an existing folder) the CSV pair, anything else JSON.
pub fn write_dataset(path: &Path, dataset: &Dataset) -> Result<()> {
    Ok(softkin::io::write_dataset(path, dataset)?)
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

/// Checks an output file before any work (the one output rule of every command): `flag`
/// names it in messages, `inputs` are the command's inputs (what each is, and its path).
/// Refused when the output is an input, contains one (a folder holding an input) or lies
/// inside an input folder (a model or campaign folder); when it is a folder, a device or other
/// special file, or lies in a system folder; or when its folder does not exist.
///
/// A dataset input (`what` says "dataset") in the CSV form counts as both its files.
pub fn check_output(flag: &str, output: &Path, inputs: &[(&str, &Path)]) -> Result<()> {
    check_output_as(flag, output, inputs, false)
}

/// [`check_output`] for a dataset output: a `NAME.csv` or a folder is the CSV pair (both of its
/// files are checked), which is also refused when its `points.csv` would replace the points
/// of another samples file in the same folder.
pub fn check_dataset_output(flag: &str, output: &Path, inputs: &[(&str, &Path)]) -> Result<()> {
    check_output_as(flag, output, inputs, true)
}

fn check_output_as(
    flag: &str,
    output: &Path,
    inputs: &[(&str, &Path)],
    dataset: bool,
) -> Result<()> {
    let all = input_files(inputs);
    let csv_pair = dataset && (has_extension(output, "csv") || output.is_dir());
    let mut written = vec![output.to_path_buf()];
    if csv_pair {
        written = dataset_files(output);
    }
    for out in &written {
        if let Some((what, input)) = all.iter().find(|(_, i)| clashes(out, i)) {
            let how = if same_file(out, input) {
                "would overwrite"
            } else if inside(input, out) {
                "would write over the folder of"
            } else {
                "lies inside"
            };
            anyhow::bail!(
                "{flag} {} {how} the {what} {}; give a file outside the command's inputs",
                out.display(),
                input.display()
            );
        }
        if let Some(kind) = special_file(out) {
            anyhow::bail!(
                "{flag} {} is {kind}, not a file: softkin writes a file beside its target and \
                 renames it into place; give a file name",
                out.display()
            );
        }
    }
    if csv_pair {
        check_csv_pair_folder(flag, output)?;
        if output.is_dir() {
            // The CSV pair goes into the folder.
            return Ok(());
        }
    } else if output.is_dir() {
        anyhow::bail!(
            "{flag} {} is a folder; give a file name (e.g. {})",
            output.display(),
            output.join("out.json").display()
        );
    }
    softkin::files::AtomicFile::new(output)
        .map(drop)
        .with_context(|| format!("cannot write {flag} {}", output.display()))
}

/// Checks a folder output (a model folder) before any work, by the rule of [`check_output`]:
/// refused when it is, holds or lies inside an input, or when it exists and is not a folder.
pub fn check_folder_output(flag: &str, dir: &Path, inputs: &[(&str, &Path)]) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        anyhow::bail!(
            "{flag} {} is a file; a model is written as a folder — give a folder name",
            dir.display()
        );
    }
    if let Some((what, f)) = input_files(inputs)
        .into_iter()
        .find(|(_, f)| clashes(dir, f))
    {
        anyhow::bail!(
            "{flag} {} would be written over the {what} {}; give a folder outside the command's \
             inputs",
            dir.display(),
            f.display()
        );
    }
    let parent = match dir.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !parent.is_dir() {
        anyhow::bail!(
            "cannot write {flag} {}: the folder {} does not exist",
            dir.display(),
            parent.display()
        );
    }
    Ok(())
}

/// Take the write lock of an output ([`softkin::files::OutputLock`]): a second softkin
/// writing the same model folder or CSV pair at the same time is refused, naming the first.
pub fn lock_output(output: &Path) -> Result<softkin::files::OutputLock> {
    softkin::files::OutputLock::take(output).map_err(|e| anyhow::anyhow!("{e}"))
}

/// The command's inputs as the paths an output must keep clear of: a dataset (`what` says
/// "dataset") as its files ([`dataset_files`]), anything else as given.
fn input_files<'a>(inputs: &[(&'a str, &Path)]) -> Vec<(&'a str, PathBuf)> {
    inputs
        .iter()
        .flat_map(|&(what, input)| {
            let files = if what.contains("dataset") {
                dataset_files(input)
            } else {
                vec![input.to_path_buf()]
            };
            files.into_iter().map(move |f| (what, f))
        })
        .collect()
}

/// The files of a dataset at `path`: itself, or for the CSV form its samples file and the
/// `points.csv` beside it (a folder: both inside it).
fn dataset_files(path: &Path) -> Vec<PathBuf> {
    if path.is_dir() {
        vec![path.join("samples.csv"), path.join("points.csv")]
    } else if has_extension(path, "csv") {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        vec![path.to_path_buf(), dir.join("points.csv")]
    } else {
        vec![path.to_path_buf()]
    }
}

/// Refuses a CSV pair `output` (a `NAME.csv` or a folder) whose `points.csv` would replace
/// the points of another samples file in the same folder.
fn check_csv_pair_folder(flag: &str, output: &Path) -> Result<()> {
    let files = dataset_files(output);
    let (samples, points) = (&files[0], &files[1]);
    if !points.exists() {
        return Ok(());
    }
    let dir = points.parent().unwrap_or(Path::new("."));
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for e in entries.flatten() {
        let p = e.path();
        let hidden = e.file_name().to_string_lossy().starts_with('.');
        let regular = e.file_type().is_ok_and(|t| t.is_file());
        if hidden
            || !regular
            || !has_extension(&p, "csv")
            || same_file(&p, samples)
            || same_file(&p, points)
        {
            continue;
        }
        // A samples file of the CSV form: an `id` column, then pressures (`p0`, …) or gravity.
        let head = std::fs::File::open(&p).ok().and_then(|f| {
            use std::io::Read;
            let mut line = String::new();
            f.take(4096).read_to_string(&mut line).ok()?;
            Some(line.lines().next().unwrap_or("").to_string())
        });
        let is_samples = head.is_some_and(|h| {
            let cols: Vec<&str> = h
                .trim_start_matches('\u{feff}')
                .split(',')
                .map(str::trim)
                .collect();
            cols.first() == Some(&"id")
                && cols.iter().any(|c| {
                    *c == "gx"
                        || c.strip_prefix('p')
                            .is_some_and(|k| k.parse::<usize>().is_ok())
                })
        });
        if is_samples {
            anyhow::bail!(
                "{flag} {}: its pair's {} would replace the points of {}, another CSV dataset \
                 in that folder; write the CSV pair into a folder of its own",
                output.display(),
                points.display(),
                p.display()
            );
        }
    }
    Ok(())
}

/// What a path is when it exists and is neither a file nor a folder (following links): "a
/// device", "a FIFO", "a socket"; or when it lies in a system folder of devices and processes
/// (`/dev`, `/proc`, `/sys`: `/dev/stdout` is a link there, which a rename would replace).
fn special_file(path: &Path) -> Option<&'static str> {
    // (`/dev/shm` is a RAM disk for files, not a system folder.)
    let system = |p: &Path| {
        ["/dev", "/proc", "/sys"].iter().any(|d| p.starts_with(d)) && !p.starts_with("/dev/shm")
    };
    let absolute = if path.is_absolute() {
        Some(path.to_path_buf())
    } else {
        std::env::current_dir().ok().map(|d| d.join(path))
    };
    // The path as given (a link such as /dev/stdout) and as resolved.
    if absolute.as_deref().is_some_and(system) || canonical(path).as_deref().is_some_and(system) {
        return Some("in a system folder of devices or processes");
    }
    let m = std::fs::metadata(path).ok()?;
    if m.is_file() || m.is_dir() {
        return None;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = m.file_type();
        if t.is_char_device() || t.is_block_device() {
            return Some("a device");
        }
        if t.is_fifo() {
            return Some("a FIFO");
        }
        if t.is_socket() {
            return Some("a socket");
        }
    }
    Some("a special file")
}

/// Whether writing `out` touches `input`: the same file, a folder holding it, or a path inside
/// it (when it is a folder).
fn clashes(out: &Path, input: &Path) -> bool {
    same_file(out, input) || inside(input, out) || inside(out, input)
}

/// Whether `path` lies inside the folder `dir` (both resolved; `path` may not exist yet).
fn inside(path: &Path, dir: &Path) -> bool {
    match (canonical(path), dir.canonicalize().ok()) {
        (Some(p), Some(d)) => d.is_dir() && p != d && p.starts_with(&d),
        _ => false,
    }
}

/// A path resolved: itself where it exists, else its resolved folder joined with its name.
fn canonical(p: &Path) -> Option<PathBuf> {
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

/// Whether two paths name the same file (the second may not exist yet).
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (canonical(a), canonical(b)) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}
