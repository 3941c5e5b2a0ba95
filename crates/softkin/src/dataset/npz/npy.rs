//! The `.npy` codec of the NPZ form: an `.npy` entry's header and its float64 or unicode body,
//! read (from a zip of them, bounded in memory) and written (version 1.0, C order).

use super::super::DatasetError;
use std::collections::BTreeMap;
use std::io::Read;

/// One array of the file: its shape and its elements.
pub(super) enum Array {
    F64 {
        shape: Vec<usize>,
        data: Vec<f64>,
    },
    Str {
        shape: Vec<usize>,
        data: Vec<String>,
    },
}

pub(super) fn err(message: String) -> DatasetError {
    DatasetError::Format(message)
}

impl Array {
    pub(super) fn shape(&self) -> &[usize] {
        match self {
            Array::F64 { shape, .. } | Array::Str { shape, .. } => shape,
        }
    }
}

/// The `.npy` header dictionary: (descr, fortran_order, shape).
fn parse_header(name: &str, h: &str) -> Result<(String, bool, Vec<usize>), DatasetError> {
    let bad = || {
        err(format!(
            "{name}: the .npy header {:?} is not a NumPy array header",
            h.trim()
        ))
    };
    let value_of = |key: &str| -> Option<&str> {
        let at = h.find(&format!("'{key}'"))? + key.len() + 2;
        let rest = h[at..].trim_start().strip_prefix(':')?.trim_start();
        Some(rest)
    };
    let descr = value_of("descr").ok_or_else(bad)?;
    let quote = descr.chars().next().ok_or_else(bad)?;
    if quote != '\'' && quote != '"' {
        // A structured dtype (a list of fields).
        return Err(err(format!(
            "{name}: a structured dtype ({}) is not a plain array; save plain float64 or unicode arrays",
            descr.split('}').next().unwrap_or(descr).trim()
        )));
    }
    let descr = descr[1..].split(quote).next().ok_or_else(bad)?.to_string();
    let fortran = value_of("fortran_order")
        .ok_or_else(bad)?
        .starts_with("True");
    let shape_text = value_of("shape").ok_or_else(bad)?;
    let inner = shape_text
        .strip_prefix('(')
        .and_then(|s| s.split(')').next())
        .ok_or_else(bad)?;
    let shape = inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.trim_end_matches('L').parse::<usize>().map_err(|_| bad()))
        .collect::<Result<Vec<_>, _>>()?;
    // The bytes the shape needs must be a number: a hostile header must not overflow the size.
    if shape
        .iter()
        .try_fold(16usize, |acc, &d| acc.checked_mul(d.max(1)))
        .is_none()
    {
        return Err(err(format!(
            "{name}: shape {shape:?} is too large for any file; the header is corrupt"
        )));
    }
    Ok((descr, fortran, shape))
}

/// The header of one `.npy` entry and the bytes after it.
struct Npy<'a> {
    /// The dtype, e.g. `<f8`.
    descr: String,
    /// Stored in Fortran (column-major) order.
    fortran: bool,
    shape: Vec<usize>,
    body: &'a [u8],
}

/// The header of one `.npy` entry (magic, version, header dictionary) and its body.
fn read_npy_header<'a>(name: &str, bytes: &'a [u8]) -> Result<Npy<'a>, DatasetError> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(err(format!(
            "{name} is not a .npy array (no \\x93NUMPY magic)"
        )));
    }
    let (header_len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(err(format!("{name}: .npy format version {v} is not known"))),
    };
    let header = bytes
        .get(start..start + header_len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or_else(|| err(format!("{name}: the .npy header is truncated or not text")))?;
    let (descr, fortran, shape) = parse_header(name, header)?;
    Ok(Npy {
        descr,
        fortran,
        shape,
        body: &bytes[start + header_len..],
    })
}

/// The error for a body of `len` bytes that does not hold `shape` of `item`-byte items.
fn truncated(name: &str, shape: &[usize], item: usize, len: usize) -> DatasetError {
    err(format!(
        "{name}: shape {shape:?} of {item}-byte items needs {} bytes, the file has {len} (truncated?)",
        shape.iter().product::<usize>() * item,
    ))
}

/// A float64 body (`<f8` little-endian, else big-endian) of `shape`.
fn f64_array(
    name: &str,
    shape: Vec<usize>,
    body: &[u8],
    little: bool,
) -> Result<Array, DatasetError> {
    let count: usize = shape.iter().product();
    if body.len() != count * 8 {
        return Err(truncated(name, &shape, 8, body.len()));
    }
    let data = body
        .chunks_exact(8)
        .map(|c| {
            let b: [u8; 8] = c.try_into().expect("8 bytes");
            if little {
                f64::from_le_bytes(b)
            } else {
                f64::from_be_bytes(b)
            }
        })
        .collect();
    Ok(Array::F64 { shape, data })
}

/// A unicode body (`<U<width>`: UTF-32 code units, NUL-padded) of `shape`.
fn unicode_array(
    name: &str,
    shape: Vec<usize>,
    body: &[u8],
    descr: &str,
) -> Result<Array, DatasetError> {
    let width: usize = descr[2..]
        .parse()
        .map_err(|_| err(format!("{name}: dtype {descr:?} is not a unicode dtype")))?;
    let count: usize = shape.iter().product();
    if body.len() != count * width * 4 {
        return Err(truncated(name, &shape, width * 4, body.len()));
    }
    let little = descr.starts_with('<');
    let mut data = Vec::with_capacity(count);
    for (j, item) in body
        .chunks_exact((width * 4).max(1))
        .take(count)
        .enumerate()
    {
        let mut s = String::with_capacity(width);
        for c in item.chunks_exact(4) {
            let b: [u8; 4] = c.try_into().expect("4 bytes");
            let u = if little {
                u32::from_le_bytes(b)
            } else {
                u32::from_be_bytes(b)
            };
            if u == 0 {
                break;
            }
            s.push(char::from_u32(u).ok_or_else(|| {
                err(format!(
                    "{name}[{j}] holds {u:#x}, which is not a character"
                ))
            })?);
        }
        data.push(s);
    }
    if width == 0 {
        data.resize(count, String::new());
    }
    Ok(Array::Str { shape, data })
}

/// Parse one `.npy` entry: float64 or unicode, C order.
fn parse_npy(name: &str, bytes: &[u8]) -> Result<Array, DatasetError> {
    let Npy {
        descr,
        fortran,
        shape,
        body,
    } = read_npy_header(name, bytes)?;
    if fortran && shape.len() > 1 {
        return Err(err(format!(
            "{name} is stored in Fortran order; save it C-contiguous (np.ascontiguousarray)"
        )));
    }
    match descr.as_str() {
        "<f8" | ">f8" => f64_array(name, shape, body, descr.starts_with('<')),
        d if d.starts_with("<U") || d.starts_with(">U") => unicode_array(name, shape, body, d),
        "|O" | "O" => Err(err(format!(
            "{name} holds Python objects (dtype object), which softkin does not unpickle; save \
             strings as a unicode array (np.array(ids, dtype=str)) and numbers as float64"
        ))),
        d => Err(err(format!(
            "{name} has dtype {d:?}; softkin reads float64 ('<f8') numbers and unicode ('<U') \
             strings (convert with .astype(np.float64) or .astype(str))"
        ))),
    }
}

/// The arrays of an NPZ file by name (without `.npy`), read from `reader` (the file itself,
/// or bytes in memory).
pub(super) fn read_arrays<R: Read + std::io::Seek>(
    reader: R,
) -> Result<BTreeMap<String, Array>, DatasetError> {
    let mut zip = zip::ZipArchive::new(reader).map_err(|e| {
        err(format!(
            "not an NPZ file (a zip of .npy arrays, as np.savez writes): {e}"
        ))
    })?;
    // The memory the arrays will take, from the sizes the zip records for them (not from the
    // file's, which a compressed NPZ makes a small fraction of it): refused before anything is
    // inflated when it does not fit.
    let inflated: u64 = (0..zip.len())
        .filter_map(|i| zip.by_index_raw(i).ok().map(|e| e.size()))
        .fold(0u64, u64::saturating_add);
    let need = inflated as f64 * NPZ_PEAK_PER_BYTE;
    if let Some(available) = crate::files::memory_available() {
        if need > available {
            return Err(err(format!(
                "the NPZ file's arrays inflate to {:.2} GB; reading them needs about {:.2} GB of \
                 memory and {:.2} GB are available — split the dataset into several files",
                inflated as f64 / 1e9,
                need / 1e9,
                available / 1e9
            )));
        }
    }
    let mut arrays = BTreeMap::new();
    for i in 0..zip.len() {
        let mut entry = zip
            .by_index(i)
            .map_err(|e| err(format!("entry {i} of the NPZ file cannot be read: {e}")))?;
        let name = entry
            .name()
            .map_err(|e| {
                err(format!(
                    "entry {i} of the NPZ file has an unreadable name: {e}"
                ))
            })?
            .to_string();
        let Some(key) = name.strip_suffix(".npy") else {
            continue;
        };
        let size = entry.size();
        let array = read_npy(&name, &mut entry, size)?;
        arrays.insert(key.to_string(), array);
    }
    Ok(arrays)
}

/// Peak memory of reading an NPZ dataset per byte of its inflated arrays (the arrays, then
/// the samples built from them beside them): 4.5 measured on a 6 000-sample sweep, rounded up.
const NPZ_PEAK_PER_BYTE: f64 = 5.0;

/// One `.npy` entry read from `entry`: float64 bodies are converted as they are read (in
/// blocks, so that the raw bytes of a large array are never held beside its numbers), the
/// rest (unicode, or an error to name) from the whole entry. `size` is the entry's size as the
/// zip records it (trusted only to size the first allocation, up to 1 GiB).
fn read_npy(name: &str, entry: &mut impl Read, size: u64) -> Result<Array, DatasetError> {
    let io = |e: std::io::Error| {
        err(format!(
            "{name} cannot be read from the NPZ file: {e} (truncated?)"
        ))
    };
    let mut head = read_head(entry).map_err(io)?;
    let header = read_npy_header(name, &head);
    let float_body = match &header {
        Ok(h) if (h.descr == "<f8" || h.descr == ">f8") && !(h.fortran && h.shape.len() > 1) => {
            Some((h.descr.starts_with('<'), h.shape.clone(), h.body.len()))
        }
        _ => None,
    };
    let Some((little, shape, already)) = float_body else {
        // Not float64 (or no valid header): the whole entry (no more than the zip records for
        // it), parsed and its errors named by the reader of any .npy entry.
        entry
            .take(size.saturating_add(1))
            .read_to_end(&mut head)
            .map_err(io)?;
        return parse_npy(name, &head);
    };
    let carry = head[head.len() - already..].to_vec();
    read_f64_body(name, entry, carry, (little, shape), size)
}

/// The start of an `.npy` entry: the preamble (magic, version, header length) and the header
/// itself when its length is plausible (at most 1 MiB), less where the entry ends first.
fn read_head(entry: &mut impl Read) -> std::io::Result<Vec<u8>> {
    // The preamble: magic, version, header length; then the header itself.
    let mut head = vec![0u8; 12];
    let got = read_full(entry, &mut head)?;
    head.truncate(got);
    let start = match head.get(6) {
        Some(2 | 3) => 12,
        _ => 10,
    };
    if head.len() >= start {
        let header_len = if start == 12 {
            u32::from_le_bytes([head[8], head[9], head[10], head[11]]) as usize
        } else {
            u16::from_le_bytes([head[8], head[9]]) as usize
        };
        // A header longer than any NumPy writes is not read whole into memory.
        if header_len <= 1 << 20 {
            let want = start + header_len;
            if head.len() < want {
                let have = head.len();
                head.resize(want, 0);
                let got = read_full(entry, &mut head[have..])?;
                head.truncate(have + got);
            }
        }
    }
    Ok(head)
}

/// A float64 body of `shape` (`little`-endian, else big-endian) read from `entry` in blocks,
/// `carry` its bytes already read with the header; `size` the entry's size as the zip records
/// it, which the body must fit.
fn read_f64_body(
    name: &str,
    entry: &mut impl Read,
    mut carry: Vec<u8>,
    (little, shape): (bool, Vec<usize>),
    size: u64,
) -> Result<Array, DatasetError> {
    let io = |e: std::io::Error| {
        err(format!(
            "{name} cannot be read from the NPZ file: {e} (truncated?)"
        ))
    };
    let Some(count) = shape
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .filter(|&n| n.checked_mul(8).is_some_and(|b| b as u64 <= size))
    else {
        return Err(err(format!(
            "{name} has shape {shape:?}, more float64 data than the {size} bytes the zip \
             records for it"
        )));
    };
    let recorded = usize::try_from(size / 8).unwrap_or(usize::MAX);
    let mut data: Vec<f64> = Vec::with_capacity(count.min(recorded).min(1 << 27));
    let already = carry.len();
    let mut block = vec![0u8; 1 << 16];
    let mut total = already;
    loop {
        let whole = carry.len() / 8 * 8;
        for c in carry[..whole].chunks_exact(8) {
            if data.len() == count {
                break;
            }
            let b: [u8; 8] = c.try_into().expect("8 bytes");
            data.push(if little {
                f64::from_le_bytes(b)
            } else {
                f64::from_be_bytes(b)
            });
        }
        carry.drain(..whole);
        let n = entry.read(&mut block).map_err(io)?;
        if n == 0 {
            break;
        }
        total += n;
        if total > count * 8 {
            break;
        }
        carry.extend_from_slice(&block[..n]);
    }
    if total != count * 8 {
        return Err(truncated(name, &shape, 8, total));
    }
    Ok(Array::F64 { shape, data })
}

/// Read until `buf` is full or the reader ends; the number of bytes read.
fn read_full(reader: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match reader.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

/// A `.npy` (version 1.0) header for `descr` and `shape`, padded to 64 bytes.
pub(super) fn npy_header(descr: &str, shape: &[usize]) -> Vec<u8> {
    let dims = match shape {
        [] => "()".to_string(),
        [one] => format!("({one},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {dims}, }}");
    let total = 10 + dict.len() + 1;
    dict.push_str(&" ".repeat((64 - total % 64) % 64));
    dict.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out
}

pub(super) fn npy_f64(shape: &[usize], data: impl Iterator<Item = f64>) -> Vec<u8> {
    let mut out = npy_header("<f8", shape);
    out.reserve(8 * shape.iter().product::<usize>());
    for x in data {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out
}

pub(super) fn npy_str<'a>(shape: &[usize], data: impl Iterator<Item = &'a str> + Clone) -> Vec<u8> {
    let width = data
        .clone()
        .map(|s| s.chars().count())
        .max()
        .unwrap_or(0)
        .max(1);
    let mut out = npy_header(&format!("<U{width}"), shape);
    for s in data {
        let mut used = 0;
        for ch in s.chars() {
            out.extend_from_slice(&(ch as u32).to_le_bytes());
            used += 1;
        }
        out.extend(std::iter::repeat_n(0u8, 4 * (width - used)));
    }
    out
}
