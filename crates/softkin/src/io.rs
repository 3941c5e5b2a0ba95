//! Datasets read and written by path: the one reader and writer of every softkin front end (the
//! command line, the Python package).
//!
//! The path names the form:
//! - a folder, or a path ending in `.csv`: the CSV pair, `samples.csv` (the `.csv` path itself,
//!   or the folder's `samples.csv`) and `points.csv` in the same folder;
//! - a path ending in `.npz`: the NumPy form;
//! - anything else: `softkin-dataset` JSON.
//!
//! (Extensions are compared without regard to case.) A dataset whose files would not fit in the
//! memory available is refused before it is read; files are parsed as they are read, never held
//! whole beside the samples. Every file is written atomically ([`crate::files::write_atomic`]),
//! and the two files of a CSV pair under the pair's write lock ([`crate::files::OutputLock`]).
//!
//! ```
//! let dir = std::env::temp_dir().join(format!("softkin-io-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let sample = softkin::Sample::from_backbone(
//!     "s0",
//!     vec![softkin::Point3::new(0.0, 0.0, 0.0), softkin::Point3::new(0.0, 0.0, 0.1)],
//! );
//! let dataset = softkin::Dataset { samples: vec![sample], ..Default::default() };
//! for name in ["d.json", "d.npz", "d.csv"] {
//!     softkin::io::write_dataset(&dir.join(name), &dataset).unwrap();
//!     let back = softkin::io::read_dataset(&dir.join(name)).unwrap();
//!     assert_eq!(back.dataset.samples.len(), 1, "{name}");
//! }
//! let e = softkin::io::read_dataset(&dir.join("missing.json")).unwrap_err();
//! assert!(e.to_string().ends_with("missing.json: no such file"), "{e}");
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

use crate::{Dataset, DatasetError, LoadedDataset};
use std::path::{Path, PathBuf};

/// Why a dataset cannot be read or written. Every message names the file and is whole (it
/// includes the underlying I/O error), so the error has no separate source.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The dataset's file does not exist.
    #[error("cannot read dataset {}: no such file", path.display())]
    Missing {
        /// The file asked for.
        path: PathBuf,
    },
    /// A file cannot be opened or read.
    #[error("cannot read {}{hint}: {error}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// What the form needs, said after the path (empty, or the CSV pair's rule).
        hint: &'static str,
        /// What the system says.
        error: std::io::Error,
    },
    /// A text file is not UTF-8.
    #[error(
        "{}: byte {at} (0x{byte:02x}) is not UTF-8; softkin reads UTF-8 text (re-save the file \
         as UTF-8)",
        path.display()
    )]
    NotUtf8 {
        /// The file.
        path: PathBuf,
        /// The offset of the first byte that is not UTF-8.
        at: usize,
        /// That byte.
        byte: u8,
    },
    /// The dataset would not fit in the memory available now.
    #[error(
        "{}: the dataset is {:.1} GB as {form}; reading it needs about {:.1} GB of memory and \
         {:.1} GB are available — split it into several files (e.g. by seed or id range) and \
         process them one by one",
        path.display(),
        *bytes as f64 / 1e9,
        need / 1e9,
        available / 1e9
    )]
    TooLarge {
        /// The dataset (the folder of a CSV pair).
        path: PathBuf,
        /// `JSON`, `CSV` or `NPZ`.
        form: &'static str,
        /// The size of its files `[bytes]`.
        bytes: u64,
        /// The memory reading it would take `[bytes]`.
        need: f64,
        /// The memory available `[bytes]`.
        available: f64,
    },
    /// A JSON or NPZ file is not a valid dataset.
    #[error("{}: {error}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        error: DatasetError,
    },
    /// A CSV pair is not a valid dataset.
    #[error("{} is not a valid dataset: {error}", dir.display())]
    InvalidCsv {
        /// The pair's folder, as the path names it (empty for a bare `NAME.csv`).
        dir: PathBuf,
        /// What is wrong with it (naming `samples.csv` or `points.csv` and the line).
        error: DatasetError,
    },
    /// The dataset does not fit the form the path names (samples of unequal shape in NPZ,
    /// inputs in the CSV pair, …).
    #[error("cannot write {}: {message}", path.display())]
    Unfit {
        /// The file asked for.
        path: PathBuf,
        /// Which sample does not fit, and the form that holds it.
        message: String,
    },
    /// A file cannot be written.
    #[error("cannot write {}: {error}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// What the system says.
        error: std::io::Error,
    },
    /// Another process is writing the same CSV pair (the message names it).
    #[error("{0}")]
    Locked(std::io::Error),
}

/// Peak memory of reading a dataset per byte of its file(s), rounded up from what was measured
/// (a 6 000-case sweep of 3 paths + backbone × 50 points, read and written as NPZ, peak RSS):
/// JSON 1.69×, the CSV pair 2.06×, NPZ 4.5× (the NPZ form is the compact one).
const READ_PEAK_PER_BYTE: [(&str, f64); 3] = [("JSON", 2.0), ("CSV", 2.5), ("NPZ", 5.0)];

/// Read a dataset in the form its path names (see the module documentation). The samples the
/// reader rejects are in [`LoadedDataset::rejected`], not errors; a file every sample of which
/// is rejected is read as such (a front end may refuse it).
pub fn read_dataset(path: &Path) -> Result<LoadedDataset, Error> {
    if let Some((dir, samples, points)) = csv_pair_to_read(path) {
        return read_csv_pair(&dir, &samples, &points);
    }
    if has_extension(path, "npz") {
        check_fits_in_memory(path, file_size(path), "NPZ")?;
        // Read from the file: the arrays are decoded as they are decompressed, and the file's
        // bytes are never held whole beside them.
        let file = std::fs::File::open(path).map_err(|error| read_error(path, error))?;
        return Dataset::from_npz_reader(std::io::BufReader::new(file)).map_err(|error| {
            Error::Invalid {
                path: path.to_path_buf(),
                error,
            }
        });
    }
    check_fits_in_memory(path, file_size(path), "JSON")?;
    let bytes = std::fs::read(path).map_err(|error| read_error(path, error))?;
    let text = utf8(path, bytes)?;
    Dataset::from_json_str(&text).map_err(|error| Error::Invalid {
        path: path.to_path_buf(),
        error,
    })
}

/// Write a dataset in the form its path names (see the module documentation): `.npz` the
/// NumPy form, `.csv` (or an existing folder) the CSV pair `samples.csv` + `points.csv` in that
/// folder, anything else JSON. A dataset the form cannot hold is refused before anything is
/// written, naming the first sample that does not fit.
pub fn write_dataset(path: &Path, dataset: &Dataset) -> Result<(), Error> {
    let unfit = |message: String| Error::Unfit {
        path: path.to_path_buf(),
        message,
    };
    if has_extension(path, "npz") {
        let bytes = dataset.to_npz_bytes().map_err(unfit)?;
        return write(path, &bytes);
    }
    if has_extension(path, "csv") || path.is_dir() {
        let (samples, points) = dataset.to_csv_strings().map_err(unfit)?;
        let (samples_path, dir) = if path.is_dir() {
            (path.join("samples.csv"), path.to_path_buf())
        } else {
            let dir = path
                .parent()
                .filter(|d| !d.as_os_str().is_empty())
                .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
            (path.to_path_buf(), dir)
        };
        let points_path = dir.join("points.csv");
        let _lock = crate::files::OutputLock::take(&points_path).map_err(Error::Locked)?;
        write(&points_path, points.as_bytes())?;
        return write(&samples_path, samples.as_bytes());
    }
    dataset.check_kinds().map_err(unfit)?;
    write(path, dataset.to_json_string().as_bytes())
}

/// A file's bytes as text, naming the byte where they stop being UTF-8.
pub fn utf8(path: &Path, bytes: Vec<u8>) -> Result<String, Error> {
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        Error::NotUtf8 {
            path: path.to_path_buf(),
            at,
            byte: e.as_bytes()[at],
        }
    })
}

/// The CSV pair to read at `path` (its folder as the path names it, its samples and points
/// files), `None` when `path` names another form.
fn csv_pair_to_read(path: &Path) -> Option<(PathBuf, PathBuf, PathBuf)> {
    let dir = if path.is_dir() {
        path.to_path_buf()
    } else if has_extension(path, "csv") {
        path.parent()
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
    } else {
        return None;
    };
    let samples = if path.is_dir() {
        dir.join("samples.csv")
    } else {
        path.to_path_buf()
    };
    let points = dir.join("points.csv");
    Some((dir, samples, points))
}

fn read_csv_pair(
    dir: &Path,
    samples_path: &Path,
    points_path: &Path,
) -> Result<LoadedDataset, Error> {
    check_fits_in_memory(dir, file_size(samples_path) + file_size(points_path), "CSV")?;
    // Parsed as they are read: the files' text is never held whole beside the samples.
    let open = |p: &Path, hint: &'static str| {
        std::fs::File::open(p)
            .map(crate::files::Utf8Reader::new)
            .map_err(|error| Error::Read {
                path: p.to_path_buf(),
                hint,
                error,
            })
    };
    let samples = open(samples_path, "")?;
    let points = open(
        points_path,
        " (the CSV form is samples.csv plus points.csv in the same folder)",
    )?;
    Dataset::from_csv_readers(samples, points).map_err(|error| Error::InvalidCsv {
        dir: dir.to_path_buf(),
        error,
    })
}

/// A file that cannot be read: [`Error::Missing`] when it does not exist.
fn read_error(path: &Path, error: std::io::Error) -> Error {
    if path.exists() {
        Error::Read {
            path: path.to_path_buf(),
            hint: "",
            error,
        }
    } else {
        Error::Missing {
            path: path.to_path_buf(),
        }
    }
}

/// Refuse a dataset whose files (`bytes` in all) would not fit in the memory available now,
/// before reading it (unchecked where the available memory cannot be read).
fn check_fits_in_memory(path: &Path, bytes: u64, form: &'static str) -> Result<(), Error> {
    let per_byte = READ_PEAK_PER_BYTE
        .iter()
        .find(|(f, _)| *f == form)
        .map_or(5.0, |(_, k)| *k);
    let need = bytes as f64 * per_byte;
    match crate::files::memory_available() {
        Some(available) if need > available => Err(Error::TooLarge {
            path: path.to_path_buf(),
            form,
            bytes,
            need,
            available,
        }),
        _ => Ok(()),
    }
}

/// The size of a file, 0 where it cannot be read (the read itself then says why).
fn file_size(path: &Path) -> u64 {
    std::fs::metadata(path).map_or(0, |m| m.len())
}

fn has_extension(path: &Path, ext: &str) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case(ext))
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    crate::files::write_atomic(path, bytes).map_err(|error| Error::Write {
        path: path.to_path_buf(),
        error,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh folder under the system's temporary folder, removed when dropped.
    struct TempDir(PathBuf);
    impl TempDir {
        fn new(name: &str) -> TempDir {
            let dir =
                std::env::temp_dir().join(format!("softkin-io-{name}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).unwrap();
            TempDir(dir)
        }
    }
    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn one_sample() -> Dataset {
        let backbone = (0..5)
            .map(|i| crate::Point3::new(0.0, 0.0, 0.02 * i as f64))
            .collect();
        Dataset {
            samples: vec![crate::Sample::from_backbone("s0", backbone)],
            ..Dataset::default()
        }
    }

    #[test]
    fn errors_name_the_file_as_the_path_gives_it() {
        let dir = TempDir::new("errors");
        let d = &dir.0;
        let e = read_dataset(&d.join("none.npz")).unwrap_err().to_string();
        assert_eq!(
            e,
            format!(
                "cannot read dataset {}: no such file",
                d.join("none.npz").display()
            )
        );
        std::fs::write(d.join("bad.json"), b"{\"a\": \"\xff\"}").unwrap();
        let e = read_dataset(&d.join("bad.json")).unwrap_err().to_string();
        assert!(e.ends_with("bad.json: byte 7 (0xff) is not UTF-8; softkin reads UTF-8 text (re-save the file as UTF-8)"), "{e}");
        // A folder without points.csv: the pair's rule is said.
        std::fs::write(d.join("samples.csv"), "id,p0\ns0,0\n").unwrap();
        let e = read_dataset(&d.join("samples.csv"))
            .unwrap_err()
            .to_string();
        let points = d.join("points.csv");
        assert!(
            e.starts_with(&format!(
                "cannot read {} (the CSV form is samples.csv plus points.csv in the same folder): ",
                points.display()
            )),
            "{e}"
        );
        // The folder as given (with its trailing slash) names an invalid pair.
        std::fs::write(&points, "id,path\n").unwrap();
        let given = PathBuf::from(format!("{}/", d.display()));
        let e = read_dataset(&given).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("{}/ is not a valid dataset: ", d.display())),
            "{e}"
        );
    }

    #[test]
    fn every_form_round_trips_and_refuses_what_it_cannot_hold() {
        let dir = TempDir::new("forms");
        let d = &dir.0;
        let dataset = one_sample();
        for name in ["d.json", "d.npz", "D.CSV"] {
            write_dataset(&d.join(name), &dataset).unwrap();
            let back = read_dataset(&d.join(name)).unwrap();
            assert_eq!(back.dataset.samples, dataset.samples, "{name}");
        }
        assert!(d.join("points.csv").is_file());
        let mut with_inputs = dataset.clone();
        with_inputs.samples[0].inputs = vec![1.0];
        let e = write_dataset(&d.join("e.csv"), &with_inputs)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(&format!("cannot write {}: ", d.join("e.csv").display())),
            "{e}"
        );
        assert!(!d.join("e.csv").exists());
    }
}
