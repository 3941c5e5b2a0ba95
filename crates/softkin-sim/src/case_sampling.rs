//! Load-case sampling: Latin hypercube and full-factorial grids, with a small deterministic PRNG
//! (no `rand` dependency, so a seed gives the same cases on every platform and every version).

use crate::SimError;

/// xoshiro256** (Blackman & Vigna 2018), seeded through splitmix64: fast, 256-bit state,
/// reproducible everywhere.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator from a 64-bit seed (the state is filled with splitmix64 outputs).
    pub fn new(seed: u64) -> Rng {
        let mut z = seed;
        let mut next = || {
            z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            x ^ (x >> 31)
        };
        Rng {
            s: [next(), next(), next(), next()],
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// A uniform number in [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform integer in [0, n) without modulo bias (Lemire's method with rejection); 0 for
    /// n = 0.
    pub fn below(&mut self, n: u64) -> u64 {
        if n == 0 {
            return 0;
        }
        let threshold = n.wrapping_neg() % n;
        loop {
            let m = u128::from(self.next_u64()) * u128::from(n);
            if (m as u64) >= threshold {
                return (m >> 64) as u64;
            }
        }
    }

    /// Fisher–Yates shuffle (the same permutation for the same state, everywhere).
    pub fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            let j = self.below(i as u64 + 1) as usize;
            v.swap(i, j);
        }
    }
}

/// A Latin hypercube of `cases` points in the box `ranges` (one `(low, high)` per dimension, in
/// the dimension's unit, e.g. Pa): along each dimension the range is cut into `cases` equal
/// strata and every stratum holds exactly one point, at a uniform random position inside it.
/// Deterministic: the same seed gives the same points. Returns `cases` rows of `ranges.len()`
/// values; `low > high` is allowed (the strata run backwards), `low == high` gives a constant.
///
/// ```
/// let a = softkin_sim::latin_hypercube(10, &[(0.0, 23e3), (0.0, 23e3)], 7);
/// assert_eq!(a, softkin_sim::latin_hypercube(10, &[(0.0, 23e3), (0.0, 23e3)], 7));
/// assert_eq!(a.len(), 10);
/// ```
pub fn latin_hypercube(cases: usize, ranges: &[(f64, f64)], seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Rng::new(seed);
    let mut out = vec![vec![0.0; ranges.len()]; cases];
    let mut perm: Vec<usize> = Vec::with_capacity(cases);
    for (d, &(lo, hi)) in ranges.iter().enumerate() {
        perm.clear();
        perm.extend(0..cases);
        rng.shuffle(&mut perm);
        for (row, &stratum) in out.iter_mut().zip(&perm) {
            let t = (stratum as f64 + rng.uniform()) / cases as f64;
            row[d] = lo + (hi - lo) * t;
        }
    }
    out
}

/// A full-factorial grid: `counts[d]` equally spaced values from `ranges[d].0` to `ranges[d].1`
/// inclusive (one value, the low end, for a count of 1), all combinations, the first dimension
/// varying slowest (like nested loops). Errors if the two slices differ in length, a count is 0,
/// or the number of points overflows.
///
/// ```
/// let g = softkin_sim::grid(&[(0.0, 1.0), (10.0, 20.0)], &[2, 3])?;
/// assert_eq!(g, vec![
///     vec![0.0, 10.0], vec![0.0, 15.0], vec![0.0, 20.0],
///     vec![1.0, 10.0], vec![1.0, 15.0], vec![1.0, 20.0],
/// ]);
/// # Ok::<(), softkin_sim::SimError>(())
/// ```
pub fn grid(ranges: &[(f64, f64)], counts: &[usize]) -> Result<Vec<Vec<f64>>, SimError> {
    if ranges.len() != counts.len() {
        return Err(SimError::BadOptions {
            option: "counts",
            message: format!(
                "{} counts given for {} ranges; give one count per range",
                counts.len(),
                ranges.len()
            ),
        });
    }
    let mut total: usize = 1;
    for (d, &c) in counts.iter().enumerate() {
        if c == 0 {
            return Err(SimError::BadOptions {
                option: "counts",
                message: format!("counts[{d}] is 0; every dimension needs at least one value"),
            });
        }
        total = total.checked_mul(c).ok_or_else(|| SimError::BadOptions {
            option: "counts",
            message: "the grid has more points than fit in memory".into(),
        })?;
    }
    let axes: Vec<Vec<f64>> = ranges
        .iter()
        .zip(counts)
        .map(|(&(lo, hi), &c)| {
            (0..c)
                .map(|i| {
                    if c == 1 {
                        lo
                    } else {
                        lo + (hi - lo) * i as f64 / (c - 1) as f64
                    }
                })
                .collect()
        })
        .collect();
    let mut out = Vec::with_capacity(total);
    let mut idx = vec![0usize; counts.len()];
    for _ in 0..total {
        out.push(idx.iter().zip(&axes).map(|(&i, a)| a[i]).collect());
        // Odometer increment, last dimension fastest.
        for d in (0..idx.len()).rev() {
            idx[d] += 1;
            if idx[d] < counts[d] {
                break;
            }
            idx[d] = 0;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproducible_in_range_and_a_permutation() {
        let mut a = Rng::new(7);
        let mut b = Rng::new(7);
        for _ in 0..1000 {
            assert_eq!(a.next_u64(), b.next_u64());
            assert!((0.0..1.0).contains(&a.uniform()));
            b.uniform();
        }
        assert_ne!(Rng::new(1).next_u64(), Rng::new(2).next_u64());
        let mut v: Vec<usize> = (0..100).collect();
        Rng::new(3).shuffle(&mut v);
        let mut s = v.clone();
        s.sort_unstable();
        assert_eq!(s, (0..100).collect::<Vec<_>>());
        assert_ne!(v, s);
    }

    #[test]
    fn below_is_in_range_and_covers() {
        let mut r = Rng::new(1);
        let mut seen = [false; 7];
        for _ in 0..1000 {
            let k = r.below(7) as usize;
            seen[k] = true;
        }
        assert!(seen.iter().all(|&s| s));
        assert_eq!(r.below(0), 0);
    }

    #[test]
    fn uniform_in_unit_interval() {
        let mut r = Rng::new(42);
        let draws: Vec<f64> = (0..10_000).map(|_| r.uniform()).collect();
        assert!(draws.iter().all(|u| (0.0..1.0).contains(u)));
        let mean: f64 = draws.iter().sum::<f64>() / 10_000.0;
        assert!((mean - 0.5).abs() < 0.02, "mean {mean}");
    }
}
