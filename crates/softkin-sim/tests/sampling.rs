//! Latin hypercube and grid sampling.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

use softkin_sim::{grid, latin_hypercube};

#[test]
fn same_seed_same_hypercube_and_one_point_per_stratum() {
    let ranges = [(0.0, 23e3), (-5.0, 5.0), (100.0, 100.0), (1.0, 0.0)];
    for cases in [1, 2, 7, 100] {
        let a = latin_hypercube(cases, &ranges, 1234);
        assert_eq!(a, latin_hypercube(cases, &ranges, 1234));
        assert_eq!(a.len(), cases);
        for (d, &(lo, hi)) in ranges.iter().enumerate() {
            let mut hits = vec![0; cases];
            for row in &a {
                assert_eq!(row.len(), ranges.len());
                if lo == hi {
                    assert_eq!(row[d], lo);
                    continue;
                }
                let t = (row[d] - lo) / (hi - lo);
                assert!(
                    (0.0..1.0).contains(&t),
                    "value {} outside [{lo}, {hi})",
                    row[d]
                );
                hits[(t * cases as f64) as usize] += 1;
            }
            if lo != hi {
                assert!(
                    hits.iter().all(|&h| h == 1),
                    "dimension {d}: strata hit {hits:?}"
                );
            }
        }
    }
    assert_ne!(
        latin_hypercube(10, &ranges, 1),
        latin_hypercube(10, &ranges, 2)
    );
    assert!(latin_hypercube(0, &ranges, 1).is_empty());
}

#[test]
fn grid_is_full_factorial() {
    let g = grid(&[(0.0, 23e3), (0.0, 23e3), (0.0, 0.0)], &[3, 4, 1]).unwrap();
    assert_eq!(g.len(), 12);
    assert_eq!(g[0], vec![0.0, 0.0, 0.0]);
    assert_eq!(g[11], vec![23e3, 23e3, 0.0]);
    assert_eq!(g[1], vec![0.0, 23e3 / 3.0, 0.0]);
    assert!(grid(&[(0.0, 1.0)], &[2, 2]).is_err());
    assert!(grid(&[(0.0, 1.0)], &[0]).is_err());
    assert!(grid(&[(0.0, 1.0); 4], &[usize::MAX; 4]).is_err());
}
