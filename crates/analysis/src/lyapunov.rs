//! Largest Lyapunov exponent of a running simulation by two-trajectory renormalisation
//! (Benettin, Galgani, Giorgilli & Strelcyn 1980), made valid for the piecewise-smooth gear
//! pair by integrating *both* trajectories with the event-locating [`Simulator`].
//!
//! A shadow copy of the simulation starts a distance `d0` away from the main trajectory.
//! After each renormalisation interval (one mesh period in the sweep) the distance `d` is
//! measured, `ln(d / d0)` is accumulated, and the shadow is put back at distance `d0` along
//! the current separation direction. λ = Σ ln(d/d0) / (averaged time).
//!
//! Why this handles the contact switches: each trajectory locates its own switches
//! (|δ| = b_t) to `event_tol` and changes its equations there, so when the main and shadow
//! trajectories switch at slightly different times, their difference afterwards contains
//! exactly the jump of the linearised flow across the switching surface (the saltation
//! matrix) to first order in `d0`. A variational equation integrated along the main
//! trajectory alone would miss that jump. The finite difference is valid while both
//! trajectories cross the same switching surfaces in each interval, i.e. away from grazing
//! by more than about `d0`.
//!
//! Two things are specific to this model:
//! - **The rigid-body rotation is factored out.** The equations depend on θ_p, θ_g only
//!   through the torsion s = r_bp θ_p − r_bg θ_g; a common rotation (and, with balanced
//!   torques, a common spin) is neutral and would make the largest exponent 0 at every
//!   speed. Distances are measured in the 10 reduced coordinates
//!   (x_p, y_p, x_g, y_g, s and their rates), and perturbations are applied with zero
//!   rigid-body momentum (θ_p = s m_e r_bp / I_p, θ_g = −s m_e r_bg / I_g).
//! - **One length scale.** Displacements are in metres, velocities are divided by
//!   ω_ref = 2π f₁ (lowest natural frequency), as the integrator's error control does, so
//!   a velocity counts as much as the displacement amplitude it would produce in the
//!   slowest mode.
//!
//! A reference copy of the main trajectory is restarted with the shadow at every
//! renormalisation, so that both sides of the difference are integrated from the same
//! instant with the same step-size history: the difference is then the response to the
//! perturbation, not the mismatch between two step grids (which is of the order of the
//! integration error and would swamp a strongly contracted `d`).

use crate::contact::{ContactCheck, SpeedError};
use gearpair_core::model::Model;
use gearpair_core::simulator::Simulator;
use std::f64::consts::PI;

/// Number of reduced coordinates (rigid-body rotation and spin removed).
pub const REDUCED: usize = 10;

/// The reduced, consistently scaled coordinates in which separations are measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TangentMetric {
    r_bp: f64,
    r_bg: f64,
    /// θ_p and −θ_g per unit torsion for a motion without rigid-body momentum.
    rot_p: f64,
    rot_g: f64,
    /// Velocity scale ω_ref (rad/s) = 2π f₁.
    pub w_ref: f64,
}

impl TangentMetric {
    pub fn new(model: &Model) -> TangentMetric {
        let g = &model.geom;
        // A velocity scale only: the nominal-geometry modes, as the integrator's tolerances.
        let modes = gearpair_core::modal::natural_modes_at(model, model.stiffness.mean());
        let f1 = modes.first().map_or(1e3, |m| m.frequency_hz);
        let m_e = model.mass_equivalent;
        TangentMetric {
            r_bp: g.r_bp,
            r_bg: g.r_bg,
            rot_p: m_e * g.r_bp / model.inertia_p,
            rot_g: m_e * g.r_bg / model.inertia_g,
            w_ref: 2.0 * PI * f1,
        }
    }

    /// Reduced coordinates of a state (the first 12 components are used): x_p, y_p, x_g,
    /// y_g, s, then their rates divided by ω_ref. All in metres.
    pub fn reduce(&self, y: &[f64]) -> [f64; REDUCED] {
        let w = 1.0 / self.w_ref;
        [
            y[0],
            y[1],
            y[3],
            y[4],
            self.r_bp * y[2] - self.r_bg * y[5],
            y[6] * w,
            y[7] * w,
            y[9] * w,
            y[10] * w,
            (self.r_bp * y[8] - self.r_bg * y[11]) * w,
        ]
    }

    /// The 12-component state perturbation with reduced coordinates `dz` and no rigid-body
    /// rotation or momentum (`reduce(lift(dz)) == dz`).
    pub fn lift(&self, dz: &[f64; REDUCED]) -> [f64; 12] {
        let w = self.w_ref;
        [
            dz[0],
            dz[1],
            self.rot_p * dz[4],
            dz[2],
            dz[3],
            -self.rot_g * dz[4],
            dz[5] * w,
            dz[6] * w,
            self.rot_p * dz[9] * w,
            dz[7] * w,
            dz[8] * w,
            -self.rot_g * dz[9] * w,
        ]
    }
}

fn norm(z: &[f64; REDUCED]) -> f64 {
    z.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// Settings of the exponent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LyapunovConfig {
    /// Separation after each renormalisation, in the scaled reduced norm (m).
    pub d0: f64,
    /// Mesh periods the perturbation runs before the record starts, not averaged, so that
    /// it turns into the most unstable direction first.
    pub align_periods: u32,
}

impl Default for LyapunovConfig {
    fn default() -> Self {
        LyapunovConfig {
            d0: 1e-8,
            align_periods: 20,
        }
    }
}

/// A Benettin estimator following a main simulation.
#[derive(Debug, Clone)]
pub struct Lyapunov {
    metric: TangentMetric,
    d0: f64,
    /// Main trajectory restarted at the last renormalisation.
    reference: Simulator,
    /// Perturbed trajectory, started with `reference`.
    shadow: Simulator,
    sum_log: f64,
    averaged_time: f64,
    intervals: u64,
    /// Accepted steps of the reference and the shadow.
    steps: u64,
    /// Renormalisations at which one of the pair's contact state disagreed (slightly) with
    /// its δ and b_t (see [`ContactCheck`]).
    mismatches: u64,
}

impl Lyapunov {
    /// Starts a shadow of `main` at the distance `d0` along a fixed direction (equal
    /// components in the reduced coordinates: every mode is excited).
    pub fn start(main: &Simulator, d0: f64) -> Result<Lyapunov, SpeedError> {
        let metric = TangentMetric::new(main.model());
        let u = [1.0 / (REDUCED as f64).sqrt(); REDUCED];
        let (reference, shadow) = Self::pair(main, &metric, &u, d0)?;
        Ok(Lyapunov {
            metric,
            d0,
            reference,
            shadow,
            sum_log: 0.0,
            averaged_time: 0.0,
            intervals: 0,
            steps: 0,
            mismatches: 0,
        })
    }

    fn pair(
        main: &Simulator,
        metric: &TangentMetric,
        u: &[f64; REDUCED],
        d0: f64,
    ) -> Result<(Simulator, Simulator), SpeedError> {
        let y = main.state();
        let mut q = [0.0; 12];
        q.copy_from_slice(&y[..12]);
        let mut reference = main.clone();
        reference.set_state(&q)?;
        let dz = u.map(|v| v * d0);
        let dq = metric.lift(&dz);
        let mut shadow = reference.clone();
        let mut p = q;
        for (pi, di) in p.iter_mut().zip(dq) {
            *pi += di;
        }
        shadow.set_state(&p)?;
        Ok((reference, shadow))
    }

    /// Advances the pair to the main simulation's time, measures the separation, adds
    /// `ln(d/d0)` to the average when `average` is true, and restarts the pair from `main`
    /// with the separation rescaled to `d0` along its current direction.
    pub fn renormalise(&mut self, main: &Simulator, average: bool) -> Result<(), SpeedError> {
        let t = main.time();
        let t0 = self.reference.time();
        let steps0 = self.reference.counters().steps + self.shadow.counters().steps;
        self.reference.advance_to(t)?;
        self.shadow.advance_to(t)?;
        self.steps += self.reference.counters().steps + self.shadow.counters().steps - steps0;
        let checker = ContactCheck::for_params(main.params());
        for sim in [&self.reference, &self.shadow] {
            self.mismatches += u64::from(checker.check(&sim.outputs())?);
        }
        let a = self.metric.reduce(&self.reference.state());
        let b = self.metric.reduce(&self.shadow.state());
        let mut diff = [0.0; REDUCED];
        for i in 0..REDUCED {
            diff[i] = b[i] - a[i];
        }
        let d = norm(&diff);
        // A separation of exactly 0 cannot be renormalised; it would take a contraction of
        // ~300 decades in one interval. Keep the old direction and count it as that floor.
        let u = if d > 0.0 && d.is_finite() {
            diff.map(|v| v / d)
        } else {
            [1.0 / (REDUCED as f64).sqrt(); REDUCED]
        };
        if average {
            self.sum_log += (d.max(f64::MIN_POSITIVE) / self.d0).ln();
            self.averaged_time += t - t0;
            self.intervals += 1;
        }
        (self.reference, self.shadow) = Self::pair(main, &self.metric, &u, self.d0)?;
        Ok(())
    }

    /// λ (1/s) over the averaged intervals (None before the first one).
    pub fn exponent(&self) -> Option<f64> {
        (self.averaged_time > 0.0).then(|| self.sum_log / self.averaged_time)
    }

    /// Accepted integration steps of the two extra trajectories so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    pub fn mismatches(&self) -> u64 {
        self.mismatches
    }

    pub fn intervals(&self) -> u64 {
        self.intervals
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bifurcation::{SweepConfig, SweepMode, sweep};
    use crate::variables::variable;
    use gearpair_core::{BacklashModel, Params, StiffnessModel};
    use nalgebra::{Complex, DMatrix, DVector};
    use std::sync::atomic::AtomicBool;

    /// First-order matrix of the linearised pair in the reduced coordinates
    /// (x_p, y_p, x_g, y_g, s) and their rates, teeth in contact, mean stiffness:
    /// M q̈ + C q̇ + K q = 0 with M = diag(m_p, m_p, m_g, m_g, m_e),
    /// K = diag(k_b, 0) + k̄ g gᵀ, C = diag(c_b, 0) + c_m g gᵀ,
    /// g = ∂δ/∂q = (sin α0, cos α0, −sin α0, −cos α0, 1). Built here from the model's
    /// constants, independently of the integrator.
    fn reduced_state_matrix(model: &Model) -> DMatrix<f64> {
        let (s, c) = model.geom.alpha0.sin_cos();
        let g = [s, c, -s, -c, 1.0];
        let m = [
            model.mass_p,
            model.mass_p,
            model.mass_g,
            model.mass_g,
            model.mass_equivalent,
        ];
        let k_mean = model.stiffness.mean();
        let mut a = DMatrix::zeros(10, 10);
        for i in 0..5 {
            a[(i, 5 + i)] = 1.0;
            for j in 0..5 {
                let mut k = k_mean * g[i] * g[j];
                let mut d = model.mesh_damping * g[i] * g[j];
                if i == j && i < 4 {
                    k += model.bearing_k[i];
                    d += model.bearing_c[i];
                }
                a[(5 + i, j)] = -k / m[i];
                a[(5 + i, 5 + j)] = -d / m[i];
            }
        }
        a
    }

    /// The eigenvalue of largest modulus (`by_modulus`) or largest real part, and the
    /// ratio κ = σ_max/σ_min of [Re v, Im v] of its eigenvector v in the metric's scaling:
    /// along the dominant mode the renormalised length oscillates within a factor κ, so a
    /// Benettin estimate over a time T differs from the exponent by at most ln(κ)/T once
    /// the other modes have died out.
    fn dominant(a: &DMatrix<f64>, by_modulus: bool, w_ref: f64) -> (Complex<f64>, f64) {
        let eig = a.complex_eigenvalues();
        let key = |z: &Complex<f64>| if by_modulus { z.norm() } else { z.re };
        let lambda = *eig.iter().max_by(|x, y| key(x).total_cmp(&key(y))).unwrap();
        // Eigenvector by inverse iteration with a slightly shifted eigenvalue.
        let n = a.nrows();
        let shift = lambda + Complex::new(1e-9 * lambda.norm().max(1e-30), 0.0);
        let ac = a.map(|v| Complex::new(v, 0.0)) - DMatrix::identity(n, n) * shift;
        let lu = ac.lu();
        let mut v = DVector::from_element(n, Complex::new(1.0, 0.0));
        for _ in 0..3 {
            v = lu.solve(&v).unwrap();
            let norm = v.norm();
            v /= Complex::new(norm, 0.0);
        }
        // Scale the velocity half (state matrices) as the metric does.
        let scaled: Vec<Complex<f64>> = if by_modulus {
            v.iter().copied().collect()
        } else {
            v.iter()
                .enumerate()
                .map(|(i, z)| if i >= 5 { z / w_ref } else { *z })
                .collect()
        };
        let pair = DMatrix::from_fn(
            n,
            2,
            |i, j| {
                if j == 0 { scaled[i].re } else { scaled[i].im }
            },
        );
        let sv = pair.singular_values();
        let (hi, lo) = (sv.max(), sv.min());
        let kappa = if lo > 1e-12 * hi { hi / lo } else { 1.0 };
        (lambda, kappa)
    }

    fn lyap_config(params: Params, speeds: Vec<f64>) -> SweepConfig {
        let mut cfg = SweepConfig::new(params, *variable("dte").unwrap());
        cfg.models = vec![BacklashModel::Fixed];
        cfg.speeds_rpm = speeds;
        cfg.transient_periods = 60;
        cfg.record_periods = 100;
        cfg.max_sample_step = 1e-4;
        cfg.mode = SweepMode::Independent;
        cfg.lyapunov = Some(LyapunovConfig::default());
        cfg
    }

    #[test]
    fn reduce_inverts_lift_and_ignores_the_rigid_rotation() {
        let model = Model::new(&Params::default()).unwrap();
        let m = TangentMetric::new(&model);
        let dz: [f64; REDUCED] = std::array::from_fn(|i| 1e-6 * (i as f64 + 1.0));
        let back = m.reduce(&m.lift(&dz));
        for i in 0..REDUCED {
            assert!(
                (back[i] - dz[i]).abs() < 1e-18,
                "{i}: {} vs {}",
                back[i],
                dz[i]
            );
        }
        // A rigid rotation and spin (θ_p, θ_g ∝ 1/r_bp, 1/r_bg) changes nothing.
        let mut y = [0.0; 12];
        let g = &model.geom;
        y[2] = 1e-3 / g.r_bp;
        y[5] = 1e-3 / g.r_bg;
        y[8] = 5.0 / g.r_bp;
        y[11] = 5.0 / g.r_bg;
        assert!(m.reduce(&y).iter().all(|v| v.abs() < 1e-18));
        // The lifted perturbation carries no rigid-body momentum.
        let q = m.lift(&dz);
        let momentum = model.inertia_p * q[8] / g.r_bp + model.inertia_g * q[11] / g.r_bg;
        assert!(momentum.abs() < 1e-12 * (model.inertia_p * q[8] / g.r_bp).abs());
    }

    /// Constant stiffness, fixed backlash, a drive torque that keeps the teeth pressed
    /// together: the pair is linear and time-invariant, so the largest exponent is the
    /// real part of the least damped eigenvalue of the state matrix, at every speed.
    #[test]
    fn linear_pair_gives_the_least_damped_modal_decay_rate() {
        let mut params = Params::default();
        params.design.stiffness_model = StiffnessModel::Constant;
        params.design.transmission_error_amplitude = 1e-6;
        params.operating_point.drive_torque = 50.0;
        let model = Model::new(&params).unwrap();
        let metric = TangentMetric::new(&model);
        let (lambda, kappa) = dominant(&reduced_state_matrix(&model), false, metric.w_ref);
        assert!(lambda.re < -100.0, "sanity: {lambda}");
        let cfg = lyap_config(params, vec![600.0, 2500.0]);
        let results = sweep(&cfg, &|| {}, &AtomicBool::new(false)).unwrap();
        for r in &results {
            assert!(r.error.is_none(), "{:?}", r.error);
            assert_eq!(r.contact_losses_per_period, 0.0, "premise: no contact loss");
            let est = r.lyapunov.unwrap();
            let t_avg = cfg.record_periods as f64 * 60.0 / (27.0 * r.pinion_speed_rpm);
            // ln(κ)/T from the oscillation along the dominant mode, plus 1 % for what is
            // left of the second least damped mode after the alignment periods.
            let tol = kappa.ln() / t_avg + 0.01 * lambda.re.abs();
            assert!(
                (est - lambda.re).abs() < tol,
                "{} rpm: λ = {est} 1/s, expected {} ± {tol} (κ = {kappa})",
                r.pinion_speed_rpm,
                lambda.re
            );
        }
    }

    /// Spectral radius of the one-period map of a periodic orbit, from finite differences
    /// of two event-located trajectories per reduced direction (Floquet multipliers).
    fn floquet_exponent(params: Params, transient: u32, h: f64) -> (f64, f64) {
        let mut sim = Simulator::new(params).unwrap();
        let period = sim.mesh_period();
        sim.advance_to(transient as f64 * period).unwrap();
        let metric = TangentMetric::new(sim.model());
        let mut q = [0.0; 12];
        q.copy_from_slice(&sim.state()[..12]);
        let t1 = sim.time() + period;
        let run = |dz: &[f64; REDUCED]| {
            let mut s = sim.clone();
            let mut p = q;
            for (pi, di) in p.iter_mut().zip(metric.lift(dz)) {
                *pi += di;
            }
            s.set_state(&p).unwrap();
            s.advance_to(t1).unwrap();
            metric.reduce(&s.state())
        };
        let base = run(&[0.0; REDUCED]);
        let mut monodromy = DMatrix::zeros(REDUCED, REDUCED);
        for j in 0..REDUCED {
            let mut dz = [0.0; REDUCED];
            dz[j] = h;
            let col = run(&dz);
            for i in 0..REDUCED {
                monodromy[(i, j)] = (col[i] - base[i]) / h;
            }
        }
        let (mu, kappa) = dominant(&monodromy, true, 1.0);
        (mu.norm().ln() / period, kappa)
    }

    /// A period-1 orbit with one contact loss per mesh period: the exponent is negative,
    /// and equals the Floquet exponent ln|μ|/T of the one-period map built column by
    /// column (a different computation through the same switches).
    #[test]
    fn periodic_impacting_orbit_has_the_floquet_exponent() {
        let speed = 4500.0;
        let mut params = Params::default();
        params.operating_point.pinion_speed = gearpair_core::units::rpm_to_rad_s(speed);
        let mut cfg = lyap_config(params.clone(), vec![speed]);
        cfg.transient_periods = 300;
        let r = &sweep(&cfg, &|| {}, &AtomicBool::new(false)).unwrap()[0];
        assert!(r.error.is_none(), "{:?}", r.error);
        assert_eq!(r.period, Some(1));
        assert!(
            r.contact_losses_per_period >= 1.0,
            "premise: the teeth separate"
        );
        let est = r.lyapunov.unwrap();
        assert!(est < -50.0, "λ = {est} 1/s");
        let (floquet, kappa) = floquet_exponent(params, 400, 1e-8);
        let t_avg = cfg.record_periods as f64 * 60.0 / (27.0 * speed);
        let tol = kappa.ln() / t_avg + 0.02 * floquet.abs();
        assert!(
            (est - floquet).abs() < tol,
            "Benettin {est} vs Floquet {floquet} 1/s (tolerance {tol}, κ = {kappa})"
        );
    }

    #[test]
    fn exponent_does_not_depend_on_d0_in_its_linear_range() {
        // Near-linear dependence on d0 would show as a drift between decades.
        let mut params = Params::default();
        params.operating_point.pinion_speed = gearpair_core::units::rpm_to_rad_s(4500.0);
        let run = |d0: f64| {
            let mut cfg = lyap_config(params.clone(), vec![4500.0]);
            cfg.lyapunov = Some(LyapunovConfig {
                d0,
                align_periods: 20,
            });
            sweep(&cfg, &|| {}, &AtomicBool::new(false)).unwrap()[0]
                .lyapunov
                .unwrap()
        };
        let (a, b) = (run(1e-9), run(1e-8));
        assert!((a - b).abs() < 0.01 * a.abs(), "{a} vs {b}");
    }
}
