//! Steady-state figures of a constant-speed run (what `gearpair simulate` prints and puts
//! on its sheet), accumulated row by row while the run streams to a file, so that nothing
//! but the Poincaré points (and, when asked for, the DTE samples of the spectrum) is
//! stored.

use super::{Peak, Spectrum, amplitude_spectrum, distinct_points, sequence_period};
use gearpair_core::simulator::Outputs;

/// Longest period (in mesh periods) looked for in the Poincaré sequence.
pub const MAX_PERIOD: usize = 16;

/// Accumulates the rows and stroboscopic samples of a run.
#[derive(Debug, Clone)]
pub struct SteadyState {
    t0: f64,
    from: f64,
    dt: f64,
    keep_spectrum: bool,
    tolerance: f64,
    rows: u64,
    force_sum: f64,
    dte_min: f64,
    dte_max: f64,
    first: Option<(u64, u64)>,
    last: Option<(u64, u64)>,
    /// (δ, dδ/dt) [m, m/s] at each stroboscopic time.
    poincare: Vec<(f64, f64)>,
    /// Steady DTE on the output grid [m], for the spectrum.
    dte: Vec<f64>,
}

/// The steady-state figures; `None` where the run had no steady rows (or no points).
#[derive(Debug, Clone)]
pub struct SteadySummary {
    pub steady_rows: u64,
    /// Mean mesh force over the steady rows [N].
    pub mean_mesh_force: Option<f64>,
    /// Smallest and largest DTE in the steady rows [m].
    pub dte_range: Option<(f64, f64)>,
    /// Contact losses and back-flank impacts: (in the steady state, since t = 0).
    pub contact_losses: Option<(u64, u64)>,
    pub back_flank_impacts: Option<(u64, u64)>,
    pub poincare_points: usize,
    /// Distinct DTE values among the Poincaré points, with `tolerance`.
    pub distinct_poincare: usize,
    /// Smallest n ≤ [`MAX_PERIOD`] with every n-th Poincaré point within `tolerance`.
    pub period: Option<usize>,
    /// Tolerance of the two above [m]: 1e-3 b0 (at least 1 nm), far above the
    /// integrator's error and far below the spacing of the branches of a period-n orbit.
    pub tolerance: f64,
    /// Amplitude spectrum of the steady DTE [m] (only when asked for).
    pub spectrum: Option<Spectrum>,
    pub spectrum_peak: Option<Peak>,
}

impl SteadyState {
    /// Rows from `t0 + transient` on are steady; `dt` is the output step from `t0` (rows
    /// off that grid, like a shorter last step, are left out of the spectrum, which needs
    /// uniform samples); `backlash` is b0 [m].
    pub fn new(t0: f64, transient: f64, dt: f64, backlash: f64, keep_spectrum: bool) -> Self {
        SteadyState {
            t0,
            from: t0 + transient,
            dt,
            keep_spectrum,
            tolerance: (backlash * 1e-3).max(1e-9),
            rows: 0,
            force_sum: 0.0,
            dte_min: f64::INFINITY,
            dte_max: f64::NEG_INFINITY,
            first: None,
            last: None,
            poincare: Vec::new(),
            dte: Vec::new(),
        }
    }

    /// Bytes this holds for `steady_rows` rows after the transient and `strobes`
    /// stroboscopic samples, including the temporaries of [`SteadyState::summary`] (the
    /// sorted copy of the Poincaré values; the window, complex buffer, FFT scratch and
    /// result of the spectrum).
    pub fn memory_estimate(steady_rows: f64, strobes: f64, keep_spectrum: bool) -> f64 {
        let per_strobe = 16.0 + 2.0 * 8.0;
        let per_row = if keep_spectrum {
            // samples 8 + window 8 + complex 16 + scratch (Bluestein: up to 4× a
            // power of two ≥ 2n, 16 B each, bounded by 8 n × 16) + result 16 / 2.
            8.0 + 8.0 + 16.0 + 128.0 + 8.0
        } else {
            0.0
        };
        strobes * per_strobe + steady_rows * per_row
    }

    pub fn push(&mut self, o: &Outputs) {
        if o.time < self.from {
            return;
        }
        if self.first.is_none() {
            self.first = Some((o.contact_losses, o.back_flank_impacts));
        }
        self.last = Some((o.contact_losses, o.back_flank_impacts));
        self.rows += 1;
        self.force_sum += o.mesh_force;
        self.dte_min = self.dte_min.min(o.dte);
        self.dte_max = self.dte_max.max(o.dte);
        if self.keep_spectrum {
            let k = (o.time - self.t0) / self.dt;
            if (k - k.round()).abs() < 1e-6 {
                self.dte.push(o.dte);
            }
        }
    }

    /// A stroboscopic sample (once per mesh period after the transient).
    pub fn push_strobe(&mut self, o: &Outputs) {
        self.poincare.push((o.dte, o.dte_rate));
    }

    /// The Poincaré points (δ, dδ/dt) [m, m/s].
    pub fn poincare(&self) -> &[(f64, f64)] {
        &self.poincare
    }

    pub fn summary(&self) -> SteadySummary {
        let steady = self.rows > 0;
        let values: Vec<f64> = self.poincare.iter().map(|p| p.0).collect();
        let spectrum = if self.keep_spectrum {
            amplitude_spectrum(&self.dte, self.dt).ok()
        } else {
            None
        };
        let counted = |pick: fn((u64, u64)) -> u64| {
            self.first
                .zip(self.last)
                .map(|(a, b)| (pick(b) - pick(a), pick(b)))
        };
        SteadySummary {
            steady_rows: self.rows,
            mean_mesh_force: steady.then(|| self.force_sum / self.rows as f64),
            dte_range: steady.then_some((self.dte_min, self.dte_max)),
            contact_losses: counted(|c| c.0),
            back_flank_impacts: counted(|c| c.1),
            poincare_points: values.len(),
            distinct_poincare: distinct_points(&values, self.tolerance),
            period: sequence_period(&values, self.tolerance, MAX_PERIOD),
            tolerance: self.tolerance,
            spectrum_peak: spectrum.as_ref().and_then(Spectrum::peak),
            spectrum,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gearpair_core::{Contact, Params, Simulator};

    fn template() -> Outputs {
        Simulator::new(Params::default()).unwrap().outputs()
    }

    #[test]
    fn figures_of_a_known_signal() {
        // δ = 1e-4 + 1e-6 sin(2π 100 t), force 300 + 10 sin, sampled every 1e-4 s over
        // 0.2 s; steady from 0.1 s; one contact loss at t = 0.05 s (transient) and one at
        // 0.15 s (steady).
        let dt = 1e-4;
        let mut s = SteadyState::new(0.0, 0.1, dt, 1e-4, true);
        for i in 0..=2000 {
            let t = i as f64 * dt;
            let w = (2.0 * std::f64::consts::PI * 100.0 * t).sin();
            let losses = u64::from(t >= 0.05) + u64::from(t >= 0.15);
            let o = Outputs {
                time: t,
                dte: 1e-4 + 1e-6 * w,
                mesh_force: 300.0 + 10.0 * w,
                contact: Contact::Drive,
                contact_losses: losses,
                ..template()
            };
            s.push(&o);
            // Strobes every 1/100 s: period-1 at δ = 1e-4.
            if i % 100 == 0 && t >= 0.1 {
                s.push_strobe(&o);
            }
        }
        let m = s.summary();
        assert_eq!(m.steady_rows, 1001);
        assert!((m.mean_mesh_force.unwrap() - 300.0).abs() < 1e-9);
        let (lo, hi) = m.dte_range.unwrap();
        assert!((lo - (1e-4 - 1e-6)).abs() < 1e-12 && (hi - (1e-4 + 1e-6)).abs() < 1e-12);
        assert_eq!(m.contact_losses, Some((1, 2)));
        assert_eq!(m.back_flank_impacts, Some((0, 0)));
        assert_eq!(m.poincare_points, 11);
        assert_eq!(m.distinct_poincare, 1);
        assert_eq!(m.period, Some(1));
        assert!((m.tolerance - 1e-7).abs() < 1e-20);
        let peak = m.spectrum_peak.unwrap();
        assert!((peak.frequency - 100.0).abs() < 0.1, "{peak:?}");
        assert!((peak.amplitude - 1e-6).abs() < 1e-8, "{peak:?}");
    }

    #[test]
    fn no_steady_rows_no_figures() {
        let mut s = SteadyState::new(0.0, 1.0, 1e-3, 1e-4, false);
        s.push(&Outputs {
            time: 0.5,
            ..template()
        });
        let m = s.summary();
        assert_eq!(m.steady_rows, 0);
        assert!(m.mean_mesh_force.is_none() && m.dte_range.is_none());
        assert!(m.contact_losses.is_none() && m.spectrum.is_none());
        assert_eq!(m.poincare_points, 0);
    }

    #[test]
    fn memory_grows_with_the_stored_samples() {
        assert_eq!(SteadyState::memory_estimate(1e6, 0.0, false), 0.0);
        assert!(SteadyState::memory_estimate(1e6, 0.0, true) > 1e8);
        assert_eq!(SteadyState::memory_estimate(0.0, 1e3, false), 32e3);
    }
}
