//! IK targets and results as CSV: the targets file `softkin ik --targets` reads, and the
//! results table `softkin ik --output FILE.csv` writes.

use crate::{IkOutcome, IkRequest, IkTarget};

/// The targets of a CSV file: a header naming x, y, z (and optionally tx, ty, tz, id) in any
/// order, then one target per row. A malformed row becomes an error naming its line; a bad
/// header fails the whole file. Normals (nx, ny, nz) get [`crate::DEFAULT_NORMAL_WEIGHT`]
/// (see [`targets_from_csv_weighted`]).
pub fn targets_from_csv(text: &str, file: &str, weight: f64) -> Result<Vec<IkRequest>, String> {
    targets_from_csv_weighted(text, file, weight, crate::DEFAULT_NORMAL_WEIGHT)
}

/// [`targets_from_csv`] with the normals' weight: columns nx, ny, nz (all three, with a
/// tangent) give each target's tip normal.
pub fn targets_from_csv_weighted(
    text: &str,
    file: &str,
    weight: f64,
    normal_weight: f64,
) -> Result<Vec<IkRequest>, String> {
    // A spreadsheet's UTF-8 byte-order mark is not part of the first column's name, and its
    // CRLF line ends become LF (the reader's line count is off by one per CRLF line otherwise).
    let text = text
        .strip_prefix('\u{feff}')
        .unwrap_or(text)
        .replace("\r\n", "\n");
    let mut records = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes())
        .into_records()
        // Comment lines (`#` first) are skipped here rather than by the reader, which would
        // leave them out of its line count.
        .filter(|r| {
            !r.as_ref()
                .is_ok_and(|r| r.get(0).is_some_and(|f| f.starts_with('#')))
        });
    let line_of = |r: &csv::StringRecord| r.position().map_or(0, |p| p.line() as usize);
    let header = match records.next() {
        None => {
            return Err(format!(
                "{file}: empty file; expected a header x,y,z (and optionally tx,ty,tz)"
            ))
        }
        Some(Err(e)) => return Err(format!("{file}: the header cannot be read: {e}")),
        Some(Ok(h)) => h,
    };
    let hline = line_of(&header);
    let cols: Vec<String> = header.iter().map(str::to_ascii_lowercase).collect();
    let (position, tangent, normal, id) = target_columns(&cols, file, hline)?;
    let rows: Vec<IkRequest> = records
        .map(|record| match record {
            Err(e) => IkRequest {
                line: e.position().map(|p| p.line() as usize),
                id: None,
                target: Err(format!("{file}: {e}")),
            },
            Ok(r) => {
                let line = line_of(&r);
                // Empty fields past the header's width (a trailing comma) are no fields.
                let mut fields: Vec<&str> = r.iter().collect();
                while fields.len() > cols.len() && fields.last() == Some(&"") {
                    fields.pop();
                }
                let target = parse_row(
                    &fields,
                    cols.len(),
                    [position, tangent, normal],
                    (weight, normal_weight),
                )
                .map_err(|e| format!("{file}:{line}: {e}"));
                IkRequest {
                    line: Some(line),
                    id: id.and_then(|i| fields.get(i)).map(|s| s.to_string()),
                    target,
                }
            }
        })
        .collect();
    if rows.is_empty() {
        return Err(format!("{file}: no targets after the header"));
    }
    Ok(rows)
}

/// The columns of three coordinates (x, y, z or tx, ty, tz), each `None` when absent.
type Xyz = [Option<usize>; 3];

/// The positions of the position (x, y, z), tangent (tx, ty, tz) and id columns in the header
/// `cols` (lower case, on line `hline` of `file`): x, y, z required, the tangent all or none,
/// nothing unknown or twice.
fn target_columns(
    cols: &[String],
    file: &str,
    hline: usize,
) -> Result<(Xyz, Xyz, Xyz, Option<usize>), String> {
    let find = |name: &str| cols.iter().position(|c| c == name);
    for (k, c) in cols.iter().enumerate() {
        if !["x", "y", "z", "tx", "ty", "tz", "nx", "ny", "nz", "id"].contains(&c.as_str()) {
            return Err(format!("{file}:{hline}: unknown column {c:?}; the columns are x, y, z [m], optionally tx, ty, tz, nx, ny, nz and id"));
        }
        if cols[..k].contains(c) {
            return Err(format!("{file}:{hline}: the column {c:?} appears twice"));
        }
    }
    let position = ["x", "y", "z"].map(find);
    let tangent = ["tx", "ty", "tz"].map(find);
    if position.iter().any(Option::is_none) {
        return Err(format!(
            "{file}:{hline}: the header needs columns x, y and z (metres); found {}",
            cols.join(", ")
        ));
    }
    if tangent.iter().any(Option::is_some) && tangent.iter().any(Option::is_none) {
        return Err(format!(
            "{file}:{hline}: a tangent needs all three columns tx, ty and tz"
        ));
    }
    let normal = ["nx", "ny", "nz"].map(find);
    if normal.iter().any(Option::is_some) && normal.iter().any(Option::is_none) {
        return Err(format!(
            "{file}:{hline}: a normal needs all three columns nx, ny and nz"
        ));
    }
    if normal[0].is_some() && tangent[0].is_none() {
        return Err(format!(
            "{file}:{hline}: a normal (nx, ny, nz) needs a tangent (tx, ty, tz): the two give \
             the tip frame"
        ));
    }
    let id = find("id");
    Ok((position, tangent, normal, id))
}

fn parse_row(
    fields: &[&str],
    width: usize,
    [position, tangent, normal]: [Xyz; 3],
    (weight, normal_weight): (f64, f64),
) -> std::result::Result<IkTarget, String> {
    if fields.len() != width {
        return Err(format!("{} fields, the header has {width}", fields.len()));
    }
    let number = |c: usize, name: &str| -> std::result::Result<f64, String> {
        match fields[c].parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(format!("{name} = {:?} is not a finite number", fields[c])),
        }
    };
    let p = [0, 1, 2].map(|k| number(position[k].expect("checked"), ["x", "y", "z"][k]));
    let [Ok(x), Ok(y), Ok(z)] = p else {
        return Err(p.into_iter().find_map(|r| r.err()).expect("an error"));
    };
    let mut target = IkTarget::position([x, y, z]);
    if tangent[0].is_some() {
        let t = [0, 1, 2].map(|k| number(tangent[k].expect("checked"), ["tx", "ty", "tz"][k]));
        let [Ok(tx), Ok(ty), Ok(tz)] = t else {
            return Err(t.into_iter().find_map(|r| r.err()).expect("an error"));
        };
        if tx == 0.0 && ty == 0.0 && tz == 0.0 {
            return Err("the tangent (0, 0, 0) has no direction".into());
        }
        target = target.with_tangent([tx, ty, tz], weight);
    }
    if normal[0].is_some() {
        let n = [0, 1, 2].map(|k| number(normal[k].expect("checked"), ["nx", "ny", "nz"][k]));
        let [Ok(nx), Ok(ny), Ok(nz)] = n else {
            return Err(n.into_iter().find_map(|r| r.err()).expect("an error"));
        };
        target = target.with_normal([nx, ny, nz], normal_weight);
        // Checked here so that the row's error names its line.
        target.checked().map_err(|e| e.to_string())?;
    }
    Ok(target)
}

/// The results as CSV: one row per target, in the input's order. When a target has a normal
/// or `frames` (a robot model), the columns of the normal follow (`target_nx` … `normal_z`,
/// `normal_error_deg`, `true_tangent_error_deg`, `true_normal_error_deg`).
pub fn csv_text_with(
    rows: &[IkRequest],
    outcomes: &[IkOutcome],
    names: &[String],
    frames: bool,
) -> String {
    let extended = frames
        || rows
            .iter()
            .any(|r| r.target.as_ref().is_ok_and(|t| t.normal.is_some()));
    let mut text = String::new();
    for (i, line) in csv_text(rows, outcomes, names).lines().enumerate() {
        text += line;
        if extended {
            text += ",";
            text += &if i == 0 {
                [
                    "target_nx",
                    "target_ny",
                    "target_nz",
                    "normal_x",
                    "normal_y",
                    "normal_z",
                    "normal_error_deg",
                    "true_tangent_error_deg",
                    "true_normal_error_deg",
                ]
                .join(",")
            } else {
                normal_fields(&rows[i - 1], &outcomes[i - 1])
            };
        }
        text += "\n";
    }
    text
}

/// The normal's columns of one row.
fn normal_fields(r: &IkRequest, o: &IkOutcome) -> String {
    let num = |v: f64| v.to_string();
    let blank3 = || vec![String::new(); 3];
    let mut f = match r
        .target
        .as_ref()
        .ok()
        .and_then(|t| t.checked().ok()?.normal)
    {
        Some(n) => n.map(num).to_vec(),
        None => blank3(),
    };
    match &o.solution {
        Ok(s) => {
            f.extend(s.normal.map(num));
            f.push(
                s.normal_error
                    .map(|e| num(e.to_degrees()))
                    .unwrap_or_default(),
            );
        }
        Err(_) => f.extend(vec![String::new(); 4]),
    }
    let deg = |e: Option<f64>| e.map(|e| num(e.to_degrees())).unwrap_or_default();
    match &o.verified {
        Some(Ok(t)) => {
            f.push(deg(t.tangent_error));
            f.push(deg(t.normal_error));
        }
        _ => f.extend(vec![String::new(); 2]),
    }
    f.join(",")
}

/// The results as CSV: one row per target, in the input's order.
pub fn csv_text(rows: &[IkRequest], outcomes: &[IkOutcome], names: &[String]) -> String {
    let mut head = vec![
        "line",
        "id",
        "x",
        "y",
        "z",
        "target_tx",
        "target_ty",
        "target_tz",
    ]
    .into_iter()
    .map(String::from)
    .collect::<Vec<_>>();
    head.extend(names.iter().cloned());
    head.extend(
        [
            "tip_x",
            "tip_y",
            "tip_z",
            "tangent_x",
            "tangent_y",
            "tangent_z",
            "position_error",
            "tangent_error_deg",
            "error",
            "reached",
            "at_bound",
            "iterations",
            "starts",
            "true_x",
            "true_y",
            "true_z",
            "true_position_error",
            "failure",
            "verify_failure",
        ]
        .map(String::from),
    );
    let mut out = head.join(",") + "\n";
    for (r, o) in rows.iter().zip(outcomes) {
        out += &csv_row(r, o, names);
    }
    out
}

/// One row of the CSV results: the target, the solution and its re-simulation.
fn csv_row(r: &IkRequest, o: &IkOutcome, names: &[String]) -> String {
    let num = |v: f64| v.to_string();
    let mut f: Vec<String> = vec![
        r.line.map(|l| l.to_string()).unwrap_or_default(),
        csv_field(r.id.as_deref().unwrap_or_default()),
    ];
    match &r.target {
        Ok(t) => {
            f.extend(t.position.map(num));
            match t.tangent {
                Some(tangent) => f.extend(tangent.map(num)),
                None => f.extend(std::iter::repeat_n(String::new(), 3)),
            }
        }
        Err(_) => f.extend(std::iter::repeat_n(String::new(), 6)),
    }
    let (mut failure, mut verify_failure) = (String::new(), String::new());
    match &o.solution {
        Ok(s) => {
            f.extend(s.actuation.iter().map(|&v| num(v)));
            f.extend(s.position.map(num));
            f.extend(s.tangent.map(num));
            f.push(num(s.position_error));
            f.push(
                s.tangent_error
                    .map(|e| num(e.to_degrees()))
                    .unwrap_or_default(),
            );
            f.push(num(s.error));
            f.push(s.reached.to_string());
            // The names of the inputs at a bound, `;`-separated (a CSV field of its own).
            let at: Vec<&str> = s.at_bound.iter().map(|&j| names[j].as_str()).collect();
            f.push(at.join(";"));
            f.push(s.iterations.to_string());
            f.push(s.starts.to_string());
        }
        Err(e) => {
            f.extend(std::iter::repeat_n(String::new(), names.len() + 9));
            f.push("false".into());
            f.extend(std::iter::repeat_n(String::new(), 3));
            failure = e.clone();
        }
    }
    match &o.verified {
        Some(Ok(t)) => {
            f.extend(t.position.map(num));
            f.push(num(t.position_error));
        }
        Some(Err(e)) => {
            f.extend(std::iter::repeat_n(String::new(), 4));
            verify_failure = e.clone();
        }
        None => f.extend(std::iter::repeat_n(String::new(), 4)),
    }
    f.push(csv_field(&failure));
    f.push(csv_field(&verify_failure));
    f.join(",") + "\n"
}

/// A CSV field, quoted when it holds a comma or a quote.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}
