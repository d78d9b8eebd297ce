//! Counting distinct values with a stated tolerance, for period-n detection from Poincaré
//! points: a period-1 response gives one cluster, period-2 two, quasi-periodic or chaotic
//! motion many.
//!
//! Rule: sort the values; a cluster starts at its smallest value and takes every following
//! value within `tol` of that first value. So no cluster is wider than `tol`, and a
//! continuum of points (quasi-periodic motion) of width W gives at least W / tol clusters
//! instead of being chained into one, as single-linkage clustering would do. Points of a
//! genuinely periodic response that scatter by less than `tol` around n values separated by
//! more than `2 tol` give exactly n clusters.
//!
//! Non-finite values are ignored (they say nothing about the period).

/// A cluster of nearly equal values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cluster {
    /// Mean of the members.
    pub centre: f64,
    pub min: f64,
    pub max: f64,
    pub count: usize,
}

/// The clusters of `values` (rule in the module docs), in increasing order. A negative or
/// NaN `tol` is taken as 0 (every distinct value its own cluster).
pub fn clusters(values: &[f64], tol: f64) -> Vec<Cluster> {
    let tol = if tol > 0.0 { tol } else { 0.0 };
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let mut out: Vec<Cluster> = Vec::new();
    let mut sum = 0.0;
    for x in v {
        match out.last_mut() {
            Some(c) if x - c.min <= tol => {
                c.max = x;
                c.count += 1;
                sum += x;
                c.centre = sum / c.count as f64;
            }
            _ => {
                sum = x;
                out.push(Cluster {
                    centre: x,
                    min: x,
                    max: x,
                    count: 1,
                });
            }
        }
    }
    out
}

/// Number of distinct values of `values` with tolerance `tol` (see [`clusters`]).
pub fn distinct_points(values: &[f64], tol: f64) -> usize {
    clusters(values, tol).len()
}

/// The smallest n ≤ `max_period` such that, for each residue r mod n, all the points
/// `x[r]`, `x[r+n]`, `x[r+2n]`, … lie within `tol` of each other (max − min ≤ tol): the period of
/// a sequence of Poincaré points in mesh periods. `None` if there is none (non-periodic, or
/// too few points to see two full periods). Unlike counting clusters, this uses the order
/// of the points, so it also tells period-2 from two coexisting period-1 values. Comparing
/// whole classes rather than neighbours (`|x[k+n] − x[k]| ≤ tol`) matters: a slow drift, or a
/// transient that has not died out, moves less than `tol` per period but more over the
/// record, and is not periodic.
pub fn sequence_period(x: &[f64], tol: f64, max_period: usize) -> Option<usize> {
    if x.iter().any(|v| !v.is_finite()) {
        return None;
    }
    (1..=max_period).filter(|&n| x.len() >= 2 * n).find(|&n| {
        (0..n).all(|r| {
            let (lo, hi) = x[r..]
                .iter()
                .step_by(n)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                    (lo.min(v), hi.max(v))
                });
            hi - lo <= tol
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Deterministic jitter in [-1, 1].
    fn jitter(k: usize) -> f64 {
        ((k as f64 * 12.9898).sin() * 43758.5453).rem_euclid(1.0) * 2.0 - 1.0
    }

    #[test]
    fn period_one_two_and_four() {
        let tol = 1e-3;
        let p1: Vec<f64> = (0..100).map(|k| 5.0 + 1e-4 * jitter(k)).collect();
        assert_eq!(distinct_points(&p1, tol), 1);
        assert_eq!(sequence_period(&p1, tol, 8), Some(1));

        let p2: Vec<f64> = (0..100)
            .map(|k| if k % 2 == 0 { 1.0 } else { 1.5 } + 1e-4 * jitter(k))
            .collect();
        assert_eq!(distinct_points(&p2, tol), 2);
        assert_eq!(sequence_period(&p2, tol, 8), Some(2));

        let levels = [0.0, 0.3, 0.1, 0.7];
        let p4: Vec<f64> = (0..100).map(|k| levels[k % 4] + 2e-4 * jitter(k)).collect();
        assert_eq!(distinct_points(&p4, tol), 4);
        assert_eq!(sequence_period(&p4, tol, 8), Some(4));
        let c = clusters(&p4, tol);
        assert_eq!(c.iter().map(|c| c.count).sum::<usize>(), 100);
        for (c, l) in c.iter().zip([0.0, 0.1, 0.3, 0.7]) {
            assert!((c.centre - l).abs() < 2e-4);
            assert!(c.max - c.min <= tol);
        }
    }

    #[test]
    fn quasi_periodic_gives_many_points_not_one_chain() {
        // Irrational rotation on a circle projected to a line: fills [-1, 1] densely, with
        // gaps between sorted points far below tol. Single linkage would chain all into one.
        let golden = (5f64.sqrt() - 1.0) / 2.0;
        let q: Vec<f64> = (0..400)
            .map(|k| (2.0 * PI * golden * k as f64).cos())
            .collect();
        let tol = 0.01;
        let n = distinct_points(&q, tol);
        assert!(n >= 60, "quasi-periodic gave only {n} clusters");
        assert_eq!(sequence_period(&q, tol, 16), None);
    }

    #[test]
    fn a_slow_drift_is_not_periodic() {
        // Each step moves 0.3 tol, the record moves 30 tol: neighbours agree, the orbit
        // does not repeat.
        let tol = 1e-3;
        let drift: Vec<f64> = (0..100).map(|k| 2.0 + 0.3 * tol * k as f64).collect();
        assert_eq!(sequence_period(&drift, tol, 16), None);
        // The same drift around a period-2 orbit.
        let p2: Vec<f64> = (0..100)
            .map(|k| if k % 2 == 0 { 1.0 } else { 1.5 } + 0.2 * tol * k as f64)
            .collect();
        assert_eq!(sequence_period(&p2, tol, 16), None);
    }

    #[test]
    fn edge_cases() {
        assert_eq!(distinct_points(&[], 1.0), 0);
        assert_eq!(distinct_points(&[f64::NAN, 1.0, f64::INFINITY], 0.1), 1);
        assert_eq!(distinct_points(&[1.0, 1.0, 2.0], -1.0), 2);
        assert_eq!(distinct_points(&[1.0, 1.0 + 1e-9], f64::NAN), 2);
        // Too short to show two periods.
        assert_eq!(sequence_period(&[1.0, 2.0, 3.0], 0.1, 4), None);
        assert_eq!(sequence_period(&[1.0, f64::NAN], 0.1, 1), None);
    }
}
