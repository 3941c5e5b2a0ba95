//! The CSV pair (`samples.csv` + `points.csv`, `docs/formats.md`): read in three passes — the
//! samples' header and rows, then every point row into its sample, then each sample assembled and
//! checked. A fault in a row rejects that row's sample (naming the file and line); a fault in a
//! header, an empty id or an id in `points.csv` that `samples.csv` does not list refuses the file.

use std::collections::{BTreeMap, HashMap};
use std::io::Read;

use super::{check_geometry, Dataset, DatasetError, LoadedDataset, RejectedSample, Sample};
use super::{MeasuredSource, Source};
use super::{MAX_COORDINATE, MAX_INDEX};
use crate::{Point3, Vector3};

/// The most surface paths a sample may number (a path number makes every lower path exist, as
/// missing markers: one stray number must not make a million).
const MAX_PATHS: usize = 1000;

/// Reads the pair as it streams in (see [`Dataset::from_csv_str`] and
/// [`Dataset::from_csv_readers`]). The CSV reader drops a leading byte-order mark (spreadsheet
/// exports write one); it is not part of the first header name.
pub(super) fn read(
    samples_csv: impl Read,
    points_csv: impl Read,
) -> Result<LoadedDataset, DatasetError> {
    let mut table = read_samples(samples_csv)?;
    if table.pending.is_empty() {
        return Err(DatasetError::Empty);
    }
    let robot = read_points(points_csv, &mut table)?;
    let mut rejected = table.rejected;
    let mut good = Vec::with_capacity(table.pending.len());
    for p in table.pending {
        match p.assemble(robot) {
            Ok(sample) => good.push(sample),
            Err(r) => rejected.push(r),
        }
    }
    rejected.sort_by_key(|r| r.index);
    Ok(LoadedDataset {
        dataset: Dataset {
            source: Source::Measured(MeasuredSource {
                format: Some("csv".into()),
                ..MeasuredSource::default()
            }),
            samples: good,
            failed: Vec::new(),
        },
        rejected,
    })
}

/// A `csv` error as a [`DatasetError::Csv`] of `file`, at the reader's line (0 when it has none);
/// a byte that is not UTF-8 (from a [`crate::files::Utf8Reader`]) is named by its offset.
pub(super) fn csv_error(file: &'static str, e: &csv::Error) -> DatasetError {
    if let csv::ErrorKind::Io(io) = e.kind() {
        return DatasetError::Csv {
            file,
            line: 0,
            message: match crate::files::NotUtf8::in_io_error(io) {
                Some(bad) => bad.to_string(),
                None => format!("cannot read it: {io}"),
            },
        };
    }
    DatasetError::Csv {
        file,
        line: e.position().map_or(0, |p| p.line()),
        message: e.to_string(),
    }
}

/// A header fault of `file` (line 1).
fn header_error(file: &'static str, message: impl Into<String>) -> DatasetError {
    DatasetError::Csv {
        file,
        line: 1,
        message: message.into(),
    }
}

/// A CSV reader of `input` that trims every cell.
fn reader<R: Read>(input: R) -> csv::Reader<R> {
    csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .buffer_capacity(64 * 1024)
        .from_reader(input)
}

/// Where `samples.csv` keeps each field: the id, the pressures `p<k>` by chamber, and gravity.
struct SampleColumns {
    id: usize,
    pressure: BTreeMap<usize, usize>,
    gravity: Option<[usize; 3]>,
}

impl SampleColumns {
    /// The columns of the header `id,p0,p1,…,gx,gy,gz`: pressures without gaps, all three
    /// gravity columns or none, nothing else.
    fn from_header(header: &csv::StringRecord) -> Result<SampleColumns, DatasetError> {
        let mut id = None;
        let mut pressure = BTreeMap::new();
        let mut g = [None; 3];
        for (c, name) in header.iter().enumerate() {
            match name {
                "id" => id = Some(c),
                "gx" => g[0] = Some(c),
                "gy" => g[1] = Some(c),
                "gz" => g[2] = Some(c),
                _ => match name.strip_prefix('p').and_then(|k| k.parse::<usize>().ok()) {
                    Some(k) => {
                        pressure.insert(k, c);
                    }
                    None => return Err(header_error(
                        "samples.csv",
                        format!("unknown column {name:?}; the columns are id, p0, p1, … (pressures in Pa) and gx, gy, gz (gravity in m/s²)"),
                    )),
                },
            }
        }
        let id = id.ok_or_else(|| {
            header_error(
                "samples.csv",
                "the header has no id column (expected id,p0,p1,p2,gx,gy,gz)",
            )
        })?;
        if pressure.keys().enumerate().any(|(j, &k)| j != k) {
            return Err(header_error(
                "samples.csv",
                "pressure columns must be p0, p1, … without gaps",
            ));
        }
        let gravity = match g {
            [Some(a), Some(b), Some(c)] => Some([a, b, c]),
            [None, None, None] => None,
            _ => {
                return Err(header_error(
                    "samples.csv",
                    "give all three gravity columns gx, gy, gz or none",
                ))
            }
        };
        Ok(SampleColumns {
            id,
            pressure,
            gravity,
        })
    }
}

/// A sample of `samples.csv` while its points are read.
struct Pending {
    /// Its row's position among the rows of `samples.csv` (0-based).
    index: usize,
    sample: Sample,
    /// The first fault found in its rows; it rejects the sample.
    error: Option<String>,
    /// Points by segment (0 without a `segment` column), then path, then index; `None` a
    /// missing marker.
    parts: BTreeMap<usize, Part>,
}

/// The rows of one segment of a sample (the whole sample without a `segment` column).
#[derive(Default)]
struct Part {
    paths: BTreeMap<usize, Points>,
    backbone: Points,
}

/// What the rows say about one point: no row yet, a missing marker (a row with empty x, y, z),
/// or a point. As large as the `Option<Point3>` it becomes, so that a path turns into its
/// sample's path in place.
#[derive(Clone, Copy)]
enum Slot {
    Absent,
    Missing,
    Point(Point3),
}

/// The points of one path (or backbone) by index, as the rows give them.
#[derive(Default)]
struct Points(Vec<Slot>);

impl Points {
    /// Room for `n` points (the length of the paths seen so far).
    fn with_capacity(n: usize) -> Points {
        Points(Vec::with_capacity(n))
    }

    /// Records point `i`; false when a row gave it before.
    fn insert(&mut self, i: usize, value: Option<Point3>) -> bool {
        if i >= self.0.len() {
            self.0.resize(i + 1, Slot::Absent);
        }
        if !matches!(self.0[i], Slot::Absent) {
            return false;
        }
        self.0[i] = value.map_or(Slot::Missing, Slot::Point);
        true
    }

    fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The points `0..n`; absent rows (and points past the last row) are missing markers.
    fn into_path(self, n: usize) -> Vec<Option<Point3>> {
        let mut v = self.0;
        v.resize(n, Slot::Absent);
        let mut path: Vec<Option<Point3>> = v
            .into_iter()
            .map(|s| match s {
                Slot::Point(p) => Some(p),
                Slot::Absent | Slot::Missing => None,
            })
            .collect();
        path.shrink_to_fit();
        path
    }
}

/// The samples of `samples.csv` by id, and the rows rejected so far.
struct SampleTable {
    pending: Vec<Pending>,
    by_id: HashMap<String, usize>,
    rejected: Vec<RejectedSample>,
    /// The most points a path had so far (room reserved for each new path).
    typical_points: usize,
}

/// Pass 1: the rows of `samples.csv`. A repeated id rejects its later row; a cell that is not a
/// finite number rejects its sample (after its points are read, so the whole sample is named).
fn read_samples(input: impl Read) -> Result<SampleTable, DatasetError> {
    let mut reader = reader(input);
    let header = reader
        .headers()
        .map_err(|e| csv_error("samples.csv", &e))?
        .clone();
    let cols = SampleColumns::from_header(&header)?;
    let mut table = SampleTable {
        pending: Vec::new(),
        by_id: HashMap::new(),
        rejected: Vec::new(),
        typical_points: 0,
    };
    for (j, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| csv_error("samples.csv", &e))?;
        let line = rec.position().map_or(j as u64 + 2, |p| p.line());
        let id = rec.get(cols.id).unwrap_or("").to_string();
        if id.is_empty() {
            return Err(DatasetError::Csv {
                file: "samples.csv",
                line,
                message: "the id is empty".into(),
            });
        }
        let mut error = None;
        let mut num = |c: usize, what: &str| -> f64 {
            let cell = rec.get(c).unwrap_or("");
            match cell.parse::<f64>() {
                Ok(v) if v.is_finite() => v,
                _ => {
                    error.get_or_insert(format!(
                        "samples.csv line {line}: {what} is {cell:?}, not a finite number"
                    ));
                    0.0
                }
            }
        };
        let pressure: Vec<f64> = cols
            .pressure
            .iter()
            .map(|(k, &c)| num(c, &format!("p{k}")))
            .collect();
        let gravity = match cols.gravity {
            Some([a, b, c]) => Vector3::new(num(a, "gx"), num(b, "gy"), num(c, "gz")),
            None => Vector3::zeros(),
        };
        if table.by_id.contains_key(&id) {
            table.rejected.push(RejectedSample {
                index: j,
                id: Some(id),
                reason: format!(
                    "samples.csv line {line}: id is used by an earlier row; ids must be unique"
                ),
            });
            continue;
        }
        table.by_id.insert(id.clone(), table.pending.len());
        table.pending.push(Pending {
            index: j,
            sample: Sample {
                id,
                pressure,
                inputs: Vec::new(),
                gravity,
                paths: Vec::new(),
                backbone: None,
                tip_frame: None,
                segments: Vec::new(),
            },
            error,
            parts: BTreeMap::new(),
        });
    }
    Ok(table)
}

/// Pass 2: every row of `points.csv` into its sample. An id that `samples.csv` does not list
/// refuses the file (the first such id, at its first line).
fn read_points(input: impl Read, table: &mut SampleTable) -> Result<bool, DatasetError> {
    let mut reader = reader(input);
    let header = reader
        .headers()
        .map_err(|e| csv_error("points.csv", &e))?
        .clone();
    let col = |name: &str| {
        header.iter().position(|h| h == name).ok_or_else(|| {
            header_error(
                "points.csv",
                format!("the header has no {name} column (expected id,path,point,x,y,z)"),
            )
        })
    };
    let cols = [
        col("id")?,
        col("path")?,
        col("point")?,
        col("x")?,
        col("y")?,
        col("z")?,
    ];
    // A robot's points say which segment they belong to.
    let segment = header.iter().position(|h| h == "segment");
    let mut orphans: BTreeMap<String, u64> = BTreeMap::new();
    // One record, reused for every row: no allocation per row.
    let mut rec = csv::StringRecord::new();
    for j in 0.. {
        if !reader
            .read_record(&mut rec)
            .map_err(|e| csv_error("points.csv", &e))?
        {
            break;
        }
        let line = rec.position().map_or(j as u64 + 2, |p| p.line());
        let cells: [&str; 6] = cols.map(|c| rec.get(c).unwrap_or(""));
        let Some(&slot) = table.by_id.get(cells[0]) else {
            orphans.entry(cells[0].to_string()).or_insert(line);
            continue;
        };
        let p = &mut table.pending[slot];
        if p.error.is_none() {
            let seg = segment.map(|c| rec.get(c).unwrap_or(""));
            match p.add_point(seg, &cells, line, table.typical_points) {
                // Later paths get room for as many points as the longest so far (bounded: one
                // far index must not reserve room in every later path; longer paths grow).
                Ok(n) => table.typical_points = table.typical_points.max(n.min(1024)),
                Err(e) => p.error = Some(e),
            }
        }
    }
    match orphans.into_iter().next() {
        Some((id, line)) => Err(DatasetError::Csv {
            file: "points.csv",
            line,
            message: format!("id {id:?} is not listed in samples.csv"),
        }),
        None => Ok(segment.is_some()),
    }
}

/// The coordinates of a point row (`x`, `y`, `z`): all empty is a missing marker (`None`).
fn coordinates(xyz: [&str; 3], line: u64) -> Result<Option<Point3>, String> {
    if xyz.iter().all(|c| c.is_empty()) {
        return Ok(None);
    }
    let mut c = [0.0; 3];
    for (a, name) in ["x", "y", "z"].iter().enumerate() {
        match xyz[a].parse::<f64>() {
            Ok(v) if v.is_finite() && v.abs() <= MAX_COORDINATE => c[a] = v,
            _ => {
                return Err(format!(
                    "points.csv line {line}: {name} is {:?}, not a finite coordinate in metres of at most {MAX_COORDINATE} m in magnitude (millimetres? divide by 1000; leave x, y and z all empty for a missing marker)",
                    xyz[a]
                ))
            }
        }
    }
    Ok(Some(Point3::new(c[0], c[1], c[2])))
}

impl Pending {
    /// Adds the point row `cells` (`id,path,point,x,y,z`) of `line` (a new path gets room for
    /// `typical` points) and returns the length of its path so far, or says what is wrong.
    fn add_point(
        &mut self,
        segment: Option<&str>,
        cells: &[&str; 6],
        line: u64,
        typical: usize,
    ) -> Result<usize, String> {
        let segment = match segment {
            None => 0,
            Some(s) => match s.parse::<usize>() {
                Ok(k) if k < super::MAX_SEGMENTS => k,
                _ => {
                    return Err(format!(
                        "points.csv line {line}: segment is {s:?}; it must be a segment number \
                         0, 1, … (base first, fewer than {})",
                        super::MAX_SEGMENTS
                    ))
                }
            },
        };
        let part = self.parts.entry(segment).or_default();
        let path = match cells[1] {
            "backbone" => None,
            s => match s.parse::<usize>() {
                Ok(k) if k < MAX_PATHS => Some(k),
                _ => return Err(format!(
                    "points.csv line {line}: path is {s:?}; it must be a path number 0, 1, 2, … (fewer than {MAX_PATHS}) or \"backbone\""
                )),
            },
        };
        let Some(point) = cells[2].parse::<usize>().ok().filter(|&i| i <= MAX_INDEX) else {
            return Err(format!(
                "points.csv line {line}: point is {:?}; it must be a 0-based index (0 at the base, at most {MAX_INDEX})",
                cells[2]
            ));
        };
        let value = coordinates([cells[3], cells[4], cells[5]], line)?;
        let target = match path {
            Some(k) => part
                .paths
                .entry(k)
                .or_insert_with(|| Points::with_capacity(typical)),
            None => &mut part.backbone,
        };
        if !target.insert(point, value) {
            return Err(format!(
                "points.csv line {line}: a second row for {}path {}, point {point}",
                if self.parts.len() > 1 || segment > 0 {
                    format!("segment {segment}, ")
                } else {
                    String::new()
                },
                cells[1]
            ));
        }
        Ok(target.0.len())
    }

    /// Pass 3: the sample with its paths (absent rows are missing markers) and backbone — per
    /// segment for a robot (`robot`: the file has a `segment` column) — or why it is rejected.
    fn assemble(self, robot: bool) -> Result<Sample, RejectedSample> {
        let Pending {
            index,
            mut sample,
            error,
            parts,
        } = self;
        let id = sample.id.clone();
        let reject = |reason: String| RejectedSample {
            index,
            id: Some(id.clone()),
            reason,
        };
        if let Some(e) = error {
            return Err(reject(e));
        }
        if parts.is_empty() {
            return Err(reject("points.csv has no points for this sample".into()));
        }
        if !robot {
            let part = parts.into_values().next().unwrap_or_default();
            let (paths, backbone) = part.assemble().map_err(reject)?;
            check_geometry(&paths, &backbone).map_err(reject)?;
            sample.paths = paths;
            sample.backbone = backbone;
            return Ok(sample);
        }
        let count = parts.keys().next_back().map_or(0, |&k| k + 1);
        if let Some(k) = (0..count).find(|k| !parts.contains_key(k)) {
            return Err(reject(format!(
                "points.csv has rows for segment {} but none for segment {k}; segments are \
                 numbered 0, 1, … base first, without gaps",
                count - 1
            )));
        }
        for (k, part) in parts.into_values().enumerate() {
            let at = |e: String| reject(format!("segment {k}: {e}"));
            let (paths, backbone) = part.assemble().map_err(at)?;
            check_geometry(&paths, &backbone).map_err(at)?;
            sample.segments.push(super::Segment {
                paths,
                backbone,
                ..Default::default()
            });
        }
        Ok(sample)
    }
}

/// The paths and the backbone of a part's rows.
type Geometry = (Vec<Vec<Option<Point3>>>, Option<Vec<Point3>>);

impl Part {
    /// The part's paths (absent rows are missing markers) and backbone, or why they are unusable.
    fn assemble(self) -> Result<Geometry, String> {
        let Part { paths, backbone } = self;
        let n = paths.values().map(|p| p.0.len()).max().unwrap_or(0);
        let k = paths.keys().next_back().map_or(0, |&m| m + 1);
        let mut by_number = paths.into_iter().peekable();
        let paths = (0..k)
            .map(|kk| match by_number.next_if(|(number, _)| *number == kk) {
                Some((_, points)) => points.into_path(n),
                // A path number with no rows: all missing markers.
                None => vec![None; n],
            })
            .collect();
        let backbone = if backbone.is_empty() {
            None
        } else {
            if matches!(backbone.0.last(), Some(Slot::Missing)) {
                return Err(
                    "the backbone's tip point is a missing marker; the tip is needed".into(),
                );
            }
            // Interior missing backbone markers (and absent rows) are left out of the backbone.
            Some(
                backbone
                    .0
                    .into_iter()
                    .filter_map(|s| match s {
                        Slot::Point(p) => Some(p),
                        Slot::Absent | Slot::Missing => None,
                    })
                    .collect(),
            )
        };
        Ok((paths, backbone))
    }
}
