//! Points, paths and backbones from float64 blocks, by the rules every array front end shares
//! (the NPZ form, the Python package): NaN in all three coordinates is a missing marker, a
//! partly NaN point, ±inf or a coordinate beyond [`MAX_COORDINATE`] is refused.

use super::MAX_COORDINATE;
use crate::Point3;

/// Check one point of `array`; `None` for a missing marker (all NaN) where that is allowed.
/// The field's name is built only for a message.
pub(super) fn point(
    c: &[f64],
    field: impl Fn() -> String,
    nan_is_missing: bool,
) -> Result<Option<Point3>, String> {
    let nan = c.iter().filter(|x| x.is_nan()).count();
    if nan == 3 && nan_is_missing {
        return Ok(None);
    }
    if nan == 0 && c.iter().all(|x| x.abs() <= MAX_COORDINATE) {
        return Ok(Some(Point3::new(c[0], c[1], c[2])));
    }
    let field = field();
    for (j, x) in c.iter().enumerate() {
        if !x.is_finite() {
            return Err(if nan_is_missing && x.is_nan() {
                format!("{field}[{j}] is NaN while the point's other coordinates are not; a missing marker is NaN in all three")
            } else {
                format!("{field}[{j}] must be a finite number, found {x}")
            });
        }
        if x.abs() > MAX_COORDINATE {
            return Err(format!(
                "{field}[{j}] is {x:e} m; coordinates are in metres and at most {MAX_COORDINATE} m in magnitude (is the dataset in millimetres? divide by 1000)"
            ));
        }
    }
    Ok(Some(Point3::new(c[0], c[1], c[2])))
}

/// Paths of one block `(k, n, 3)` (a point NaN in all three coordinates is a missing marker),
/// `name(k, j)` naming a point.
pub(super) fn paths_block(
    shape: &[usize],
    data: &[f64],
    name: impl Fn(usize, usize) -> String,
) -> Result<Vec<Vec<Option<Point3>>>, String> {
    let n = shape[1];
    let mut paths = Vec::with_capacity(shape[0]);
    for (k, block) in data.chunks_exact(3 * n.max(1)).take(shape[0]).enumerate() {
        let mut path = Vec::with_capacity(n);
        for (j, c) in block.chunks_exact(3).enumerate() {
            // The common case in one test (NaN fails it): finite and within the bound.
            if c.iter().all(|x| x.abs() <= MAX_COORDINATE) {
                path.push(Some(Point3::new(c[0], c[1], c[2])));
            } else {
                path.push(point(c, || name(k, j), true)?);
            }
        }
        paths.push(path);
    }
    if n == 0 {
        paths.resize(shape[0], Vec::new());
    }
    Ok(paths)
}

/// Surface paths from a C-ordered float64 block of shape `(k, n, 3)`, by the rules of the NPZ
/// form (and of every front end that takes arrays, such as the Python package): a point NaN in
/// all three coordinates is a missing marker; a partly NaN point, ±inf or a coordinate beyond
/// the dataset bound is refused, `name(k, j)` naming the point in the message.
///
/// ```
/// let data = [0.0, 0.0, 0.0, f64::NAN, f64::NAN, f64::NAN];
/// let paths = softkin::paths_from_array(1, 2, &data, |k, j| format!("paths[{k}, {j}]")).unwrap();
/// assert!(paths[0][0].is_some() && paths[0][1].is_none());
/// let bad = [0.0, f64::INFINITY, 0.0];
/// let e = softkin::paths_from_array(1, 1, &bad, |k, j| format!("paths[{k}, {j}]")).unwrap_err();
/// assert!(e.contains("paths[0, 0][1]"), "{e}");
/// ```
pub fn paths_from_array(
    k: usize,
    n: usize,
    data: &[f64],
    name: impl Fn(usize, usize) -> String,
) -> Result<Vec<Vec<Option<Point3>>>, String> {
    assert_eq!(data.len(), 3 * k * n, "a (k, n, 3) block");
    paths_block(&[k, n], data, name)
}

/// A backbone from a C-ordered float64 block of shape `(n, 3)`: every point given (NaN, ±inf
/// or a coordinate beyond the dataset bound is refused, `name(j)` naming the point).
pub fn backbone_from_array(
    data: &[f64],
    name: impl Fn(usize) -> String,
) -> Result<Vec<Point3>, String> {
    assert_eq!(data.len() % 3, 0, "an (n, 3) block");
    data.chunks_exact(3)
        .enumerate()
        .map(|(j, c)| point(c, || name(j), false).map(|p| p.expect("no missing points")))
        .collect()
}
