//! Exponential propagation of the time-varying backlash models (`time_varying`,
//! `time_varying_consistent`) with a stiffness constant in each zone (`constant`,
//! `rectangular`), speed-driven: equations that are not linear in a zone, but nearly so.
//!
//! In a zone and contact mode, with the inputs held, the right-hand side f of the augmented
//! state z (the parent's 16 components) is split as f(z) = L z + N(z): L is its first-order
//! Taylor model at a reference state z_ref — the Jacobian there, with the constant column
//! such that L z_ref = f(z_ref) — and the remainder N (the centre geometry's second-order
//! terms: the turning of the line of action and the change of b_t with the bearing
//! deflections) is nonzero only in the six acceleration rows. z_ref is the static
//! equilibrium (`Model::equilibrium`) at the zone start, with (sin, cos) of the transmission
//! error's angle there. In the separated mode the mesh force is zero and f is exactly
//! affine: N vanishes but for rounding.
//!
//! A step over H (up to `MAX_SAMPLES` samples on the zone's grid) is the second-order
//! exponential Runge–Kutta method of Cox & Matthews (ETD2RK, J. Comput. Phys. 176, 2002):
//! the remainder is taken as the line N0 + u τ through N0 = N(z0) and N(z_a) at the end of
//! the exponential-Euler predictor z_a = e^{HL} z0 + H φ1(HL) N0. Its exact solution is
//! that of a linear system of the extended state (z, v, u) — v the line's value, u its
//! slope, v̇ = u, u̇ = 0, ż = L z + P v (P the six acceleration rows) — so the parent's
//! machinery carries over unchanged on 28 components: the rungs, the powers, the Taylor
//! series below the finest rung and Van Loan's block matrix for the dissipated energy. The
//! dense output at any τ is then the exact solution of the extended system, without a new
//! exponential (no interpolation of its own).
//!
//! Error control, a posteriori: the dense solution z̃ satisfies z̃' = f(z̃) + d with the
//! defect d(τ) = v(τ) − N(z̃(τ)) (rows of P), evaluated exactly at every half sample. Its
//! effect on the state, ∫ e^{(τ−s)L} P d(s) ds (the first-order error of z̃), is propagated
//! over the half samples with d linear between them (the same extended propagator, half a
//! sample at a time) and held, at every half sample and in every mechanical component, to
//! abs_tol + rel_tol |y| (the weights of Dormand–Prince's norm, §8). A step that fails is
//! not taken: Dormand–Prince takes the rest of the zone, and the next zone tries again.
//!
//! The switch functions δ ∓ b_t are nonlinear in the state: they are evaluated exactly (the
//! model's kinematics) on the dense state at every half sample, with the parent's Hermite
//! dip check between, and a bracket is refined by Illinois on the same function of the
//! dense state. The dissipated energy D: its rate is the quadratic form zᵀQz with the
//! positions pinned at z_ref (exact: Van Loan), plus the remainder r = Ḋ(z) − zᵀQz
//! (≈ 1e-5 of the mesh damping's power) by the trapezoidal rule on the half samples.
//! After a switch inside a zone the rest of the zone is Dormand–Prince's (as `varying.rs`).

// The products take the static matrices (3–6 kB each) by reference: by value they are
// copied for every product, which was a quarter of the run time (memmove, `perf`).
#![allow(clippy::op_ref)]

use super::{
    BlocksOf, COS, SIN, augmented_rhs_at, quadratic_form, rungs_and_powers, scales,
    scan_for_switch, step_record,
};
use super::{Exponential, Key, M, MAX_SAMPLES, N, N_LINEAR, ONE, V};
use crate::model::{Contact, Model, N_STATE, Segment, State};
use crate::params::{BacklashModel, StiffnessModel};
use crate::solver::{Dense, Integrator, SolverOptions, StepError, SwitchValues, ZONE_SLIVER};
use nalgebra::{SMatrix, SVector};
use std::sync::Arc;

/// First of the six acceleration rows of z (where N is nonzero).
const ACC: usize = 6;
const FORCED: usize = 6;
/// The extended state: z, then v (the remainder's line, acceleration rows), then its slope u.
const FORCE: usize = N;
const SLOPE: usize = N + FORCED;
const NE: usize = N + 2 * FORCED;
const DISSIPATED: usize = 13;
/// Components under error control (the mechanical states).
const CONTROLLED: usize = 12;

type VE = SVector<f64, NE>;
type ME = SMatrix<f64, NE, NE>;
type BigE = SMatrix<f64, { 2 * NE }, { 2 * NE }>;

/// Whether this propagation applies: a time-varying backlash model and a stiffness constant
/// in each zone (the caller checks speed-driven and adaptive steps).
pub(super) fn applies(model: &Model) -> bool {
    let d = &model.params.design;
    d.backlash_model != BacklashModel::Fixed
        && matches!(
            d.stiffness_model,
            StiffnessModel::Constant | StiffnessModel::Rectangular
        )
}

/// The blocks (A, B, E) of e^{τM} = [[A, B], [0, E]] on the extended state.
type Blocks = BlocksOf<NE>;

/// Everything precomputed for one zone, contact mode and inputs (the parent's key).
#[derive(Debug)]
pub(super) struct Propagator {
    key: Key,
    /// Scaling of the extended state (ζ = S⁻¹ z): the parent's for z, the remainder's
    /// columns balanced to the zone's fastest angular frequency.
    scale: VE,
    h: f64,
    /// Samples in the zone.
    samples: usize,
    /// L and Q (SI, 16 × 16), for the remainders N = f − L z and r = Ḋ − zᵀQz.
    l_si: M,
    q_si: M,
    /// The extended L̃ and Q̃ (scaled), for the Taylor series below the finest rung.
    l: ME,
    q: ME,
    /// e^{j h 2^-J M} for j = 1…J (coarsest, half a sample, first).
    rungs: Vec<Blocks>,
    /// e^{k h M}, k = 0…MAX_SAMPLES.
    powers: Vec<Blocks>,
    /// The z rows of E(j h/2), j = 0…2·MAX_SAMPLES: the state at every half sample from the
    /// extended start state by one 16 × 28 product (the parent's switch rows, for all of z).
    half_rows: Vec<SMatrix<f64, N, NE>>,
}

/// The zone containing `seg` as a segment starting at t = 0 at the zone start: the
/// propagator is a function of the key alone.
fn zone_segment(seg: &Segment) -> Segment {
    Segment {
        t0: 0.0,
        phase0: seg.zone_start,
        angle0: 0.0,
        ..*seg
    }
}

/// The model's state (D = 0) from z (SI).
fn state_of(z: &V) -> State {
    let mut y = [0.0; N_STATE];
    y[..N_LINEAR].copy_from_slice(&z.as_slice()[..N_LINEAR]);
    y
}

impl Propagator {
    fn build(model: &Model, opts: &SolverOptions, seg: &Segment, contact: Contact) -> Propagator {
        let key = Key::of(model, seg, contact);
        let cap = opts.zone_max_step[key.zone];
        let zones = model.stiffness.zones();
        let (start, end) = zones[key.zone.min(zones.len() - 1)];
        let length = (end - start) / seg.mesh_freq;
        let samples = (length / cap * (1.0 - 1e-12)).ceil().max(1.0);
        let h = length / samples;
        let zone = zone_segment(seg);
        let f = |z: &V| augmented_rhs_at(model, &zone, contact, 0.0, z);

        // The reference: the static equilibrium at the zone start, with the transmission
        // error's (sin, cos) there.
        let y_ref = model.equilibrium(&zone);
        let (s_ref, c_ref) = model.ste_sin_cos(0.0, &zone);
        let mut z_ref = V::zeros();
        z_ref.as_mut_slice()[..N_LINEAR].copy_from_slice(&y_ref[..N_LINEAR]);
        z_ref[SIN] = s_ref;
        z_ref[COS] = c_ref;
        z_ref[ONE] = 1.0;

        // The rows that are affine in z (velocities, W_T, the oscillator) by unit
        // perturbations, as the parent's; the acceleration rows replaced by the Taylor model.
        let mut l_si: M = super::affine_columns(|z| f(z).0);
        let f_ref = f(&z_ref).0;
        let g = &model.geom;
        // Central differences at z_ref. The steps are powers of two, so the perturbed
        // states differ from z_ref by exactly the step; the truncation error is of the
        // order (step / a0)² of the geometric terms (below 1e-18 of them), rounding about
        // 1e-12 of the entries. L need not be the exact Jacobian: N is computed with the L
        // that is used, so an error of L only moves a term into N, where the error control
        // sees it.
        let position_step = 2f64.powi(-30);
        let steps = [
            position_step,
            position_step,
            position_step / g.r_bp,
            position_step,
            position_step,
            position_step / g.r_bg,
        ];
        for j in 0..N_LINEAR {
            let d = match j {
                0..6 => steps[j],
                6..12 => steps[j - 6] * 2f64.powi(16),
                _ => 1.0,
            };
            let (mut p, mut m) = (z_ref, z_ref);
            p[j] += d;
            m[j] -= d;
            let (fp, fm) = (f(&p).0, f(&m).0);
            for i in ACC..ACC + FORCED {
                l_si[(i, j)] = (fp[i] - fm[i]) / (2.0 * d);
            }
        }
        // (s, c): f is affine in them at fixed y while the mesh force keeps its sign (the
        // consistent variant's radial force is |F| sin α ∂a/∂q), so small central
        // differences are exact but for rounding.
        for j in [SIN, COS] {
            let d = 2f64.powi(-10);
            let (mut p, mut m) = (z_ref, z_ref);
            p[j] += d;
            m[j] -= d;
            let (fp, fm) = (f(&p).0, f(&m).0);
            for i in ACC..ACC + FORCED {
                l_si[(i, j)] = (fp[i] - fm[i]) / (2.0 * d);
            }
        }
        for i in ACC..ACC + FORCED {
            let linear: f64 = (0..N)
                .filter(|&j| j != ONE)
                .map(|j| l_si[(i, j)] * z_ref[j])
                .sum();
            l_si[(i, ONE)] = f_ref[i] - linear;
        }

        // Q: Ḋ with the positions pinned at z_ref is a quadratic form of the velocities and
        // c (bearing power, c_m f₁² with f₁ linear in them there): by polarisation.
        let q_of = |z: &V| {
            let mut pinned = *z;
            pinned.as_mut_slice()[..6].copy_from_slice(&z_ref.as_slice()[..6]);
            f(&pinned).1
        };
        let q_si = quadratic_form(q_of, 6);

        // The extended system and its scaling.
        let mut l_ext = ME::zeros();
        l_ext.fixed_view_mut::<N, N>(0, 0).copy_from(&l_si);
        for i in 0..FORCED {
            l_ext[(ACC + i, FORCE + i)] = 1.0;
            l_ext[(FORCE + i, SLOPE + i)] = 1.0;
        }
        let base = scales(model, &l_si, cap);
        let omega_ref = 2.8 / cap;
        let mut scale = VE::repeat(1.0);
        scale.fixed_rows_mut::<N>(0).copy_from(&base);
        for i in 0..FORCED {
            scale[FORCE + i] = base[ACC + i] * omega_ref;
            scale[SLOPE + i] = scale[FORCE + i] * omega_ref;
        }
        let l = ME::from_fn(|i, j| l_ext[(i, j)] * scale[j] / scale[i]);
        let q = ME::from_fn(|i, j| {
            if i < N && j < N {
                q_si[(i, j)] * scale[i] * scale[j]
            } else {
                0.0
            }
        });

        // Rungs and powers as the parent's, on the extended state.
        let (rungs, powers) = rungs_and_powers(&l, &q, h, |big: BigE| big.exp());
        let half = rungs[0].e;
        let half_rows = powers
            .iter()
            .flat_map(|p| {
                let whole = p.e.fixed_rows::<N>(0).into_owned();
                [whole, (half * p.e).fixed_rows::<N>(0).into_owned()]
            })
            .collect();
        Propagator {
            key,
            scale,
            h,
            samples: samples as usize,
            half_rows,
            l_si,
            q_si,
            l,
            q,
            rungs,
            powers,
        }
    }

    /// z (SI) of the state y at time t of the segment.
    fn augmented(model: &Model, seg: &Segment, t: f64, y: &State) -> V {
        let (s, c) = model.ste_sin_cos(t, seg);
        let mut z = V::zeros();
        z.as_mut_slice()[..N_LINEAR].copy_from_slice(&y[..N_LINEAR]);
        z[SIN] = s;
        z[COS] = c;
        z[ONE] = 1.0;
        z
    }

    /// z (SI) of an extended scaled state.
    fn unscaled(&self, zeta: &VE) -> V {
        V::from_fn(|i, _| zeta[i] * self.scale[i])
    }

    /// f(z), N(z) (acceleration rows), r(z) = Ḋ − zᵀQz and the switch values, at time t.
    fn remainders(
        &self,
        model: &Model,
        seg: &Segment,
        contact: Contact,
        t: f64,
        z: &V,
    ) -> (SVector<f64, FORCED>, f64, SwitchValues) {
        let y = state_of(z);
        let (d, kin) = model.rhs_with_ste(t, &y, seg, contact, (z[SIN], z[COS]));
        let lz = self.l_si.fixed_rows::<FORCED>(ACC) * z;
        let n = SVector::<f64, FORCED>::from_fn(|i, _| d[ACC + i] - lz[i]);
        let r = d[DISSIPATED] - z.dot(&(&self.q_si * z));
        (n, r, SwitchValues::of(&kin))
    }

    /// (β, ζ) moved on by `rest` < h/2 (≤ 0: unchanged): the rungs below half a sample of
    /// its binary expansion, then the Taylor series of M below the finest rung.
    fn advance_within(&self, mut state: (VE, VE), mut rest: f64) -> (VE, VE) {
        let mut size = 0.25 * self.h;
        for rung in &self.rungs[1..] {
            if rest >= size {
                state = rung.apply(state);
                rest -= size;
            }
            size *= 0.5;
        }
        if rest > 0.0 {
            let (beta, zeta) = state;
            let (mut sb, mut sz) = (beta, zeta);
            let (mut tb, mut tz) = (beta, zeta);
            for k in 1..=14 {
                let f = rest / k as f64;
                let nb = (&self.q * &tz - self.l.tr_mul(&tb)) * f;
                tz = (&self.l * &tz) * f;
                tb = nb;
                sb += tb;
                sz += tz;
                if tz.amax() <= 1e-17 * sz.amax() && tb.amax() <= 1e-17 * sb.amax() {
                    break;
                }
            }
            state = (sb, sz);
        }
        state
    }
}

/// One step's start on the grid, everything a step and its dense output need (a pure
/// function of the step's start state and key: a cache, never state).
#[derive(Debug)]
pub(super) struct StepData {
    key: Key,
    t0: f64,
    y0: State,
    /// Samples the step covers.
    count: usize,
    /// ζ0 of the extended state: (z0, N0, u) scaled.
    ext0: VE,
    /// At the half samples j = 0…2·count: the switch values, r and its trapezoidal
    /// integral from the step start.
    switch: Vec<SwitchValues>,
    r: Vec<f64>,
    r_integral: Vec<f64>,
    /// The largest ratio of the propagated defect to abs_tol + rel_tol |y| (accept ≤ 1).
    error: f64,
}

impl StepData {
    #[allow(clippy::too_many_arguments)]
    fn new(
        p: &Propagator,
        model: &Model,
        opts: &SolverOptions,
        seg: &Segment,
        contact: Contact,
        t0: f64,
        y0: &State,
        count: usize,
    ) -> StepData {
        let z0 = Propagator::augmented(model, seg, t0, y0);
        let big_h = count as f64 * p.h;
        let (n0, r0, start) = p.remainders(model, seg, contact, t0, &z0);
        let mut ext = VE::zeros();
        for i in 0..N {
            ext[i] = z0[i] / p.scale[i];
        }
        for i in 0..FORCED {
            ext[FORCE + i] = n0[i] / p.scale[FORCE + i];
        }
        // Predictor: exponential Euler (the remainder held at N0), N at its end.
        let predicted = p.unscaled(&(&p.powers[count].e * &ext));
        let (n1, _, _) = p.remainders(model, seg, contact, t0 + big_h, &predicted);
        let slope = (n1 - n0) / big_h;
        for i in 0..FORCED {
            ext[SLOPE + i] = slope[i] / p.scale[SLOPE + i];
        }
        let halves = 2 * count;
        let half = p.rungs[0].e.fixed_rows::<N>(0).into_owned();
        let mut switch = Vec::with_capacity(halves + 1);
        let mut r = Vec::with_capacity(halves + 1);
        let mut r_integral = Vec::with_capacity(halves + 1);
        let mut defect = Vec::with_capacity(halves + 1);
        switch.push(start);
        r.push(r0);
        r_integral.push(0.0);
        defect.push(SVector::<f64, FORCED>::zeros());
        let mut error: f64 = 0.0;
        let mut propagated = V::zeros();
        let weight = |y: &V, i: usize| opts.abs_tol[i] + opts.rel_tol * y[i].abs();
        for j in 1..=halves {
            let zeta = &p.half_rows[j] * &ext;
            let tau = j as f64 * 0.5 * p.h;
            let z = V::from_fn(|i, _| zeta[i] * p.scale[i]);
            let (n, rj, sw) = p.remainders(model, seg, contact, t0 + tau, &z);
            // The defect of the dense solution: its remainder line minus the true remainder.
            let d = SVector::<f64, FORCED>::from_fn(|i, _| n0[i] + slope[i] * tau - n[i]);
            // Its effect, ∫ e^{(τ−s)L} P d(s) ds, over the last half sample (d linear there).
            let prev = defect[j - 1];
            let mut input = VE::zeros();
            input.fixed_rows_mut::<N>(0).copy_from(&propagated);
            for i in 0..FORCED {
                input[FORCE + i] = prev[i] / p.scale[FORCE + i];
                input[SLOPE + i] = (d[i] - prev[i]) / (0.5 * p.h) / p.scale[SLOPE + i];
            }
            propagated = &half * &input;
            let err = V::from_fn(|i, _| propagated[i] * p.scale[i]);
            for i in 0..CONTROLLED {
                error = error.max(err[i].abs() / weight(&z, i));
            }
            r_integral.push(r_integral[j - 1] + 0.25 * p.h * (r[j - 1] + rj));
            switch.push(sw);
            r.push(rj);
            defect.push(d);
        }
        StepData {
            key: p.key,
            t0,
            y0: *y0,
            count,
            ext0: ext,
            switch,
            r,
            r_integral,
            error,
        }
    }

    /// (β, ζ) at τ in the step: from the half sample before τ (its power, and the half
    /// rung for an odd one), then the finer rungs of the rest's binary expansion and the
    /// Taylor series below the finest (as the parent's `advance`).
    fn at(&self, p: &Propagator, tau: f64) -> (VE, VE) {
        let j = ((tau / (0.5 * p.h)) as usize).min(2 * self.count);
        let rest = tau - j as f64 * 0.5 * p.h;
        let power = &p.powers[j / 2];
        let whole = (&power.b * &self.ext0, &power.e * &self.ext0);
        let node = if j.is_multiple_of(2) {
            whole
        } else {
            p.rungs[0].apply(whole)
        };
        p.advance_within(node, rest)
    }

    /// The mechanical state (D = 0) at τ in the step.
    fn mechanical(&self, p: &Propagator, tau: f64) -> V {
        p.unscaled(&self.at(p, tau).1)
    }

    /// The full state at τ in the step: D from Van Loan's part and the remainder's
    /// trapezoidal integral (to the half sample before τ, then over the rest).
    fn full(
        &self,
        p: &Propagator,
        model: &Model,
        seg: &Segment,
        contact: Contact,
        tau: f64,
    ) -> State {
        let (beta, zeta) = self.at(p, tau);
        let z = p.unscaled(&zeta);
        let j = ((tau / (0.5 * p.h)) as usize).min(2 * self.count);
        let rest = tau - j as f64 * 0.5 * p.h;
        let mut r_int = self.r_integral[j];
        if rest > 0.0 {
            let (_, r_tau, _) = p.remainders(model, seg, contact, self.t0 + tau, &z);
            r_int += 0.5 * rest * (self.r[j] + r_tau);
        }
        let mut y = state_of(&z);
        y[DISSIPATED] = self.y0[DISSIPATED] + zeta.dot(&beta) + r_int;
        y
    }
}

/// The time of sample node `i` of the zone (one expression for every use).
fn node_time(p: &Propagator, seg: &Segment, i: usize) -> f64 {
    seg.t0 + i as f64 * p.h
}

impl Exponential {
    fn semilinear_propagator(
        &mut self,
        model: &Model,
        opts: &SolverOptions,
        seg: &Segment,
        contact: Contact,
    ) -> Arc<Propagator> {
        let key = Key::of(model, seg, contact);
        if let Some(p) = self.semilinear.iter().find(|p| p.key == key) {
            return p.clone();
        }
        if self.semilinear.len() >= super::CACHE_ENTRIES {
            self.semilinear.clear();
        }
        let p = Arc::new(Propagator::build(model, opts, seg, contact));
        self.semilinear.push(p.clone());
        p
    }

    /// The grid step starting at `t` (bit for bit), if the segment starts at its zone start.
    fn semilinear_grid_step(p: &Propagator, seg: &Segment, t: f64) -> Option<usize> {
        if seg.phase0 != seg.zone_start {
            return None;
        }
        let step = ((t - seg.t0) / (p.h * MAX_SAMPLES as f64)).round();
        if step < 0.0 || step as usize * MAX_SAMPLES >= p.samples {
            return None;
        }
        let step = step as usize;
        (node_time(p, seg, step * MAX_SAMPLES) == t).then_some(step)
    }

    /// The step data from (t0, y0) on grid step `step` (cached: the last one made).
    #[allow(clippy::too_many_arguments)]
    fn semilinear_data(
        &mut self,
        p: &Propagator,
        model: &Model,
        opts: &SolverOptions,
        seg: &Segment,
        contact: Contact,
        t0: f64,
        y0: &State,
        step: usize,
    ) -> Arc<StepData> {
        let same = |d: &StepData| {
            d.key == p.key
                && d.t0.to_bits() == t0.to_bits()
                && d.y0.iter().zip(y0).all(|(a, b)| a.to_bits() == b.to_bits())
        };
        if let Some(d) = self.semilinear_last.as_ref().filter(|d| same(d)) {
            return d.clone();
        }
        let count = (p.samples - step * MAX_SAMPLES).min(MAX_SAMPLES);
        let d = Arc::new(StepData::new(p, model, opts, seg, contact, t0, y0, count));
        self.semilinear_last = Some(d.clone());
        d
    }

    /// The state at `t` inside the step `dense` (made by `semilinear_step`).
    pub(super) fn semilinear_eval(
        &mut self,
        model: &Model,
        opts: &SolverOptions,
        dense: &Dense,
        t: f64,
    ) -> Option<State> {
        if dense.seg.mesh_freq <= 0.0 {
            return None;
        }
        let p = self.semilinear_propagator(model, opts, &dense.seg, dense.contact);
        let step = Self::semilinear_grid_step(&p, &dense.seg, dense.t0)?;
        let data = self.semilinear_data(
            &p,
            model,
            opts,
            &dense.seg,
            dense.contact,
            dense.t0,
            &dense.rc[0],
            step,
        );
        let tau = (t - dense.t0).max(0.0);
        Some(data.full(&p, model, &dense.seg, dense.contact, tau))
    }

    /// One step of the semilinear propagation, or Dormand–Prince's where it does not apply
    /// (off the grid, standstill) or its error estimate fails.
    pub(super) fn semilinear_step(
        &mut self,
        it: &mut Integrator,
        model: &Model,
        opts: &SolverOptions,
    ) -> Result<(), StepError> {
        let t_zone = it.seg.zone_end_time();
        let room = t_zone - it.t;
        if room <= ZONE_SLIVER * it.t.abs().max(1e-3) {
            it.t = it.t.max(t_zone);
            it.next_zone(model);
            return Ok(());
        }
        if it.seg.mesh_freq <= 0.0 {
            return it.step(model, opts);
        }
        let p = self.semilinear_propagator(model, opts, &it.seg, it.contact);
        let Some(step) = Self::semilinear_grid_step(&p, &it.seg, it.t) else {
            return it.step(model, opts);
        };
        let (t0, y0, seg, contact) = (it.t, it.y, it.seg, it.contact);
        if y0.iter().any(|v| !v.is_finite()) {
            return Err(StepError::NonFinite(t0));
        }
        // Outside its mode at the start (rounding at a boundary): switch now, as the parent.
        let start = SwitchValues::of(&model.kinematics(t0, &y0, &seg));
        if start.watched(contact).0.iter().any(|&g| g < 0.0) {
            it.step_start = None;
            it.switch_to(model, t0, start.mode());
            return Ok(());
        }
        let data = self.semilinear_data(&p, model, opts, &seg, contact, t0, &y0, step);
        it.counters.rhs_evals += 2 + 2 * data.count as u64;
        // (A NaN estimate declines too.)
        let accepted = data.error <= 1.0;
        if !accepted {
            // Declined: Dormand–Prince from here to the zone end, its first stage anew (the
            // exponential steps do not keep it).
            it.step_start = None;
            it.k1 = model.rhs(t0, &y0, &seg, contact);
            it.counters.rhs_evals += 1;
            return it.step(model, opts);
        }
        it.step_start = None;
        let first = step * MAX_SAMPLES;
        let count = data.count;
        let last_step = first + count == p.samples;
        let t1 = if last_step {
            t_zone
        } else {
            node_time(&p, &seg, first + count)
        };
        let tau_end = t1 - t0;
        let sample = |j: usize| -> (f64, SwitchValues) {
            let tau = if j == 2 * count {
                tau_end
            } else {
                j as f64 * 0.5 * p.h
            };
            (tau, data.switch[j])
        };
        // The switch functions on the dense state, exactly (the start check of the next
        // step sees the state just past a located switch bit for bit).
        let watch = |tau: f64, which: usize| {
            let y = state_of(&data.mechanical(&p, tau));
            SwitchValues::of(&model.kinematics(t0 + tau, &y, &seg))
                .watched(contact)
                .0[which]
        };
        let hit = scan_for_switch(
            2 * count,
            start,
            sample,
            contact,
            &watch,
            t0,
            opts.event_tol,
        );
        let dense = step_record(t0, tau_end, t1, y0, contact, seg, it.counters);
        it.counters.steps += 1;
        match hit {
            Some((t_switch, which)) => {
                it.y = data.full(&p, model, &seg, contact, t_switch - t0);
                let mut dense = dense;
                dense.t_end = t_switch;
                it.dense = Some(dense);
                let to = crate::solver::mode_after_crossing(contact, which);
                // The rest of the zone is off the grid: Dormand–Prince from here.
                it.switch_to(model, t_switch, to);
            }
            None => {
                let (beta, zeta) = p.powers[count].apply((VE::zeros(), data.ext0));
                let mut y1 = state_of(&p.unscaled(&zeta));
                y1[DISSIPATED] = y0[DISSIPATED] + zeta.dot(&beta) + data.r_integral[2 * count];
                if y1.iter().any(|v| !v.is_finite()) {
                    return Err(StepError::NonFinite(t0));
                }
                it.dense = Some(dense);
                it.t = t1;
                it.y = y1;
                if last_step {
                    it.next_zone(model);
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{IntegratorChoice, Params};

    /// L is the first-order Taylor model at z_ref: N vanishes there (to rounding) and grows
    /// quadratically away from it — doubling a displacement of a bearing quadruples N.
    #[test]
    fn the_remainder_is_second_order_about_the_reference() {
        for b in [
            BacklashModel::TimeVarying,
            BacklashModel::TimeVaryingConsistent,
        ] {
            let mut params = Params::default();
            params.design.backlash_model = b;
            params.design.stiffness_model = StiffnessModel::Rectangular;
            params.solver.integrator = IntegratorChoice::Exponential;
            let sim = crate::Simulator::new(params).unwrap();
            let (model, opts) = (sim.model(), sim.solver_options());
            let op = &model.params.operating_point;
            let seg = model.segment(
                0.0,
                0.0,
                0.0,
                op.pinion_speed,
                op.drive_torque,
                model.default_load_torque(),
            );
            let p = Propagator::build(model, opts, &seg, Contact::Drive);
            let zone = zone_segment(&seg);
            let z_ref = Propagator::augmented(model, &zone, 0.0, &model.equilibrium(&zone));
            let norm = |z: &V| p.remainders(model, &zone, Contact::Drive, 0.0, z).0.amax();
            // The accelerations' scale: the mesh force over the pinion's mass, ≈ 300 m/s².
            let scale = (p.l_si * z_ref).rows(ACC, FORCED).amax();
            assert!(norm(&z_ref) < 1e-12 * scale, "{b:?}: {:e}", norm(&z_ref));
            for j in [0, 1, 3, 4] {
                let at = |d: f64| {
                    let mut z = z_ref;
                    z[j] += d;
                    norm(&z)
                };
                // Small enough that the mesh force keeps its sign (a micron of y_g moves it
                // by ≈ 190 N of the static 315 N).
                let (one, two) = (at(2.5e-7), at(5e-7));
                assert!(
                    one > 1e-8 * scale && one < 1e-3 * scale,
                    "{b:?} {j}: {one:e}"
                );
                assert!((two / one - 4.0).abs() < 0.05, "{b:?} {j}: {one:e} {two:e}");
            }
        }
    }
}
