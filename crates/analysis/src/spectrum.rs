//! One-sided amplitude spectrum of a uniformly sampled signal with a Hann window.
//!
//! Scaling: a sine `A sin(2π f t)` whose frequency falls on a bin shows amplitude `A` at
//! that bin (the window's coherent gain Σw/N is divided out). Between bins the Hann
//! window's main lobe lowers the bin value by up to 1.42 dB; [`Spectrum::peak`] undoes
//! that with a parabolic interpolation of the log amplitude across the three bins around
//! the maximum and the Hann kernel evaluated at the interpolated offset.

use super::AnalysisError;
use rustfft::{FftPlanner, num_complex::Complex};
use std::f64::consts::PI;

/// Amplitude spectrum: `amplitudes[k]` is the amplitude at `frequencies[k] = k df`.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    pub frequencies: Vec<f64>,
    pub amplitudes: Vec<f64>,
    /// Bin spacing (Hz): 1 / (N dt).
    pub df: f64,
}

/// An interpolated spectral peak.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Frequency (Hz).
    pub frequency: f64,
    /// Amplitude in the unit of the signal.
    pub amplitude: f64,
    /// Index of the largest bin.
    pub bin: usize,
}

/// Amplitude spectrum of `signal` sampled every `dt` seconds. The mean is removed first,
/// so that the window's leakage of a large static offset (the mean transmission error is
/// the static deflection) does not bury the low-frequency content.
pub fn amplitude_spectrum(signal: &[f64], dt: f64) -> Result<Spectrum, AnalysisError> {
    let n = signal.len();
    if n < 4 {
        return Err(AnalysisError::TooShort { got: n, needed: 4 });
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(AnalysisError::BadArgument {
            name: "dt",
            value: dt,
            allowed: "finite and > 0",
        });
    }
    if let Some(i) = signal.iter().position(|v| !v.is_finite()) {
        return Err(AnalysisError::NonFinite { index: i });
    }
    let mean = signal.iter().sum::<f64>() / n as f64;
    // Periodic Hann window (denominator N): its DFT is three shifted Dirichlet kernels,
    // which for N ≫ 1 is the `hann_kernel` used for the amplitude correction in `peak`.
    let window: Vec<f64> = (0..n)
        .map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / n as f64).cos())
        .collect();
    let window_sum: f64 = window.iter().sum();
    let mut buf: Vec<Complex<f64>> = signal
        .iter()
        .zip(&window)
        .map(|(&x, &w)| Complex::new((x - mean) * w, 0.0))
        .collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let bins = n / 2 + 1;
    let df = 1.0 / (n as f64 * dt);
    let amplitudes = (0..bins)
        .map(|k| {
            // One-sided: every bin but DC (and Nyquist for even N) holds half the power.
            let one_sided = if k == 0 || (n.is_multiple_of(2) && k == n / 2) {
                1.0
            } else {
                2.0
            };
            one_sided * buf[k].norm() / window_sum
        })
        .collect();
    Ok(Spectrum {
        frequencies: (0..bins).map(|k| k as f64 * df).collect(),
        amplitudes,
        df,
    })
}

/// |W(d)| / W(0) of the Hann window for a tone `d` bins off a bin centre (large-N limit):
/// sinc(d) / (1 − d²).
fn hann_kernel(d: f64) -> f64 {
    if d.abs() < 1e-12 {
        return 1.0;
    }
    if (d.abs() - 1.0).abs() < 1e-12 {
        return 0.5;
    }
    let x = PI * d;
    (x.sin() / x / (1.0 - d * d)).abs()
}

impl Spectrum {
    /// The largest peak above DC, interpolated.
    pub fn peak(&self) -> Option<Peak> {
        self.peak_in(self.df * 0.5, f64::INFINITY)
    }

    /// The largest peak with a bin frequency in `[f_min, f_max]`, interpolated.
    pub fn peak_in(&self, f_min: f64, f_max: f64) -> Option<Peak> {
        let n = self.amplitudes.len();
        let (k, _) = (0..n)
            .filter(|&k| self.frequencies[k] >= f_min && self.frequencies[k] <= f_max)
            .map(|k| (k, self.amplitudes[k]))
            .max_by(|a, b| a.1.total_cmp(&b.1))?;
        let b = self.amplitudes[k];
        if b <= 0.0 {
            return None;
        }
        if k == 0 || k + 1 >= n {
            return Some(Peak {
                frequency: self.frequencies[k],
                amplitude: b,
                bin: k,
            });
        }
        // Log-amplitude parabola: the Hann main lobe is close to a Gaussian, whose log is
        // exactly a parabola, so this is far less biased than interpolating amplitudes.
        let floor = b * 1e-300_f64.max(f64::MIN_POSITIVE);
        let la = self.amplitudes[k - 1].max(floor).ln();
        let lb = b.ln();
        let lc = self.amplitudes[k + 1].max(floor).ln();
        let denom = la - 2.0 * lb + lc;
        let offset = if denom < 0.0 {
            (0.5 * (la - lc) / denom).clamp(-0.5, 0.5)
        } else {
            0.0
        };
        Some(Peak {
            frequency: (k as f64 + offset) * self.df,
            amplitude: b / hann_kernel(offset),
            bin: k,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(n: usize, dt: f64, f: f64, a: f64, phase: f64, offset: f64) -> Vec<f64> {
        (0..n)
            .map(|i| offset + a * (2.0 * PI * f * i as f64 * dt + phase).sin())
            .collect()
    }

    #[test]
    fn pure_sine_frequency_within_0p1_percent_and_amplitude_within_1_percent() {
        let dt = 1e-5;
        let n = 20_000; // df = 5 Hz
        let mut worst_f = 0.0_f64;
        let mut worst_a = 0.0_f64;
        // Frequencies on, near and exactly between bins, and several phases.
        for &f in &[675.0, 677.5, 1001.3, 2702.25, 4444.4, 8312.7, 150.0 + 2.5] {
            for &phase in &[0.0, 0.7, 2.1] {
                let x = sine(n, dt, f, 3.0e-6, phase, 4.0e-5);
                let p = amplitude_spectrum(&x, dt).unwrap().peak().unwrap();
                worst_f = worst_f.max(((p.frequency - f) / f).abs());
                worst_a = worst_a.max(((p.amplitude - 3.0e-6) / 3.0e-6).abs());
            }
        }
        assert!(worst_f < 1e-3, "worst relative frequency error {worst_f}");
        assert!(worst_a < 1e-2, "worst relative amplitude error {worst_a}");
    }

    #[test]
    fn on_bin_sine_has_exact_amplitude_and_two_tones_are_separated() {
        let dt = 1e-4;
        let n = 1000; // df = 10 Hz
        let mut x = sine(n, dt, 500.0, 2.0, 0.3, 0.0);
        for (v, w) in x.iter_mut().zip(sine(n, dt, 1200.0, 0.5, 0.0, 0.0)) {
            *v += w;
        }
        let s = amplitude_spectrum(&x, dt).unwrap();
        assert!((s.df - 10.0).abs() < 1e-12);
        assert!(
            (s.amplitudes[50] - 2.0).abs() < 1e-9,
            "{}",
            s.amplitudes[50]
        );
        assert!(
            (s.amplitudes[120] - 0.5).abs() < 1e-9,
            "{}",
            s.amplitudes[120]
        );
        // The Hann window leaks only into the adjacent bins.
        assert!(s.amplitudes[80] < 1e-9);
        let p = s.peak_in(1000.0, 2000.0).unwrap();
        assert!((p.frequency - 1200.0).abs() < 1e-6);
        assert_eq!(s.frequencies.len(), n / 2 + 1);
    }

    #[test]
    fn mean_is_removed() {
        let x = vec![5.0; 64];
        let s = amplitude_spectrum(&x, 0.01).unwrap();
        assert!(s.amplitudes.iter().all(|&a| a < 1e-12));
        assert!(s.peak().is_none());
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(matches!(
            amplitude_spectrum(&[1.0, 2.0], 1.0),
            Err(AnalysisError::TooShort { .. })
        ));
        assert!(matches!(
            amplitude_spectrum(&[1.0; 8], 0.0),
            Err(AnalysisError::BadArgument { name: "dt", .. })
        ));
        let mut x = vec![1.0; 8];
        x[3] = f64::NAN;
        assert_eq!(
            amplitude_spectrum(&x, 1.0),
            Err(AnalysisError::NonFinite { index: 3 })
        );
    }
}
