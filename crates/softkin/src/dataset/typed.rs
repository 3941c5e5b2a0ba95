//! The fast reader of `softkin-dataset` JSON: samples deserialised straight into typed fields,
//! in parallel, without a `serde_json::Value` tree.
//!
//! The tree reader in the parent module stays the reference for what is accepted and for every
//! message. This reader takes only the common case: it returns `None` (the caller then reads the
//! file with the tree reader) whenever the file as a whole is unusual, and hands any one sample
//! it does not accept as it stands to the tree reader's `sample_from_json`, so that error context
//! is built only when something is wrong.

use super::{
    check_geometry, check_header, dedup, failed_cases, sample_from_json, Dataset, DatasetError,
    LoadedDataset, RejectedSample, Sample, MAX_COORDINATE,
};
use crate::frames::frame_from_column_major;
use crate::{Point3, Vector3};
use serde::Deserialize;
use serde_json::{Map, Value};
use std::borrow::Cow;

/// A point `[x, y, z]`, read as three numbers.
struct Xyz(Point3);

impl<'de> Deserialize<'de> for Xyz {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Xyz, D::Error> {
        <[f64; 3]>::deserialize(d).map(|c| Xyz(Point3::from(c)))
    }
}

/// A sample as the format writes it; `None` for a key that is absent or `null`.
#[derive(Deserialize)]
struct TypedSample<'a> {
    #[serde(default, borrow)]
    id: Option<Cow<'a, str>>,
    #[serde(default)]
    pressure: Option<Vec<f64>>,
    #[serde(default)]
    inputs: Option<Vec<f64>>,
    #[serde(default)]
    gravity: Option<Xyz>,
    #[serde(default)]
    paths: Option<Vec<Vec<Option<Xyz>>>>,
    #[serde(default)]
    backbone: Option<Vec<Xyz>>,
    #[serde(default)]
    tip_frame: Option<Vec<f64>>,
    /// A robot sample's segments: left to the tree reader, which words their checks.
    #[serde(default)]
    segments: Option<serde::de::IgnoredAny>,
}

/// Files smaller than this are read on the calling thread: no thread pool for a few samples.
const PARALLEL_FROM: usize = 1 << 20;

/// Samples parsed per task: enough to amortise a task, few enough to keep both cores busy.
const BATCH: usize = 64;

/// What the parse of one sample gives: a sample, a rejection, or `None` when its text is not
/// JSON (the tree reader then reports the whole file).
type Parsed = Option<Result<Sample, RejectedSample>>;

/// Read `text` (without a byte-order mark) typed, or `None` to leave it to the tree reader.
pub(super) fn read(text: &str) -> Option<Result<LoadedDataset, DatasetError>> {
    // Syntax errors, a root that is not an object, `samples` that is not a list: the tree
    // reader says what is wrong, with the line and column.
    let (top, parsed) = scan_and_parse(text)?;
    let count = parsed.len();
    let mut header = Map::new();
    let mut samples_given = false;
    for (key, raw) in top {
        match raw {
            Some(raw) => {
                header.insert(key, serde_json::from_str(raw).ok()?);
            }
            None => samples_given = true,
        }
    }
    if let Err(e) = check_header(&header) {
        return Some(Err(e));
    }
    // `samples` absent, or given but not a list: the tree reader's message.
    if !samples_given || header.contains_key("samples") {
        return None;
    }
    if count == 0 {
        return Some(Err(DatasetError::Empty));
    }
    let mut rejected = Vec::new();
    let mut good = Vec::with_capacity(count);
    for (index, r) in parsed.into_iter().enumerate() {
        match r? {
            Ok(s) => good.push((index, s)),
            Err(e) => rejected.push(e),
        }
    }
    let failed = match failed_cases(header.get("failed")) {
        Ok(f) => f,
        Err(e) => return Some(Err(e)),
    };
    Some(Ok(LoadedDataset {
        dataset: Dataset {
            source: match super::read_source(header.remove("source")) {
                Ok(s) => s,
                Err(e) => return Some(Err(e)),
            },
            samples: dedup(good, &mut rejected),
            failed,
        },
        rejected,
    }))
}

/// The top-level keys of a dataset file with their raw text (`None` for `samples`).
type TopLevel<'a> = Vec<(String, Option<&'a str>)>;

/// A structural scan splits the file into its top-level values (each key with its raw text;
/// `None` for `samples`) and its samples, every sample parsed (and so checked) by serde_json,
/// in batches on all cores while the scan goes on for a large file. The samples come back in
/// file order; `None` when the scan fails.
fn scan_and_parse<'t>(text: &'t str) -> Option<(TopLevel<'t>, Vec<Parsed>)> {
    let batches = std::sync::Mutex::new(Vec::<(usize, Vec<Parsed>)>::new());
    let mut count = 0;
    let top = if text.len() < PARALLEL_FROM {
        let mut parsed = Vec::new();
        let top = split(text, &mut |raw| {
            parsed.push(parse_sample(raw, count));
            count += 1;
        });
        batches
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push((0, parsed));
        top
    } else {
        rayon::scope(|scope| {
            let mut batch: Vec<&'t str> = Vec::with_capacity(BATCH);
            let spawn = |batch: Vec<&'t str>, first: usize| {
                let batches = &batches;
                scope.spawn(move |_| {
                    let parsed: Vec<Parsed> = batch
                        .iter()
                        .enumerate()
                        .map(|(j, raw)| parse_sample(raw, first + j))
                        .collect();
                    batches
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .push((first, parsed));
                });
            };
            let top = split(text, &mut |raw| {
                batch.push(raw);
                count += 1;
                if batch.len() == BATCH {
                    spawn(
                        std::mem::replace(&mut batch, Vec::with_capacity(BATCH)),
                        count - BATCH,
                    );
                }
            });
            if !batch.is_empty() {
                let first = count - batch.len();
                spawn(batch, first);
            }
            top
        })
    }?;
    let mut batches = batches.into_inner().unwrap_or_else(|e| e.into_inner());
    batches.sort_unstable_by_key(|(first, _)| *first);
    Some((top, batches.into_iter().flat_map(|(_, b)| b).collect()))
}

/// One sample: typed when it is well-formed, else the tree reader's verdict on it.
fn parse_sample(raw: &str, index: usize) -> Parsed {
    match typed_sample(raw, index) {
        Some(s) => Some(Ok(s)),
        None => serde_json::from_str::<Value>(raw)
            .ok()
            .map(|v| sample_from_json(&v, index)),
    }
}

/// The sample of `raw`, when it is one the tree reader would accept as it stands.
fn typed_sample(raw: &str, index: usize) -> Option<Sample> {
    // A list would deserialise into the struct by position: only objects are samples.
    if !raw.starts_with('{') {
        return None;
    }
    let t: TypedSample = serde_json::from_str(raw).ok()?;
    if t.segments.is_some() {
        return None;
    }
    let id = match t.id {
        None => format!("sample-{:04}", index + 1),
        Some(id) if id.is_empty() => return None,
        Some(id) => id.into_owned(),
    };
    let within = |p: &Point3| p.iter().all(|x| x.abs() <= MAX_COORDINATE);
    let gravity = t.gravity.map_or(Vector3::zeros(), |g| g.0.coords);
    let paths: Vec<Vec<Option<Point3>>> = t
        .paths
        .unwrap_or_default()
        .into_iter()
        .map(|p| p.into_iter().map(|q| q.map(|q| q.0)).collect())
        .collect();
    let backbone: Option<Vec<Point3>> = t.backbone.map(|b| b.into_iter().map(|q| q.0).collect());
    let in_range = within(&Point3::from(gravity))
        && paths.iter().flatten().flatten().all(within)
        && backbone.iter().flatten().all(within);
    let tip_frame = match t.tip_frame {
        None => None,
        Some(m) => Some(frame_from_column_major(&m.try_into().ok()?)?),
    };
    if !in_range || check_geometry(&paths, &backbone).is_err() {
        return None;
    }
    Some(Sample {
        id,
        pressure: t.pressure.unwrap_or_default(),
        inputs: t.inputs.unwrap_or_default(),
        gravity,
        paths,
        backbone,
        tip_frame,
        segments: Vec::new(),
    })
}

/// The top-level keys with the text of each value, in order; the `samples` list is handed to
/// `sample`, one text per sample, and stands as `None` in the result. `None` when the text is not
/// one JSON object as far as its structure shows (the pieces are checked by parsing them).
///
/// A repeated `samples` key makes the result `None` (the tree reader keeps the last one).
fn split<'a>(
    text: &'a str,
    sample: &mut dyn FnMut(&'a str),
) -> Option<Vec<(String, Option<&'a str>)>> {
    let b = text.as_bytes();
    let mut i = skip_ws(b, 0);
    if b.get(i) != Some(&b'{') {
        return None;
    }
    i = skip_ws(b, i + 1);
    let mut top = Vec::new();
    if b.get(i) == Some(&b'}') {
        return (skip_ws(b, i + 1) == b.len()).then_some(top);
    }
    loop {
        let key_end = skip_string(b, i)?;
        let key: String = serde_json::from_str(&text[i..key_end]).ok()?;
        i = skip_ws(b, key_end);
        if b.get(i) != Some(&b':') {
            return None;
        }
        i = skip_ws(b, i + 1);
        if key == "samples" && top.iter().any(|(k, _)| k == "samples") {
            return None;
        }
        if key == "samples" && b.get(i) == Some(&b'[') {
            i = skip_ws(b, i + 1);
            if b.get(i) == Some(&b']') {
                i += 1;
            } else {
                loop {
                    let end = skip_value(b, i)?;
                    sample(&text[i..end]);
                    i = skip_ws(b, end);
                    match b.get(i) {
                        Some(b',') => i = skip_ws(b, i + 1),
                        Some(b']') => {
                            i += 1;
                            break;
                        }
                        _ => return None,
                    }
                }
            }
            top.push((key, None));
        } else {
            let end = skip_value(b, i)?;
            top.push((key, Some(&text[i..end])));
            i = end;
        }
        i = skip_ws(b, i);
        match b.get(i) {
            Some(b',') => i = skip_ws(b, i + 1),
            Some(b'}') => break,
            _ => return None,
        }
    }
    // Only whitespace may follow the object.
    (skip_ws(b, i + 1) == b.len()).then_some(top)
}

fn skip_ws(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && matches!(b[i], b' ' | b'\n' | b'\r' | b'\t') {
        i += 1;
    }
    i
}

/// The end (one past the closing quote) of the string that starts at `i`.
fn skip_string(b: &[u8], i: usize) -> Option<usize> {
    if b.get(i) != Some(&b'"') {
        return None;
    }
    let mut j = i + 1;
    while j < b.len() {
        match b[j] {
            b'"' => return Some(j + 1),
            b'\\' => j += 2,
            _ => j += 1,
        }
    }
    None
}

/// The end of the value that starts at `i`, by its brackets and strings only (what lies between
/// them is checked when the value is parsed).
fn skip_value(b: &[u8], i: usize) -> Option<usize> {
    let mut depth = 0usize;
    let mut j = i;
    while j < b.len() {
        match b[j] {
            b'"' => {
                j = skip_string(b, j)?;
                if depth == 0 {
                    return Some(j);
                }
                continue;
            }
            b'{' | b'[' => depth += 1,
            b'}' | b']' => {
                if depth == 0 {
                    return (j > i).then_some(j);
                }
                depth -= 1;
                if depth == 0 {
                    return Some(j + 1);
                }
            }
            b',' if depth == 0 => return (j > i).then_some(j),
            _ if depth > 0 => {
                // Inside brackets only quotes and brackets matter: skip to the next.
                j = next_structural(b, j + 1);
                continue;
            }
            _ => {}
        }
        j += 1;
    }
    (depth == 0 && j > i).then_some(j)
}

/// The position of the first `"`, `[`, `]`, `{` or `}` at or after `j` (or the end), eight bytes
/// at a time: numbers, commas and spaces make up nearly all of a dataset.
fn next_structural(b: &[u8], mut j: usize) -> usize {
    const ONES: u64 = 0x0101_0101_0101_0101;
    const HIGH: u64 = 0x8080_8080_8080_8080;
    // A byte of `x` is zero: its high bit in the result (exact, no false positives).
    let zero = |x: u64| !(((x & !HIGH) + !HIGH) | x) & HIGH != 0;
    while j + 8 <= b.len() {
        let x = u64::from_le_bytes(b[j..j + 8].try_into().expect("eight bytes"));
        // `[` and `]` are `{` and `}` without bit 0x20.
        let y = x | (0x20 * ONES);
        if zero(x ^ (b'"' as u64 * ONES))
            || zero(y ^ (b'{' as u64 * ONES))
            || zero(y ^ (b'}' as u64 * ONES))
        {
            break;
        }
        j += 8;
    }
    while j < b.len() && !matches!(b[j], b'"' | b'[' | b']' | b'{' | b'}') {
        j += 1;
    }
    j
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"{"id": "a", "pressure": [23000.0, 0, 0], "gravity": [0, -9.81, 0],
        "paths": [[[0.01, 0, 0], [0.01, 0, 0.05], [0.011, 0.0, 0.1]],
                  [[-0.005, 0.0087, 0], null, [-0.004, 0.0087, 0.1]],
                  [[-0.005, -0.0087, 0], [-0.005, -0.0087, 0.05], [-0.004, -0.0087, 0.1]]]}"#;

    /// Samples the tree reader accepts or rejects, each in its own way.
    fn variants() -> Vec<String> {
        let rigid = "[1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0.1,1]";
        [
            GOOD.to_string(),
            GOOD.replace(r#""id": "a", "#, ""),
            GOOD.replace(r#""id": "a""#, r#""id": null"#),
            GOOD.replace(r#""id": "a""#, r#""id": """#),
            GOOD.replace(r#""id": "a""#, r#""id": 7"#),
            GOOD.replace(r#""id": "a""#, r#""id": "a]}[{\"\\ é""#),
            GOOD.replace(r#""id": "a""#, r#""id": "a", "id": "b""#),
            GOOD.replace(r#""id": "a""#, r#""id": "a", "colour": {"x": [1, [2]]}"#),
            GOOD.replace("[0.01, 0, 0.05]", "[0.01, 0, 0.05, 1]"),
            GOOD.replace("[0.01, 0, 0.05]", r#"[0.01, "0", 0.05]"#),
            GOOD.replace("[0.01, 0, 0.05]", "[0.01, 0, 5e3]"),
            GOOD.replace("[0.01, 0, 0.05]", "[0.01, 0, true]"),
            GOOD.replace("[0.01, 0, 0.05]", "{}"),
            GOOD.replace("[-0.005, -0.0087, 0.05], ", ""),
            GOOD.replace(
                r#""pressure": [23000.0, 0, 0]"#,
                r#""pressure": [23000.0, null]"#,
            ),
            GOOD.replace(r#""pressure": [23000.0, 0, 0]"#, r#""pressure": 5"#),
            GOOD.replace(r#""pressure": [23000.0, 0, 0]"#, r#""inputs": [0.5, 1]"#),
            GOOD.replace(r#""gravity": [0, -9.81, 0]"#, r#""gravity": [0, -9.81]"#),
            GOOD.replace(r#""gravity": [0, -9.81, 0]"#, r#""gravity": null"#),
            GOOD.replace(
                r#""gravity": [0, -9.81, 0]"#,
                r#""gravity": [0, -9.81e4, 0]"#,
            ),
            GOOD.replace(
                r#""gravity": [0, -9.81, 0]"#,
                &format!(r#""tip_frame": {rigid}"#),
            ),
            GOOD.replace(r#""gravity": [0, -9.81, 0]"#, r#""tip_frame": [1, 0, 0]"#),
            GOOD.replace(
                r#""gravity": [0, -9.81, 0]"#,
                r#""tip_frame": [2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]"#,
            ),
            r#"{"id": "b", "backbone": [[0, 0, 0], [0, 0.001, 0.1]]}"#.into(),
            r#"{"id": "b", "backbone": [[0, 0, 0]]}"#.into(),
            r#"{"id": "b", "backbone": null, "paths": null}"#.into(),
            r#"{"id": "b", "backbone": [[0, 0, 0], null]}"#.into(),
            r#"{"id": "c", "paths": [[[0,0,0],[0,0,1]], [[0,0,0],[0,0,1]]]}"#.into(),
            r#"{"id": "c", "paths": [[[0,0,0]], [[0,0,0]], [[0,0,0]]]}"#.into(),
            r#"{"id": "c", "paths": [[[0,0,0],[0,0,1]], [[0,0,0],[0,0,1]], [[0,0,0],null]]}"#
                .into(),
            r#"["a", [23000]]"#.into(),
            "17".into(),
            "null".into(),
        ]
        .into_iter()
        .collect()
    }

    fn file(samples: &[String], extra: &str) -> String {
        format!(
            "{{\"format\": \"softkin-dataset\", \"version\": 1, \"source\": {{\"kind\": \"test\"}},{extra}\n\"samples\": [\n{}\n]}}\n",
            samples.join(",\n")
        )
    }

    fn same(text: &str) -> bool {
        let tree = format!("{:?}", Dataset::from_json_tree(text));
        match read(text) {
            Some(typed) => {
                assert_eq!(
                    format!("{typed:?}"),
                    tree,
                    "typed and tree readers differ on\n{text}"
                );
                true
            }
            None => false,
        }
    }

    #[test]
    fn typed_reader_agrees_with_the_tree_reader_sample_by_sample() {
        let v = variants();
        for s in &v {
            let text = file(
                &[GOOD.into(), s.clone(), GOOD.replace("\"a\"", "\"z\"")],
                "",
            );
            assert!(
                same(&text),
                "the typed reader gave up on a valid file:\n{text}"
            );
        }
        // All at once: indices, duplicates and rejections in order.
        assert!(same(&file(&v, "")));
        // The well-formed samples are read typed, not through the tree.
        assert!(typed_sample(GOOD, 0).is_some());
        assert!(typed_sample(&v[20], 0).is_some());
        assert!(typed_sample(&v[23], 0).is_some());
    }

    #[test]
    fn whole_file_problems_are_left_to_the_tree_reader_or_match_it() {
        let g = [GOOD.to_string()];
        let cases = [
            file(&g, "").replace("softkin-dataset", "softkin-fits"),
            file(&g, "").replace("\"version\": 1", "\"version\": 2"),
            file(&g, "").replace("\"samples\": [", "\"samples\": [,"),
            file(&g, "").replace("\"samples\": [", "\"points\": ["),
            file(&g, "").replace("\"samples\": [", "\"samples\": 3, \"x\": ["),
            file(&g, "").replace("\n]}", "], \"samples\": []}"),
            file(&[], ""),
            file(&g, "\"failed\": [{\"id\": 3}],"),
            file(
                &g,
                "\"failed\": [{\"id\": \"x\", \"reason\": \"limit point\"}],",
            ),
            file(&g, "") + "]",
            file(&g, "").replace("0.011", "NaN"),
            file(&g, "").replace("0.011", "1e400"),
            file(&g, "").replace("0.011", "-"),
            file(&g, "").replace("\"a\"", "\"a\u{1}\""),
            file(&g, "").replace("]}\n", "]"),
            file(&g, "").replace("]}\n", "],}"),
            format!("[{GOOD}]"),
            "{}".into(),
            String::new(),
        ];
        for text in &cases {
            same(text);
            let valid = text.contains("limit point");
            assert_eq!(Dataset::from_json_str(text).is_ok(), valid, "{text}");
        }
        // An object in a string is not structure.
        assert!(same(&file(&g, "\"note\": \"} ] { [ \\\" \",")));
    }

    #[test]
    fn structural_skip_finds_brackets_in_every_lane() {
        for pad in 0..20 {
            let text = format!("[{}\"x\"]", "1,".repeat(pad));
            assert_eq!(next_structural(text.as_bytes(), 1), 1 + 2 * pad, "{text}");
            let text = format!("{}]", "0".repeat(pad));
            assert_eq!(next_structural(text.as_bytes(), 0), pad);
            let text = format!("{}{{", "0".repeat(pad));
            assert_eq!(next_structural(text.as_bytes(), 0), pad);
        }
        // Bytes one bit away from the structural ones are not structural.
        let near = "#Z\\|~;=!Kk{";
        assert_eq!(next_structural(near.as_bytes(), 0), near.len() - 1);
    }
}
