//! Readers of CalculiX's result files: the `.dat` `*NODE PRINT` tables, the `.sta` increment
//! summary and the `.frd` result file (fixed-width). Malformed input gives
//! [`FeaError::Parse`] naming the line, never a panic.

use std::collections::BTreeMap;

use crate::error::FeaError;

/// One `*NODE PRINT` table of the `.dat` file: displacements of a node set at one time.
#[derive(Debug, Clone, PartialEq)]
pub struct DatTable {
    /// The node set (upper case, as CalculiX prints it, e.g. `PATH0`).
    pub set: String,
    /// The time CalculiX prints with the table.
    pub time: f64,
    /// `(node id, [ux, uy, uz])` `[m]` in file order.
    pub values: Vec<(u32, [f64; 3])>,
}

/// Parse the displacement tables of a `.dat` file (`displacements (vx,vy,vz) for set NAME and
/// time T` followed by `node ux uy uz` rows). Other tables are skipped. `file` names the file
/// in errors.
pub fn parse_dat(text: &str, file: &str) -> Result<Vec<DatTable>, FeaError> {
    let mut tables: Vec<DatTable> = Vec::new();
    let mut in_disp = false;
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        if let Some(rest) = line.strip_prefix("displacements (vx,vy,vz) for set ") {
            let (set, time) = rest.split_once(" and time").ok_or_else(|| {
                FeaError::parse(file, line_no, "displacement table header without a time")
            })?;
            let time: f64 = time.trim().parse().map_err(|_| {
                FeaError::parse(
                    file,
                    line_no,
                    format!("time `{}` is not a number", time.trim()),
                )
            })?;
            if !time.is_finite() {
                return Err(FeaError::parse(file, line_no, "time is not finite"));
            }
            tables.push(DatTable {
                set: set.trim().to_owned(),
                time,
                values: Vec::new(),
            });
            in_disp = true;
            continue;
        }
        let first = line.split_whitespace().next().unwrap_or("");
        if first.parse::<u32>().is_err() {
            // The header of some other table (stresses, forces, …).
            in_disp = false;
            continue;
        }
        if !in_disp {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() != 4 {
            return Err(FeaError::parse(
                file,
                line_no,
                format!(
                    "a displacement row needs a node and 3 numbers, found {} fields",
                    f.len()
                ),
            ));
        }
        let id: u32 = f[0]
            .parse()
            .map_err(|_| FeaError::parse(file, line_no, "bad node id"))?;
        let mut u = [0.0; 3];
        for (k, v) in u.iter_mut().enumerate() {
            let x: f64 = f[k + 1].parse().map_err(|_| {
                FeaError::parse(file, line_no, format!("`{}` is not a number", f[k + 1]))
            })?;
            if !x.is_finite() {
                return Err(FeaError::parse(file, line_no, "displacement is not finite"));
            }
            *v = x;
        }
        if let Some(t) = tables.last_mut() {
            t.values.push((id, u));
        }
    }
    Ok(tables)
}

/// One row of the `.sta` file: an increment attempt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaRow {
    /// Step number (1-based).
    pub step: u32,
    /// Increment number within the step.
    pub increment: u32,
    /// Whether the attempt converged (no `U` mark).
    pub converged: bool,
    /// Newton iterations of the attempt.
    pub iterations: u32,
    /// Total time at the end of the attempt.
    pub total_time: f64,
    /// Step time at the end of the attempt.
    pub step_time: f64,
    /// The increment's size.
    pub increment_size: f64,
}

/// Parse the `.sta` summary (`STEP INC ATT ITRS TOT TIME STEP TIME INC TIME`). A `U` after the
/// attempt number marks an attempt that did not converge.
pub fn parse_sta(text: &str, file: &str) -> Result<Vec<StaRow>, FeaError> {
    let mut rows = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let f: Vec<&str> = raw.split_whitespace().collect();
        if f.is_empty() || f[0].parse::<u32>().is_err() {
            continue; // headers
        }
        if f.len() != 7 {
            return Err(FeaError::parse(
                file,
                line_no,
                format!("an increment row needs 7 fields, found {}", f.len()),
            ));
        }
        let int = |s: &str| {
            s.parse::<u32>()
                .map_err(|_| FeaError::parse(file, line_no, format!("`{s}` is not an integer")))
        };
        let real = |s: &str| {
            s.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| FeaError::parse(file, line_no, format!("`{s}` is not a number")))
        };
        let converged = !f[2].ends_with('U');
        rows.push(StaRow {
            step: int(f[0])?,
            increment: int(f[1])?,
            converged,
            iterations: int(f[3])?,
            total_time: real(f[4])?,
            step_time: real(f[5])?,
            increment_size: real(f[6])?,
        });
        int(f[2].trim_end_matches('U'))?;
    }
    Ok(rows)
}

/// How far a running ccx has got, from its `.sta` file (for a progress display while a case
/// solves).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveProgress {
    /// The step of the last attempt (1-based; a gravity-then-pressure case has two).
    pub step: u32,
    /// The step time of the last converged increment of that step: the fraction of the step's
    /// load reached, in [0, 1].
    pub fraction: f64,
    /// Converged increments, all steps.
    pub increments: usize,
    /// Attempts that did not converge and were cut back, all steps.
    pub cutbacks: usize,
}

impl SolveProgress {
    /// Read from the complete lines of `.sta` text that ccx may still be writing; `None` before
    /// its first increment row (or when the text is not a `.sta` file).
    pub fn from_sta(text: &str) -> Option<SolveProgress> {
        // The last line may be half written: only lines that end in a newline count.
        let complete = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
        let rows = parse_sta(complete, "job.sta").ok()?;
        let last = rows.last()?;
        let fraction = rows
            .iter()
            .rev()
            .take_while(|r| r.step == last.step)
            .find(|r| r.converged)
            .map_or(0.0, |r| r.step_time.clamp(0.0, 1.0));
        let increments = rows.iter().filter(|r| r.converged).count();
        Some(SolveProgress {
            step: last.step,
            fraction,
            increments,
            cutbacks: rows.len() - increments,
        })
    }
}

/// The largest displacement increment `[m]` of each converged increment, in order, from ccx's
/// console output (the value of the last `largest increment of disp=` line before each
/// `convergence` line). Pair them with the converged rows of the `.sta` file (same order) to
/// get the tangent compliance along the ramp.
pub fn converged_displacement_increments(log: &str) -> Vec<f64> {
    let mut out = Vec::new();
    let mut last = None;
    for line in log.lines() {
        let t = line.trim();
        if let Some(v) = t.strip_prefix("largest increment of disp=") {
            last = v.trim().parse::<f64>().ok().filter(|x| x.is_finite());
        } else if t.starts_with("convergence") {
            if let Some(v) = last.take() {
                out.push(v);
            }
        }
    }
    out
}

/// One nodal result block of an `.frd` file (`  100C` … `-3`).
#[derive(Debug, Clone, PartialEq)]
pub struct FrdBlock {
    /// The result name (`DISP`, `STRESS`, …).
    pub name: String,
    /// The block's time value (the step's time as CalculiX writes it).
    pub time: f64,
    /// The result-set counter CalculiX writes in the header (NUMSTP: 1, 2, … over the file).
    pub step: u32,
    /// Component names (`D1`, `D2`, `D3` for `DISP`), without the `ALL` pseudo-component.
    pub components: Vec<String>,
    /// Node id → component values.
    pub values: BTreeMap<u32, Vec<f64>>,
}

/// A parsed `.frd` file: the node coordinates and the nodal result blocks (elements are
/// skipped).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Frd {
    /// Node id → undeformed coordinates (as written: 6 significant digits in the usual format).
    pub nodes: BTreeMap<u32, [f64; 3]>,
    /// The result blocks in file order.
    pub blocks: Vec<FrdBlock>,
}

impl Frd {
    /// The `DISP` blocks in file order.
    pub fn displacements(&self) -> impl Iterator<Item = &FrdBlock> {
        self.blocks.iter().filter(|b| b.name == "DISP")
    }
}

/// Slice `line[a..b]` by bytes, `None` when the line is too short or the cut is not on a
/// character boundary.
fn cols(line: &str, a: usize, b: usize) -> Option<&str> {
    line.get(a..b.min(line.len())).filter(|s| !s.is_empty())
}

/// Parse an `.frd` file (ASCII, short or long node format). Numbers run together (`1.7E-02-4.2E-18`):
/// values are read by column — node records are ` -1`, the id in columns 4–13 (long format,
/// I10) or 4–8 (short, I5), then one E12.5 field per value. `file` names the file in errors.
///
/// ```
/// let text = [
///     "    2C                             1                                     1",
///     " -1         1 1.00000E-01 2.00000E-01 3.00000E-01",
///     " -3",
///     "  100CL  101 1.00000E+00           1                     0    1           1",
///     " -4  DISP        4    1",
///     " -5  D1          1    2    1    0",
///     " -5  D2          1    2    2    0",
///     " -5  D3          1    2    3    0",
///     " -5  ALL         1    2    0    0    1ALL",
///     " -1         1 1.00000E-03-2.00000E-03 0.00000E+00",
///     " -3",
///     " 9999",
/// ]
/// .join("\n");
/// let frd = softkin_fea::parse_frd(&text, "t.frd")?;
/// assert_eq!(frd.nodes[&1], [0.1, 0.2, 0.3]);
/// assert_eq!(frd.blocks[0].values[&1], vec![1e-3, -2e-3, 0.0]);
/// # Ok::<(), softkin_fea::FeaError>(())
/// ```
pub fn parse_frd(text: &str, file: &str) -> Result<Frd, FeaError> {
    let mut reader = FrdReader::new(file);
    for (i, line) in text.lines().enumerate() {
        reader.record(line, i + 1)?;
        if reader.ended {
            break;
        }
    }
    reader.finish()
}

/// Where the `.frd` reader is: between blocks, or inside one.
#[derive(PartialEq)]
enum FrdState {
    Top,
    Nodes,
    Elements,
    Result,
}

/// What [`parse_frd`] has read so far, record by record.
struct FrdReader<'a> {
    file: &'a str,
    frd: Frd,
    state: FrdState,
    /// Width of the node id in a record: 10 (long format) or 5 (short).
    id_width: usize,
    /// Whether the end record `9999` was read.
    ended: bool,
    /// The result block being read.
    current: Option<FrdBlock>,
    /// The node count the node block's header announces.
    expected_nodes: Option<usize>,
}

impl<'a> FrdReader<'a> {
    /// A reader of `file` before its first record.
    fn new(file: &'a str) -> FrdReader<'a> {
        FrdReader {
            file,
            frd: Frd::default(),
            state: FrdState::Top,
            id_width: 10,
            ended: false,
            current: None,
            expected_nodes: None,
        }
    }

    /// A parse error at `line` of the file.
    fn err(&self, line: usize, msg: String) -> FeaError {
        FeaError::parse(self.file, line, msg)
    }

    /// Read one record (line).
    fn record(&mut self, line: &str, line_no: usize) -> Result<(), FeaError> {
        let key = cols(line, 0, 6).unwrap_or("").trim_start();
        match self.state {
            FrdState::Top => self.top(key, line, line_no),
            FrdState::Nodes => self.node(key, line, line_no),
            FrdState::Elements => self.element(key, line_no),
            FrdState::Result => self.result(key, line, line_no),
        }
    }

    /// A record between blocks: a block header or the end record.
    fn top(&mut self, key: &str, line: &str, line_no: usize) -> Result<(), FeaError> {
        if key.starts_with("9999") {
            self.ended = true;
        } else if key.starts_with("2C") {
            let n = cols(line, 6, 36).unwrap_or("").trim();
            self.expected_nodes = n.parse().ok();
            let fmt = cols(line, 36, line.len()).unwrap_or("").trim();
            self.id_width = if fmt.ends_with('0') { 5 } else { 10 };
            self.state = FrdState::Nodes;
        } else if key.starts_with("3C") {
            self.state = FrdState::Elements;
        } else if key.starts_with("100C") {
            self.current = Some(result_header(line, line_no, self.file)?);
            self.state = FrdState::Result;
        } else if key.starts_with("-1") || key.starts_with("-4") || key.starts_with("-5") {
            return Err(self.err(line_no, format!("record `{key}` outside a block")));
        }
        Ok(())
    }

    /// A record of the node block: a node's coordinates, or the block's end.
    fn node(&mut self, key: &str, line: &str, line_no: usize) -> Result<(), FeaError> {
        if key.starts_with("-3") {
            if let Some(n) = self.expected_nodes {
                if n != self.frd.nodes.len() {
                    return Err(self.err(
                        line_no,
                        format!(
                            "node block announces {n} nodes but holds {}",
                            self.frd.nodes.len()
                        ),
                    ));
                }
            }
            self.state = FrdState::Top;
        } else if key.starts_with("-1") {
            let (id, v) = read_values(line, line_no, self.id_width, 3, self.file)?;
            self.frd.nodes.insert(id, [v[0], v[1], v[2]]);
        } else {
            return Err(self.err(
                line_no,
                format!("unexpected record `{key}` in the node block"),
            ));
        }
        Ok(())
    }

    /// A record of the element block (skipped), or the block's end.
    fn element(&mut self, key: &str, line_no: usize) -> Result<(), FeaError> {
        if key.starts_with("-3") {
            self.state = FrdState::Top;
        } else if !(key.starts_with("-1") || key.starts_with("-2")) {
            return Err(self.err(
                line_no,
                format!("unexpected record `{key}` in the element block"),
            ));
        }
        Ok(())
    }

    /// A record of a result block: its name, a component, a node's values, or the block's end.
    fn result(&mut self, key: &str, line: &str, line_no: usize) -> Result<(), FeaError> {
        let (file, id_width) = (self.file, self.id_width);
        let Some(block) = self.current.as_mut() else {
            return Err(self.err(line_no, "result record outside a block".into()));
        };
        if key.starts_with("-4") {
            block.name = cols(line, 5, 13).unwrap_or("").trim().to_owned();
        } else if key.starts_with("-5") {
            let name = cols(line, 5, 13).unwrap_or("").trim().to_owned();
            if name != "ALL" {
                block.components.push(name);
            }
        } else if key.starts_with("-1") {
            if block.components.is_empty() {
                return Err(FeaError::parse(
                    file,
                    line_no,
                    "values before the component records (-5)",
                ));
            }
            let n = block.components.len();
            let (id, v) = read_values(line, line_no, id_width, n, file)?;
            block.values.insert(id, v);
        } else if key.starts_with("-2") {
            // Continuation of a long record (more than 6 components): not used for DISP.
        } else if key.starts_with("-3") {
            if let Some(b) = self.current.take() {
                self.frd.blocks.push(b);
            }
            self.state = FrdState::Top;
        } else {
            return Err(self.err(
                line_no,
                format!("unexpected record `{key}` in a result block"),
            ));
        }
        Ok(())
    }

    /// Check that the file ended where it may and return what it holds.
    fn finish(self) -> Result<Frd, FeaError> {
        if self.state != FrdState::Top {
            return Err(self.err(0, "the file ends inside a block (truncated?)".into()));
        }
        if !self.ended {
            return Err(self.err(0, "no end record `9999` (truncated?)".into()));
        }
        if self.frd.nodes.is_empty() {
            return Err(self.err(0, "no node block (`    2C`)".into()));
        }
        Ok(self.frd)
    }
}

/// An empty result block from its `  100C` header: the time (columns 13–24) and the step
/// counter (columns 59–63, 0 when absent).
fn result_header(line: &str, line_no: usize, file: &str) -> Result<FrdBlock, FeaError> {
    let time_s = cols(line, 12, 24).unwrap_or("").trim();
    let time: f64 = time_s.parse().map_err(|_| {
        FeaError::parse(
            file,
            line_no,
            format!("block time `{time_s}` (columns 13–24) is not a number"),
        )
    })?;
    let step = cols(line, 58, 63)
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(0);
    Ok(FrdBlock {
        name: String::new(),
        time,
        step,
        components: Vec::new(),
        values: BTreeMap::new(),
    })
}

/// A `-1` record's node id (`id_width` columns from column 4) and its `n` E12.5 values.
fn read_values(
    line: &str,
    line_no: usize,
    id_width: usize,
    n: usize,
    file: &str,
) -> Result<(u32, Vec<f64>), FeaError> {
    let err = |msg: String| FeaError::parse(file, line_no, msg);
    let id_str = cols(line, 3, 3 + id_width)
        .ok_or_else(|| err("record too short for the node id".into()))?;
    let id: u32 = id_str
        .trim()
        .parse()
        .map_err(|_| err(format!("node id `{}` is not an integer", id_str.trim())))?;
    let mut v = Vec::with_capacity(n);
    for k in 0..n {
        let a = 3 + id_width + 12 * k;
        let s = cols(line, a, a + 12).ok_or_else(|| {
            err(format!(
                "record ends before value {} (columns {}–{})",
                k + 1,
                a + 1,
                a + 12
            ))
        })?;
        let x: f64 = s.trim().parse().map_err(|_| {
            err(format!(
                "`{}` (columns {}–{}) is not a number",
                s.trim(),
                a + 1,
                a + 12
            ))
        })?;
        if !x.is_finite() {
            return Err(err(format!("`{}` is not finite", s.trim())));
        }
        v.push(x);
    }
    Ok((id, v))
}
