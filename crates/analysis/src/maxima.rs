//! Strict local maxima of a sampled signal, refined by the parabola through the maximum
//! sample and its two neighbours, and grouped by mesh cycle (the paper's bifurcation
//! diagrams plot the local maxima of the transmission error within each mesh cycle).
//!
//! "Strict" means `v[i-1] < v[i] > v[i+1]`: a flat top of equal samples is not a maximum.
//! That is deliberate: it only happens for signals that are constant to the last bit
//! (e.g. a locked degree of freedom), where reporting a "maximum" would be noise.

use super::{AnalysisError, check_series};

/// A refined local maximum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extremum {
    /// Time of the parabola's vertex.
    pub time: f64,
    /// Value at the vertex (≥ the sample value).
    pub value: f64,
    /// Index of the largest sample.
    pub index: usize,
}

/// Vertex of the parabola through three points with t0 < t1 < t2 and v1 the largest.
fn refine(t0: f64, v0: f64, t1: f64, v1: f64, t2: f64, v2: f64) -> (f64, f64) {
    let h1 = t1 - t0;
    let h2 = t2 - t1;
    let d1 = (v1 - v0) / h1;
    let d2 = (v2 - v1) / h2;
    // Leading coefficient and slope at t1 of the interpolating parabola (non-uniform steps).
    let a = (d2 - d1) / (h1 + h2);
    let slope = (d1 * h2 + d2 * h1) / (h1 + h2);
    if a >= 0.0 || !a.is_finite() {
        return (t1, v1);
    }
    let dt = (-slope / (2.0 * a)).clamp(-h1, h2);
    (t1 + dt, v1 + slope * dt + a * dt * dt)
}

/// All strict local maxima of `values` sampled at `times`, in time order.
pub fn local_maxima(times: &[f64], values: &[f64]) -> Result<Vec<Extremum>, AnalysisError> {
    check_series(times, values)?;
    let mut out = Vec::new();
    for i in 1..values.len().saturating_sub(1) {
        let (a, b, c) = (values[i - 1], values[i], values[i + 1]);
        if a < b && b > c {
            let (time, value) = refine(times[i - 1], a, times[i], b, times[i + 1], c);
            out.push(Extremum {
                time,
                value,
                index: i,
            });
        }
    }
    Ok(out)
}

/// Tags each maximum with its mesh cycle `k = ⌊(t − t0) / period⌋`; maxima before `t0` are
/// dropped. The cycle is taken from the refined time, so a maximum is counted once even
/// when its samples straddle a cycle boundary.
pub fn maxima_per_cycle(
    maxima: &[Extremum],
    t0: f64,
    period: f64,
) -> Result<Vec<(u64, Extremum)>, AnalysisError> {
    if !(period.is_finite() && period > 0.0) {
        return Err(AnalysisError::BadArgument {
            name: "period",
            value: period,
            allowed: "finite and > 0",
        });
    }
    Ok(maxima
        .iter()
        .filter(|m| m.time >= t0)
        .map(|m| (((m.time - t0) / period).floor() as u64, *m))
        .collect())
}

/// Local maxima of a signal that arrives one sample at a time (for long sweeps that must
/// not store the whole time series). Gives exactly the maxima of [`local_maxima`].
#[derive(Debug, Clone, Default)]
pub struct StreamingMaxima {
    prev: Option<(f64, f64)>,
    prev2: Option<(f64, f64)>,
    count: usize,
}

impl StreamingMaxima {
    pub fn new() -> Self {
        Self::default()
    }

    /// Feeds the next sample; returns the maximum that the previous sample turned out to be.
    /// Times must increase (not checked here: the caller owns the clock).
    pub fn push(&mut self, t: f64, v: f64) -> Option<Extremum> {
        let found = match (self.prev2, self.prev) {
            (Some((t0, v0)), Some((t1, v1))) if v0 < v1 && v1 > v => {
                let (time, value) = refine(t0, v0, t1, v1, t, v);
                Some(Extremum {
                    time,
                    value,
                    index: self.count - 1,
                })
            }
            _ => None,
        };
        self.prev2 = self.prev;
        self.prev = Some((t, v));
        self.count += 1;
        found
    }

    /// Forgets the history (e.g. after a jump of the clock).
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn sine_maxima_are_at_the_crests_with_the_amplitude() {
        // x = 2 + 3 sin(2π 50 t): crests at t = (1/4 + k) / 50 with value 5.
        let dt = 1.3e-4; // not commensurate with the period
        let times: Vec<f64> = (0..2000).map(|i| i as f64 * dt).collect();
        let values: Vec<f64> = times
            .iter()
            .map(|t| 2.0 + 3.0 * (2.0 * PI * 50.0 * t).sin())
            .collect();
        let m = local_maxima(&times, &values).unwrap();
        let duration = times[times.len() - 1];
        let expected = ((duration * 50.0) - 0.25).floor() as usize + 1;
        assert_eq!(m.len(), expected);
        for (k, e) in m.iter().enumerate() {
            let t_crest = (0.25 + k as f64) / 50.0;
            // Parabolic refinement: error O(h³) in time, O(h⁴) in value, far below h.
            assert!(
                (e.time - t_crest).abs() < 0.01 * dt,
                "{} vs {t_crest}",
                e.time
            );
            assert!((e.value - 5.0).abs() < 1e-5, "{}", e.value);
            assert!(e.value >= values[e.index]);
        }
    }

    #[test]
    fn refinement_is_exact_for_a_parabola_with_uneven_steps() {
        let f = |t: f64| 1.0 - (t - 0.37).powi(2);
        let times = [0.0, 0.3, 0.5, 1.1];
        let values: Vec<f64> = times.iter().map(|&t| f(t)).collect();
        let m = local_maxima(&times, &values).unwrap();
        assert_eq!(m.len(), 1);
        assert!((m[0].time - 0.37).abs() < 1e-12);
        assert!((m[0].value - 1.0).abs() < 1e-12);
    }

    #[test]
    fn plateaus_and_edges_are_not_maxima() {
        let times: Vec<f64> = (0..7).map(|i| i as f64).collect();
        let values = [3.0, 1.0, 2.0, 2.0, 1.0, 0.0, 5.0];
        assert!(local_maxima(&times, &values).unwrap().is_empty());
    }

    #[test]
    fn two_maxima_per_cycle_are_both_found_and_tagged() {
        // Fundamental plus a strong second harmonic: two crests per period of 1 s.
        let times: Vec<f64> = (0..4000).map(|i| i as f64 * 1e-3).collect();
        let values: Vec<f64> = times
            .iter()
            .map(|t| (2.0 * PI * t).sin() + 0.8 * (4.0 * PI * t).sin() * 1.5)
            .collect();
        let m = local_maxima(&times, &values).unwrap();
        let tagged = maxima_per_cycle(&m, 0.0, 1.0).unwrap();
        for cycle in 0..3u64 {
            let n = tagged.iter().filter(|(c, _)| *c == cycle).count();
            assert_eq!(n, 2, "cycle {cycle}");
        }
        // The two crest heights repeat from cycle to cycle (period-1 motion).
        let first: Vec<f64> = tagged
            .iter()
            .filter(|(c, _)| *c == 0)
            .map(|(_, e)| e.value)
            .collect();
        let third: Vec<f64> = tagged
            .iter()
            .filter(|(c, _)| *c == 2)
            .map(|(_, e)| e.value)
            .collect();
        for (a, b) in first.iter().zip(&third) {
            assert!((a - b).abs() < 1e-6);
        }
        assert!(maxima_per_cycle(&m, 0.0, 0.0).is_err());
    }

    #[test]
    fn streaming_gives_the_same_maxima() {
        let times: Vec<f64> = (0..3000).map(|i| i as f64 * 7e-4).collect();
        let values: Vec<f64> = times
            .iter()
            .map(|t| (13.0 * t).sin() + 0.3 * (71.0 * t).cos())
            .collect();
        let batch = local_maxima(&times, &values).unwrap();
        let mut s = StreamingMaxima::new();
        let streamed: Vec<Extremum> = times
            .iter()
            .zip(&values)
            .filter_map(|(&t, &v)| s.push(t, v))
            .collect();
        assert_eq!(batch, streamed);
        assert!(batch.len() > 10);
    }

    #[test]
    fn bad_series_are_errors() {
        assert!(matches!(
            local_maxima(&[0.0, 1.0], &[1.0]),
            Err(AnalysisError::LengthMismatch { .. })
        ));
        assert!(matches!(
            local_maxima(&[0.0, 1.0, 1.0], &[1.0, 2.0, 1.0]),
            Err(AnalysisError::NotIncreasing { index: 2 })
        ));
        assert!(matches!(
            local_maxima(&[0.0, 1.0, 2.0], &[1.0, f64::NAN, 1.0]),
            Err(AnalysisError::NonFinite { index: 1 })
        ));
    }
}
