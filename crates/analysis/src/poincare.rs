//! Stroboscopic (Poincaré) sampling once per mesh period.
//!
//! The mesh excitation is periodic with T_mesh = 2π / (z_p Ω_p), so the section
//! t_k = t0 + k T_mesh turns a period-n response into n points. The accurate way is to stop
//! the integrator exactly at t_k ([`stroboscopic`] over anything that implements
//! [`Advance`], e.g. [`Simulator`]); [`stroboscopic_from_samples`] interpolates a stored
//! series instead, with the interpolation error that implies.

use super::{AnalysisError, check_series};
use gearpair_core::simulator::{Outputs, SimError, Simulator};
use std::f64::consts::PI;

/// Mesh period (s), 2π / (z_p Ω_p), for a pinion with `teeth_pinion` teeth turning at
/// `speed` rad/s.
pub fn mesh_period(teeth_pinion: u32, speed: f64) -> Result<f64, AnalysisError> {
    let t = 2.0 * PI / (teeth_pinion as f64 * speed);
    if t.is_finite() && t > 0.0 {
        Ok(t)
    } else {
        Err(AnalysisError::BadArgument {
            name: "speed",
            value: speed,
            allowed: "finite and > 0 (with at least one tooth)",
        })
    }
}

/// Something that can be advanced exactly to a time and sampled there.
pub trait Advance {
    type Sample;
    type Error;
    fn advance_to(&mut self, t: f64) -> Result<(), Self::Error>;
    fn sample(&self) -> Self::Sample;
}

impl Advance for Simulator {
    type Sample = Outputs;
    type Error = SimError;
    fn advance_to(&mut self, t: f64) -> Result<(), SimError> {
        Simulator::advance_to(self, t)
    }
    fn sample(&self) -> Outputs {
        self.outputs()
    }
}

/// Advances `system` to `t` and samples it.
pub fn sample_at<S: Advance>(system: &mut S, t: f64) -> Result<S::Sample, S::Error> {
    system.advance_to(t)?;
    Ok(system.sample())
}

/// Samples `system` at t_k = t0 + k period for k = 0..count. Each t_k is computed from k
/// (not by summing periods), so the section does not drift over long records.
pub fn stroboscopic<S: Advance>(
    system: &mut S,
    t0: f64,
    period: f64,
    count: usize,
) -> Result<Vec<S::Sample>, S::Error> {
    (0..count)
        .map(|k| sample_at(system, t0 + k as f64 * period))
        .collect()
}

/// Values of a stored series at t_k = t0 + k period inside its time span, by linear
/// interpolation (error ≈ h² max|x''| / 8 for sample spacing h). Returns (t_k, x(t_k)).
pub fn stroboscopic_from_samples(
    times: &[f64],
    values: &[f64],
    t0: f64,
    period: f64,
) -> Result<Vec<(f64, f64)>, AnalysisError> {
    check_series(times, values)?;
    if !(period.is_finite() && period > 0.0) {
        return Err(AnalysisError::BadArgument {
            name: "period",
            value: period,
            allowed: "finite and > 0",
        });
    }
    if !t0.is_finite() {
        return Err(AnalysisError::BadArgument {
            name: "t0",
            value: t0,
            allowed: "finite",
        });
    }
    let (Some(&first), Some(&last)) = (times.first(), times.last()) else {
        return Ok(Vec::new());
    };
    // First k with t_k inside the record.
    let k0 = ((first - t0) / period).ceil().max(0.0) as u64;
    let mut out = Vec::new();
    let mut j = 0; // times[j] <= t_k < times[j+1], advanced monotonically
    let mut k = k0;
    loop {
        let t = t0 + k as f64 * period;
        if t > last {
            break;
        }
        if t >= first {
            while j + 1 < times.len() && times[j + 1] <= t {
                j += 1;
            }
            let v = if j + 1 == times.len() {
                values[j]
            } else {
                let w = (t - times[j]) / (times[j + 1] - times[j]);
                values[j] + w * (values[j + 1] - values[j])
            };
            out.push((t, v));
        }
        k += 1;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// x(t) = A cos(ω t) + B cos(ω t / 2): the exact solution is known at any time, so the
    /// "system" can be advanced exactly.
    struct Subharmonic {
        t: f64,
        omega: f64,
        a: f64,
        b: f64,
        calls: Vec<f64>,
    }

    impl Advance for Subharmonic {
        type Sample = f64;
        type Error = String;
        fn advance_to(&mut self, t: f64) -> Result<(), String> {
            if t < self.t {
                return Err(format!("backwards to {t}"));
            }
            self.t = t;
            self.calls.push(t);
            Ok(())
        }
        fn sample(&self) -> f64 {
            self.a * (self.omega * self.t).cos() + self.b * (0.5 * self.omega * self.t).cos()
        }
    }

    #[test]
    fn mesh_period_of_the_paper_pinion() {
        // 27 teeth at 1500 rpm: f_mesh = 27 · 25 Hz = 675 Hz.
        let omega = 1500.0 * 2.0 * PI / 60.0;
        let t = mesh_period(27, omega).unwrap();
        assert!((1.0 / t - 675.0).abs() < 1e-9);
        assert!(mesh_period(27, 0.0).is_err());
        assert!(mesh_period(27, -1.0).is_err());
        assert!(mesh_period(27, f64::NAN).is_err());
    }

    #[test]
    fn period_two_response_gives_two_alternating_points() {
        let omega = 2.0 * PI * 675.0;
        let period = 2.0 * PI / omega;
        let mut sys = Subharmonic {
            t: 0.0,
            omega,
            a: 1.0,
            b: 0.25,
            calls: vec![],
        };
        let t0 = 10.0 * period; // ω t0 / 2 = 10π: the subharmonic is at its crest
        let pts = stroboscopic(&mut sys, t0, period, 50).unwrap();
        assert_eq!(pts.len(), 50);
        // The system was stopped exactly at t0 + k T.
        for (k, &t) in sys.calls.iter().enumerate() {
            assert_eq!(t, t0 + k as f64 * period);
        }
        let even = pts[0];
        let odd = pts[1];
        assert!((even - odd).abs() > 0.1);
        for (k, &p) in pts.iter().enumerate() {
            let expect = if k % 2 == 0 { even } else { odd };
            assert!((p - expect).abs() < 1e-9, "k = {k}: {p} vs {expect}");
        }
        assert_eq!(super::super::distinct_points(&pts, 1e-6), 2);
    }

    #[test]
    fn errors_of_the_system_propagate() {
        let mut sys = Subharmonic {
            t: 1.0,
            omega: 1.0,
            a: 1.0,
            b: 0.0,
            calls: vec![],
        };
        assert!(stroboscopic(&mut sys, 0.0, 0.1, 3).is_err());
    }

    #[test]
    fn from_samples_interpolates_inside_the_record() {
        // Linear signal: interpolation is exact.
        let times: Vec<f64> = (0..=1000).map(|i| i as f64 * 1e-3).collect();
        let values: Vec<f64> = times.iter().map(|t| 3.0 * t - 1.0).collect();
        let pts = stroboscopic_from_samples(&times, &values, -0.05, 0.1234).unwrap();
        // t_k in [0, 1]: k = 1..=8 → t = 0.0734 .. 0.9372
        assert_eq!(pts.len(), 8);
        for (i, (t, v)) in pts.iter().enumerate() {
            assert!((t - (-0.05 + (i + 1) as f64 * 0.1234)).abs() < 1e-12);
            assert!((v - (3.0 * t - 1.0)).abs() < 1e-12);
        }
        // Cosine sampled once per period: all points equal up to the interpolation error.
        let f = 50.0;
        let vals: Vec<f64> = times.iter().map(|t| (2.0 * PI * f * t).cos()).collect();
        let pts = stroboscopic_from_samples(&times, &vals, 0.0003, 1.0 / f).unwrap();
        let h = 1e-3;
        let bound = h * h * (2.0 * PI * f).powi(2) / 8.0;
        let reference = (2.0 * PI * f * 0.0003).cos();
        for (_, v) in &pts {
            assert!((v - reference).abs() <= bound * 1.01, "{v} vs {reference}");
        }
        assert!(stroboscopic_from_samples(&times, &values, 0.0, -1.0).is_err());
    }
}
