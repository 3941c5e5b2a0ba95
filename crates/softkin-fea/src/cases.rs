//! Load cases for a campaign: a seeded Latin hypercube, or a CSV file.

use crate::deck::LoadCase;
use crate::error::FeaError;

/// `n` cases from a seeded Latin hypercube over the chamber pressures `[Pa]` (one range
/// `(low, high)` per chamber), all with the same gravity `[m/s²]`
/// ([`softkin_sim::latin_hypercube`]: one case per stratum in every dimension).
///
/// ```
/// let c = softkin_fea::latin_hypercube_cases(4, &[(0.0, 2e4); 3], [0.0; 3], 7)?;
/// assert_eq!(c.len(), 4);
/// assert!(c.iter().all(|c| c.pressure.iter().all(|&p| (0.0..=2e4).contains(&p))));
/// # Ok::<(), softkin_fea::FeaError>(())
/// ```
pub fn latin_hypercube_cases(
    n: usize,
    ranges: &[(f64, f64)],
    gravity: [f64; 3],
    seed: u64,
) -> Result<Vec<LoadCase>, FeaError> {
    if n == 0 {
        return Err(FeaError::invalid(
            "cases",
            "0 cases asked for; give at least 1",
        ));
    }
    for (i, &(lo, hi)) in ranges.iter().enumerate() {
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(FeaError::invalid(
                format!("pressure_range[{i}]"),
                format!("({lo}, {hi}) must be finite with low <= high (Pa)"),
            ));
        }
    }
    Ok(softkin_sim::latin_hypercube(n, ranges, seed)
        .into_iter()
        .map(|pressure| LoadCase::pressures(pressure).with_gravity(gravity))
        .collect())
}

/// Parse a CSV of cases: a header naming the columns `p0, p1, …` (one per chamber, Pa) and
/// optionally `gx, gy, gz` (m/s², default `default_gravity`) and `id` (ignored: cases are
/// numbered in file order); then one case per row. Blank lines and lines starting with `#` are
/// skipped. Every error names the line and column.
///
/// ```
/// let csv = "p0,p1,p2,gy\n23000,0,0,0\n23200,23200,0,-9.81\n";
/// let c = softkin_fea::cases_from_csv(csv, "cases.csv", 3, [0.0; 3])?;
/// assert_eq!(c[1].pressure, vec![23200.0, 23200.0, 0.0]);
/// assert_eq!(c[1].gravity, [0.0, -9.81, 0.0]);
/// # Ok::<(), softkin_fea::FeaError>(())
/// ```
pub fn cases_from_csv(
    text: &str,
    file: &str,
    chambers: usize,
    default_gravity: [f64; 3],
) -> Result<Vec<LoadCase>, FeaError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (hline, header) = lines
        .next()
        .ok_or_else(|| FeaError::parse(file, 0, "empty file; expected a header like p0,p1,p2"))?;
    let cols = CaseColumns::from_header(header, file, hline, chambers)?;
    let mut cases = Vec::new();
    for (line, row) in lines {
        cases.push(cols.case(row, file, line, default_gravity)?);
    }
    if cases.is_empty() {
        return Err(FeaError::parse(file, 0, "no case rows after the header"));
    }
    Ok(cases)
}

/// The columns of a case CSV: their names (lower case) and where the pressures and the
/// gravity components are.
struct CaseColumns {
    names: Vec<String>,
    pressure: Vec<usize>,
    gravity: [Option<usize>; 3],
}

impl CaseColumns {
    /// The columns of `header` (on line `hline` of `file`): `p0..p{chambers-1}` required, `gx,
    /// gy, gz` and `id` optional, nothing else.
    fn from_header(
        header: &str,
        file: &str,
        hline: usize,
        chambers: usize,
    ) -> Result<CaseColumns, FeaError> {
        let cols: Vec<String> = header
            .split(',')
            .map(|c| c.trim().trim_matches('"').to_ascii_lowercase())
            .collect();
        let find = |name: &str| cols.iter().position(|c| c == name);
        let mut p_cols = Vec::with_capacity(chambers);
        for k in 0..chambers {
            p_cols.push(find(&format!("p{k}")).ok_or_else(|| {
                FeaError::parse(
                    file,
                    hline,
                    format!(
                        "no column `p{k}`; the design has {chambers} chambers (columns p0..p{})",
                        chambers.saturating_sub(1)
                    ),
                )
            })?);
        }
        for c in &cols {
            let known = c == "id"
                || c == "gx"
                || c == "gy"
                || c == "gz"
                || c.strip_prefix('p')
                    .and_then(|k| k.parse::<usize>().ok())
                    .is_some_and(|k| k < chambers);
            if !known {
                return Err(FeaError::parse(
                    file,
                    hline,
                    format!(
                        "unknown column `{c}`; valid: id, p0..p{}, gx, gy, gz",
                        chambers.saturating_sub(1)
                    ),
                ));
            }
        }
        let gravity = [find("gx"), find("gy"), find("gz")];
        Ok(CaseColumns {
            names: cols,
            pressure: p_cols,
            gravity,
        })
    }

    /// The load case of one data `row` (line `line` of `file`).
    fn case(
        &self,
        row: &str,
        file: &str,
        line: usize,
        default_gravity: [f64; 3],
    ) -> Result<LoadCase, FeaError> {
        let cols = &self.names;
        let fields: Vec<&str> = row.split(',').map(str::trim).collect();
        if fields.len() != cols.len() {
            return Err(FeaError::parse(
                file,
                line,
                format!("{} fields, the header has {}", fields.len(), cols.len()),
            ));
        }
        let num = |c: usize| -> Result<f64, FeaError> {
            fields[c]
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    FeaError::parse(
                        file,
                        line,
                        format!(
                            "column `{}`: `{}` is not a finite number",
                            cols[c], fields[c]
                        ),
                    )
                })
        };
        let pressure = self
            .pressure
            .iter()
            .map(|&c| num(c))
            .collect::<Result<Vec<_>, _>>()?;
        let mut gravity = default_gravity;
        for (k, c) in self.gravity.iter().enumerate() {
            if let Some(c) = *c {
                gravity[k] = num(c)?;
            }
        }
        Ok(LoadCase::pressures(pressure).with_gravity(gravity))
    }
}
