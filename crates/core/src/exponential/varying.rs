//! Exponential propagation where the equations are linear but not constant between switches:
//! fixed backlash with the potential-energy or the harmonic mesh stiffness. In a zone and
//! contact mode, with the inputs held, the augmented system (the 13 linear states, sin and
//! cos of the transmission error's angle, 1; see the parent module) is ż = L(τ) z with
//! L(τ) = L₀ + k_m(φ(τ)) L₁: affine in the mesh stiffness, which varies smoothly over the
//! zone. Nothing of it depends on the state, so its propagators depend only on the zone,
//! the mode and the inputs — the parent's cache key — and at constant inputs every mesh
//! period reuses them (`docs/model.md` §8a).
//!
//! Why Magnus and not an exponential Runge–Kutta method on a frozen operator: freezing
//! L at one stiffness per sub-interval leaves the stiffness variation times the whole mesh
//! deflection (2 µm at the defaults) as the explicit remainder, whose stage values an
//! exponential Runge–Kutta method must interpolate across the stiff mode's oscillation; the
//! system is linear, so its flow over a sample is a matrix that can be computed once, to
//! the tolerance, before any state is known. Over each sample (the parent's spacing: at
//! most the zone's step cap) the propagator is the sixth-order Magnus integrator with three
//! Gauss points (Blanes, Casas & Ros 2000; Blanes, Casas, Oteo & Ros, "The Magnus expansion
//! and some of its applications", Phys. Rep. 470, 2009, §4.3; see `omega6_weights`),
//! applied in q equal sub-steps, where q is the first of 2, 3, 4, 6, 8, … whose
//! propagators agree with those of 2q sub-steps to a tenth of the tolerances on the zone's
//! first, middle and last sample (an a-priori test, state-independent: chunking and
//! serialised states cannot change it). Because L is affine in k_m, every bracket of the
//! exponent is a combination of ten matrices fixed per key (`Basis`): forming Ω is ten
//! scaled additions. Sixth order rather than the fourth, because each sub-step's block
//! exponential is the cost (`expm.rs`): at the defaults q = 3 (q = 2 misses the bound by
//! 6×), where the fourth-order version took 8.
//!
//! The dissipated energy D rides along as in the parent (Van Loan's block matrix
//! [[−Lᵀ, Q], [0, L]], whose Magnus propagator carries ∫ zᵀ Q z); Q does not depend on
//! k_m (bearing damping and c_m δ̇²).
//!
//! Steps start at a zone start and cover up to `MAX_SAMPLES` samples on a grid fixed in the
//! zone, so that their propagators are products of the per-sample ones (precomputed per
//! step of the grid). The switch functions are checked at every half sample from
//! precomputed rows, with the parent's Hermite dip check between them. The state inside a
//! step (dense output, switch location) comes from the sub-step node before it and a
//! sixth-order Magnus step over the rest, its exponential applied to the state by a Taylor
//! series (no matrix exponential per call); D there by the same series on Van Loan's block
//! exponent applied to (β, ζ) (no interpolation: a sub-step spans a third of a sample at
//! the defaults, too long for a cubic in D). After a contact switch inside a zone (or from an
//! input change, which restarts the integrator mid-zone) the rest of the zone is off the
//! grid: Dormand–Prince takes it, and the next zone starts on the grid again.

use super::{Blocks, Exponential, Key, M, MAX_SAMPLES, N, ONE, V, expm};
use super::{
    affine_columns, augmented_rhs_at, dissipation_form, scales, scan_for_switch, step_record,
};
use crate::model::{Contact, Model, N_STATE, Segment, State};
use crate::solver::{Dense, Integrator, SolverOptions, StepError, SwitchValues, ZONE_SLIVER};
use nalgebra::{SMatrix, SVector};
use std::sync::Arc;

type Big = SMatrix<f64, { 2 * N }, { 2 * N }>;

/// Index of the dissipated energy D in the model's state.
const DISSIPATED: usize = 13;
/// Components of z under the a-priori accuracy test (the mechanical states).
const CONTROLLED: usize = 12;
/// Magnus sub-steps per sample at most (the defaults take 3): beyond, the zone is
/// declined (Dormand–Prince), as it is where rounding keeps the test from passing.
const MAX_SUBSTEPS: usize = 64;
/// Magnus sub-steps per sample at least: 2, so that the dense output's Magnus step spans
/// at most half a sample (one step over a whole sample is still pre-asymptotic).
const MIN_SUBSTEPS: usize = 2;

/// The sub-step counts tried in turn: 2, 3, 4, 6, 8, 12, … (steps of 3/2 and 4/3: at the
/// sixth order a factor 3/2 cuts the error 11-fold, so the count need not overshoot by 2).
fn next_substeps(q: usize) -> usize {
    if q.is_power_of_two() {
        q / 2 * 3
    } else {
        q / 3 * 4
    }
}
/// Fraction of the tolerances the sample propagators are held to (per sample).
const PROPAGATOR_SHARE: f64 = 0.1;
/// Gauss–Legendre nodes on [0, 1] for three points: ½ − √15/10, ½, ½ + √15/10.
const GAUSS_OFFSET: f64 = 0.387_298_334_620_741_7;
/// √15 / 3 (α₂ of the sixth-order step).
const SQRT15_OVER_3: f64 = 1.290_994_448_735_805_6;
/// The dense output's Taylor series is applied in pieces of ‖Ω‖_F at most this (e^Ω =
/// (e^{Ω/m})^m): its largest term, ‖Ω‖^k / k!, stays below 8⁸/8! ≈ 400, so that rounding
/// loses less than three digits, and 60 terms reach 1e-17.
const TAYLOR_PIECE: f64 = 8.0;

/// The ten matrices the sixth-order Magnus exponent of an affine L(τ) = L₀ + k(τ) L₁ is a
/// combination of: L₀, L₁, C = [L₁, L₀], D₀ = [L₀, C], D₁ = [L₁, C], T₀₀ = [L₀, D₀],
/// T₀₁ = [L₁, D₀] (= [L₀, D₁] by Jacobi's identity), T₁₁ = [L₁, D₁], U₀ = [C, D₀],
/// U₁ = [C, D₁] (see `omega6_weights`). Precomputed once per key, so that forming Ω of a
/// step is ten scaled matrix additions instead of six matrix products.
#[derive(Debug, Clone)]
struct Basis<const D: usize> {
    m: [SMatrix<f64, D, D>; 10],
}

impl<const D: usize> Basis<D> {
    fn new(l0: &SMatrix<f64, D, D>, l1: &SMatrix<f64, D, D>) -> Basis<D> {
        let bracket = |x: &SMatrix<f64, D, D>, y: &SMatrix<f64, D, D>| x * y - y * x;
        let c = bracket(l1, l0);
        let (d0, d1) = (bracket(l0, &c), bracket(l1, &c));
        Basis {
            m: [
                *l0,
                *l1,
                c,
                d0,
                d1,
                bracket(l0, &d0),
                bracket(l1, &d0),
                bracket(l1, &d1),
                bracket(&c, &d0),
                bracket(&c, &d1),
            ],
        }
    }

    fn combine(&self, w: &[f64; 10]) -> SMatrix<f64, D, D> {
        let mut sum = self.m[0] * w[0];
        for (m, &c) in self.m.iter().zip(w).skip(1) {
            sum += m * c;
        }
        sum
    }
}

/// The weights of `Basis` in the sixth-order Magnus exponent with three Gauss–Legendre
/// points over a step of length s (Blanes, Casas & Ros, BIT 40, 2000; Blanes, Casas, Oteo
/// & Ros, Phys. Rep. 470, 2009, §4.3), with A_i = L₀ + k_i L₁ at the nodes ½ − √15/10,
/// ½, ½ + √15/10:
///
///   α₁ = s A₂,  α₂ = (√15/3) s (A₃ − A₁),  α₃ = (10/3) s (A₃ − 2A₂ + A₁),
///   C₁ = [α₁, α₂],  C₂ = −(1/60) [α₁, 2α₃ + C₁],
///   Ω = α₁ + α₃/12 + (1/240) [−20α₁ − α₃ + C₁, α₂ + C₂].
///
/// With P = L₀ + k₂ L₁, α₂ = a L₁ and α₃ = b L₁ (a = (√15/3) s (k₃ − k₁),
/// b = (10/3) s (k₃ − 2k₂ + k₁)), [P, L₁] = −C and [P, C] = D₀ + k₂ D₁, so
/// C₁ = −s a C, C₂ = (s b/30) C + (s² a/60)(D₀ + k₂ D₁), and expanding the last bracket
/// gives the weights below (the unit test `the_basis_reproduces_the_commutator_formula`
/// checks them against the formula itself).
fn omega6_weights(s: f64, k: [f64; 3]) -> [f64; 10] {
    let a = SQRT15_OVER_3 * s * (k[2] - k[0]);
    let b = 10.0 / 3.0 * s * (k[2] - 2.0 * k[1] + k[0]);
    let k2 = k[1];
    let (s2, s3) = (s * s, s * s * s);
    let r = 1.0 / 240.0;
    [
        s,
        s * k2 + b / 12.0,
        s * a / 12.0,
        -r * (2.0 / 3.0) * s2 * b,
        r * (-(2.0 / 3.0) * s2 * b * k2 - b * b * s / 30.0 + s * a * a),
        -r * s3 * a / 3.0,
        -r * (2.0 / 3.0 * s3 * a * k2 + s2 * a * b / 60.0),
        -r * (s3 * a * k2 * k2 / 3.0 + s2 * a * b * k2 / 60.0),
        -r * s3 * a * a / 60.0,
        -r * s3 * a * a * k2 / 60.0,
    ]
}

/// Everything precomputed for one zone, contact mode and inputs (see the module comment),
/// in the parent's scaled coordinates ζ = S⁻¹ z.
#[derive(Debug)]
pub(super) struct Propagator {
    scale: V,
    /// The zone as a segment starting at t = 0 at the zone start: the stiffness at τ after
    /// the zone start is that of `zone.phase(τ)`.
    zone: Segment,
    /// Sample spacing h (s), the number of samples in the zone and the Magnus sub-steps
    /// per sample.
    h: f64,
    samples: usize,
    substeps: usize,
    /// The propagators from each sample's start to its interior sub-step nodes (q − 1 per
    /// sample): the state inside a sample starts from the sub-step node before it.
    sub: Vec<Blocks>,
    /// The sixth-order Magnus exponent's basis for L = L₀ + k L₁ (16 × 16) and the
    /// upper right blocks of that of Van Loan's block matrix (the exponent's block that
    /// carries D; its diagonal blocks are −Ωᵀ and Ω), and Q (scaled).
    basis: Basis<N>,
    upper: Basis<N>,
    /// Products of the sample propagators from the start of each grid step: `cum[i]` takes
    /// (β, ζ) from the start of the step that contains sample i to the end of sample i.
    cum: Vec<Blocks>,
    /// Rows of δ and δ̇ at every half sample from the start of its step (2 per sample; the
    /// step's start row is `w_delta`/`w_rate`), and at the step start.
    delta_rows: Vec<V>,
    rate_rows: Vec<V>,
    /// Q̃ (for D's rates at the sub-step nodes).
    q: M,
    backlash: f64,
}

/// Why a zone is not propagated: the Magnus steps would need more than `MAX_SUBSTEPS`
/// sub-steps per sample to reach the tolerances (then Dormand–Prince takes the zone).
#[derive(Debug)]
pub(super) struct Declined;

/// The zone containing `seg` as a segment starting at t = 0 at the zone start.
fn zone_segment(seg: &Segment) -> Segment {
    Segment {
        t0: 0.0,
        phase0: seg.zone_start,
        angle0: 0.0,
        ..*seg
    }
}

impl Propagator {
    /// Mesh stiffness at τ after the zone start (held inside the zone as the model holds it).
    fn stiffness(&self, model: &Model, tau: f64) -> f64 {
        let zone = &self.zone;
        let phase = zone.phase(tau);
        model
            .stiffness
            .at(phase.max(zone.phase0 + 1e-12).min(zone.zone_end - 1e-12))
    }

    /// The stiffness at the three Gauss nodes of [τ, τ + s].
    fn gauss_stiffness(&self, model: &Model, tau: f64, s: f64) -> [f64; 3] {
        [
            self.stiffness(model, tau + s * (0.5 - GAUSS_OFFSET)),
            self.stiffness(model, tau + 0.5 * s),
            self.stiffness(model, tau + s * (0.5 + GAUSS_OFFSET)),
        ]
    }

    /// Ω of the sixth-order Magnus step over [τ, τ + s] (16 × 16, scaled).
    fn omega(&self, model: &Model, tau: f64, s: f64) -> M {
        self.basis
            .combine(&omega6_weights(s, self.gauss_stiffness(model, tau, s)))
    }

    /// ζ moved on by e^Ω: Taylor series, in pieces of ‖Ω‖_F ≤ `TAYLOR_PIECE` (at the
    /// defaults a dense-output step spans at most half a sample, ‖Ω‖_F ≤ 6: one piece).
    fn apply_exp(omega: &M, zeta: &V) -> V {
        let pieces = (omega.norm() / TAYLOR_PIECE).ceil().max(1.0);
        if !pieces.is_finite() {
            // A non-finite exponent (never from finite parameters): a non-finite state,
            // which the step reports, rather than endless pieces.
            return V::from_element(f64::NAN);
        }
        let omega = omega / pieces;
        let mut zeta = *zeta;
        for _ in 0..pieces as usize {
            let (mut sum, mut term) = (zeta, zeta);
            for k in 1..=60 {
                term = (omega * term) / k as f64;
                sum += term;
                if term.amax() <= 1e-17 * sum.amax() {
                    break;
                }
            }
            zeta = sum;
        }
        zeta
    }

    /// (β, ζ) moved on by the exponential of Van Loan's block exponent (the reference for
    /// D inside a sub-step in the tests)
    /// [[−Ωᵀ, W], [0, Ω]], by the same Taylor series: ζ's terms and sum are those of
    /// `apply_exp` bit for bit (the state at a located switch is the one the switch search
    /// evaluated), β's series runs until its own terms fall below rounding.
    #[cfg(test)]
    fn apply_big_exp(omega: &M, upper: &M, (beta, zeta): (V, V)) -> (V, V) {
        let pieces = (omega.norm() / TAYLOR_PIECE).ceil().max(1.0);
        let (omega, upper) = (omega / pieces, upper / pieces);
        let (mut beta, mut zeta) = (beta, zeta);
        for _ in 0..pieces as usize {
            let (mut sum_b, mut term_b) = (beta, beta);
            let (mut sum_z, mut term_z) = (zeta, zeta);
            let mut zeta_done = false;
            for k in 1..=60 {
                let next_b = (upper * term_z - omega.tr_mul(&term_b)) / k as f64;
                term_z = (omega * term_z) / k as f64;
                term_b = next_b;
                sum_b += term_b;
                if !zeta_done {
                    sum_z += term_z;
                    zeta_done = term_z.amax() <= 1e-17 * sum_z.amax();
                }
                if zeta_done && term_b.amax() <= 1e-17 * sum_b.amax() {
                    break;
                }
            }
            beta = sum_b;
            zeta = sum_z;
        }
        (beta, zeta)
    }

    pub(super) fn build(
        model: &Model,
        opts: &SolverOptions,
        seg: &Segment,
        contact: Contact,
    ) -> Result<Propagator, Declined> {
        let zone = zone_segment(seg);
        let zone_index = crate::solver::zone_index(model, seg);
        let cap = opts.zone_max_step[zone_index];
        let length = (zone.zone_end - zone.zone_start) / zone.mesh_freq;
        let samples = (length / cap * (1.0 - 1e-12)).ceil().max(1.0) as usize;
        let h = length / samples as f64;
        // L at two stiffnesses (the zone's ends): L₀ and L₁ by the affine dependence.
        // L₀, L₁ from L at the zone's stiffest and softest points among 17 (the harmonic
        // stiffness has the same value at both ends of its one zone).
        let points = (0..=16).map(|j| length * j as f64 / 16.0);
        let by_k = |t: &f64| {
            let phase = zone.phase(*t);
            model
                .stiffness
                .at(phase.max(zone.phase0 + 1e-12).min(zone.zone_end - 1e-12))
        };
        let ta = points
            .clone()
            .min_by(|a, b| by_k(a).total_cmp(&by_k(b)))
            .unwrap_or(0.0);
        let tb = points
            .max_by(|a, b| by_k(a).total_cmp(&by_k(b)))
            .unwrap_or(length);
        let l_at =
            |t: f64| -> M { affine_columns(|z| augmented_rhs_at(model, &zone, contact, t, z).0) };
        let (la, lb) = (l_at(ta), l_at(tb));
        let clamp = |t: f64| {
            let phase = zone.phase(t);
            model
                .stiffness
                .at(phase.max(zone.phase0 + 1e-12).min(zone.zone_end - 1e-12))
        };
        let (ka, kb) = (clamp(ta), clamp(tb));
        let l1_si = if kb != ka {
            (lb - la) / (kb - ka)
        } else {
            M::zeros()
        };
        let l0_si = la - l1_si * ka;
        let l_mid = l0_si + l1_si * clamp(0.5 * length);
        let q_si = dissipation_form(model, &zone, contact);
        let scale = scales(model, &l_mid, cap);
        let scaled = |m: &M| M::from_fn(|i, j| m[(i, j)] * scale[j] / scale[i]);
        let (l0, l1) = (scaled(&l0_si), scaled(&l1_si));
        let q = M::from_fn(|i, j| q_si[(i, j)] * scale[i] * scale[j]);
        // Van Loan's block matrices of L₀ (with Q, which does not depend on k_m) and L₁:
        // the block exponent of a Magnus step is the same combination of their brackets.
        let mut big0 = Big::zeros();
        big0.fixed_view_mut::<N, N>(0, 0)
            .copy_from(&(-l0.transpose()));
        big0.fixed_view_mut::<N, N>(0, N).copy_from(&q);
        big0.fixed_view_mut::<N, N>(N, N).copy_from(&l0);
        let mut big1 = Big::zeros();
        big1.fixed_view_mut::<N, N>(0, 0)
            .copy_from(&(-l1.transpose()));
        big1.fixed_view_mut::<N, N>(N, N).copy_from(&l1);
        let big_basis = Basis::new(&big0, &big1);
        let upper = Basis {
            m: big_basis.m.map(|b| b.fixed_view::<N, N>(0, N).into_owned()),
        };
        let kin_row = |rate: bool| {
            let rows = affine_columns(|z: &V| {
                let mut y = [0.0; N_STATE];
                y[..13].copy_from_slice(&z.as_slice()[..13]);
                let k = model.kinematics_with_ste(0.0, &y, &zone, (z[super::SIN], z[super::COS]));
                SVector::<f64, 1>::new(if rate { k.delta_rate } else { k.delta })
            });
            rows.row(0).transpose().component_mul(&scale)
        };
        let (w_delta, w_rate) = (kin_row(false), kin_row(true));
        let mut p = Propagator {
            scale,
            zone,
            h,
            samples,
            substeps: 1,
            sub: Vec::new(),
            basis: Basis::new(&l0, &l1),
            upper,
            cum: Vec::new(),
            delta_rows: Vec::new(),
            rate_rows: Vec::new(),
            q,
            backlash: model.params.design.backlash_nominal,
        };

        // The a-priori test: the sample propagators with q and 2q sub-steps, on the
        // magnitudes the state has here (the static deflection, at least a micron; the
        // forcing columns at their largest), against a tenth of the tolerances.
        let mut y_eq = model.equilibrium(&zone);
        y_eq[12] = 0.0;
        let mut weight = V::zeros();
        for j in 0..N {
            weight[j] = if j < CONTROLLED {
                (y_eq[j] / scale[j]).abs().max(1.0)
            } else if j >= 13 {
                1.0 / scale[j]
            } else {
                0.0
            };
        }
        let tol: Vec<f64> = (0..CONTROLLED)
            .map(|i| PROPAGATOR_SHARE * (opts.abs_tol[i] + opts.rel_tol * y_eq[i].abs()) / scale[i])
            .collect();
        let sample_exp = |tau: f64, span: f64, substeps: usize| -> M {
            let s = span / substeps as f64;
            (0..substeps).fold(M::identity(), |acc, j| {
                let omega = p.omega(model, tau + j as f64 * s, s);
                let e = expm::exp(&omega);
                e * acc
            })
        };
        // From `MIN_SUBSTEPS` (2 at the defaults, where it passes), doubling; tested on the
        // first, middle and last sample (the stiffness curve is smooth in a zone, the error
        // varies slowly along it).
        let mut substeps = MIN_SUBSTEPS;
        let tested = [0, samples / 2, samples - 1];
        // The propagators computed so far (sample, sub-steps, E): a round's 2q ones are a
        // later round's q ones (2q of 2 is 4, tried two rounds on).
        let mut known: Vec<(usize, usize, M)> = Vec::new();
        let mut propagator_of = |i: usize, q: usize| -> M {
            if let Some((_, _, e)) = known.iter().find(|(j, r, _)| (*j, *r) == (i, q)) {
                return *e;
            }
            let e = sample_exp(i as f64 * h, h, q);
            known.push((i, q, e));
            e
        };
        loop {
            if substeps > MAX_SUBSTEPS {
                return Err(Declined);
            }
            let passes = tested.iter().all(|&i| {
                let diff = propagator_of(i, substeps) - propagator_of(i, 2 * substeps);
                (0..CONTROLLED).all(|r| {
                    let e: f64 = (0..N).map(|j| diff[(r, j)].abs() * weight[j]).sum();
                    e <= tol[r]
                })
            });
            if passes {
                break;
            }
            substeps = next_substeps(substeps);
        }
        let big_step = |tau: f64, s: f64| -> Blocks {
            let w = omega6_weights(s, p.gauss_stiffness(model, tau, s));
            expm::exp_van_loan(&p.basis.combine(&w), &p.upper.combine(&w))
        };
        let identity = Blocks::identity();
        let s = h / substeps as f64;
        let mut cum = Vec::with_capacity(samples);
        let mut delta_rows = Vec::with_capacity(2 * samples);
        let mut rate_rows = Vec::with_capacity(2 * samples);
        let mut from_step_start = identity;
        let mut sub = Vec::with_capacity(samples * (substeps - 1));
        for i in 0..samples {
            if i % MAX_SAMPLES == 0 {
                from_step_start = identity;
            }
            let tau = i as f64 * h;
            let mut sample = identity;
            for j in 0..substeps {
                if j > 0 {
                    sub.push(sample);
                }
                if j == substeps / 2 {
                    // The half sample, for the switch rows: a sub-step node for even q, else
                    // a Magnus step on from the node before it.
                    let half = if 2 * j == substeps {
                        sample.e
                    } else {
                        let rest = 0.5 * h - j as f64 * s;
                        expm::exp(&p.omega(model, tau + j as f64 * s, rest)) * sample.e
                    };
                    let at_half = half * from_step_start.e;
                    delta_rows.push(at_half.transpose() * w_delta);
                    rate_rows.push(at_half.transpose() * w_rate);
                }
                sample = sample.then(&big_step(tau + j as f64 * s, s));
            }
            from_step_start = from_step_start.then(&sample);
            delta_rows.push(from_step_start.e.transpose() * w_delta);
            rate_rows.push(from_step_start.e.transpose() * w_rate);
            cum.push(from_step_start);
        }
        p.cum = cum;
        p.substeps = substeps;
        p.sub = sub;
        p.delta_rows = delta_rows;
        p.rate_rows = rate_rows;
        Ok(p)
    }

    /// ζ of the state y at time t of the segment (the parent's scaling).
    fn to_scaled(&self, model: &Model, seg: &Segment, t: f64, y: &State) -> V {
        let (s, c) = model.ste_sin_cos(t, seg);
        let mut z = V::zeros();
        z.as_mut_slice()[..13].copy_from_slice(&y[..13]);
        z[super::SIN] = s;
        z[super::COS] = c;
        z[ONE] = 1.0;
        z.component_div(&self.scale)
    }

    fn to_state(&self, zeta: &V, dissipated: f64) -> State {
        let mut y = [0.0; N_STATE];
        for (i, v) in y.iter_mut().enumerate().take(13) {
            *v = zeta[i] * self.scale[i];
        }
        y[DISSIPATED] = dissipated;
        y
    }

    /// The first sample of grid step `step` and the samples it covers.
    fn step_samples(&self, step: usize) -> (usize, usize) {
        let first = step * MAX_SAMPLES;
        (first, (self.samples - first).min(MAX_SAMPLES))
    }

    /// (β, ζ) at the end of sample `first + k − 1` from ζ0 at the start of the grid step
    /// (k = 0: the start).
    fn at_node(&self, first: usize, k: usize, zeta0: &V) -> (V, V) {
        if k == 0 {
            (V::zeros(), *zeta0)
        } else {
            self.cum[first + k - 1].apply((V::zeros(), *zeta0))
        }
    }

    /// ζ at τ after the start of grid step `step` (from ζ0 there): the node before τ, then a
    /// Magnus step over the rest.
    fn state_in_step(&self, model: &Model, step: usize, zeta0: &V, tau: f64) -> V {
        let (first, count) = self.step_samples(step);
        let k = ((tau / self.h) as usize).min(count);
        let (_, zeta) = self.at_node(first, k, zeta0);
        self.within_sample(model, first + k, &zeta, tau - k as f64 * self.h)
    }

    /// ζ at `rest` ∈ [0, h) after the start of sample `i` (ζ there given): the sub-step node
    /// before it, then one Magnus step over the remainder.
    fn within_sample(&self, model: &Model, i: usize, zeta: &V, rest: f64) -> V {
        if rest <= 0.0 || i >= self.samples {
            return *zeta;
        }
        let s = self.h / self.substeps as f64;
        let j = ((rest / s) as usize).min(self.substeps - 1);
        let zeta = if j > 0 {
            self.sub[i * (self.substeps - 1) + j - 1].e * zeta
        } else {
            *zeta
        };
        let rest = rest - j as f64 * s;
        if rest > 0.0 {
            let tau = i as f64 * self.h + j as f64 * s;
            Self::apply_exp(&self.omega(model, tau, rest), &zeta)
        } else {
            zeta
        }
    }

    /// The state and D at τ after the start of grid step `step`: ζ as `state_in_step`; D
    /// inside a sub-step by the quintic Hermite interpolant of D, Ḋ = ζᵀQζ and
    /// D̈ = ζᵀ(Q + Qᵀ)ζ̇ (ζ̇ = L(τ)ζ) at the sub-step's ends, whose D are exact
    /// (ζ·β of Van Loan's propagators). Quintic, not cubic: at the defaults a sub-step spans
    /// a third of a sample (the stiff mode's phase advances ≈ 0.9 rad, D's rate oscillates
    /// at twice that), against an eighth with the fourth-order propagators of before. Not
    /// the Magnus step on the block exponent (to the tolerances): its series costs three
    /// times the state's, which dense sampling pays at every point (a 60-speed sweep took
    /// 1.3× as long). Within 3.4e-4 of it, relative to D's increment over the sample
    /// (test `d_inside_a_sub_step_follows_the_block_magnus_step`); D is not under error
    /// control, and its values at the nodes are exact.
    fn full_state_in_step(
        &self,
        model: &Model,
        step: usize,
        zeta0: &V,
        d0: f64,
        tau: f64,
    ) -> State {
        let (first, count) = self.step_samples(step);
        let k = ((tau / self.h) as usize).min(count);
        let node = self.at_node(first, k, zeta0);
        let rest = tau - k as f64 * self.h;
        let d_of = |(beta, zeta): &(V, V)| d0 + zeta.dot(beta);
        if rest <= 0.0 || k >= count {
            return self.to_state(&node.1, d_of(&node));
        }
        let i = first + k;
        let q = self.substeps;
        let s = self.h / q as f64;
        let j = ((rest / s) as usize).min(q - 1);
        let sub_node = |j: usize| {
            if j == 0 {
                node
            } else if j == q {
                self.at_node(first, k + 1, zeta0)
            } else {
                self.sub[i * (q - 1) + j - 1].apply(node)
            }
        };
        // D, s Ḋ and s² D̈ at the node j of sample i.
        let jets = |j: usize| {
            let at = sub_node(j);
            let zeta = at.1;
            let tau = i as f64 * self.h + j as f64 * s;
            let basis = &self.basis.m;
            let rate = basis[0] * zeta + basis[1] * (zeta * self.stiffness(model, tau));
            let (q_zeta, qt_zeta) = (self.q * zeta, self.q.tr_mul(&zeta));
            (
                d_of(&at),
                s * zeta.dot(&q_zeta),
                s * s * (q_zeta + qt_zeta).dot(&rate),
            )
        };
        let (a, b) = (jets(j), jets(j + 1));
        let th = (rest - j as f64 * s) / s;
        let (t2, t3) = (th * th, th * th * th);
        let (t4, t5) = (t3 * th, t3 * t2);
        let d = (1.0 - 10.0 * t3 + 15.0 * t4 - 6.0 * t5) * a.0
            + (th - 6.0 * t3 + 8.0 * t4 - 3.0 * t5) * a.1
            + 0.5 * (t2 - 3.0 * t3 + 3.0 * t4 - t5) * a.2
            + (10.0 * t3 - 15.0 * t4 + 6.0 * t5) * b.0
            + (-4.0 * t3 + 7.0 * t4 - 3.0 * t5) * b.1
            + 0.5 * (t3 - 2.0 * t4 + t5) * b.2;
        let zeta = self.within_sample(model, i, &node.1, rest);
        self.to_state(&zeta, d)
    }

    fn switch_values(&self, delta: f64, rate: f64) -> SwitchValues {
        SwitchValues {
            g: (delta - self.backlash, delta + self.backlash),
            rate: (rate, rate),
        }
    }
}

impl Exponential {
    /// The propagator of the segment's zone in `contact` (None: declined, see `Declined`).
    fn varying_propagator(
        &mut self,
        model: &Model,
        opts: &SolverOptions,
        seg: &Segment,
        contact: Contact,
    ) -> Option<Arc<Propagator>> {
        let key = Key::of(model, seg, contact);
        if let Some((_, p)) = self.varying.iter().find(|(k, _)| *k == key) {
            return p.clone();
        }
        if self.varying.len() >= super::CACHE_ENTRIES {
            self.varying.clear();
        }
        let p = Propagator::build(model, opts, seg, contact)
            .ok()
            .map(Arc::new);
        self.varying.push((key, p.clone()));
        p
    }

    /// The grid step that starts at `t` in the integrator's zone, if `t` is one of its
    /// starts (bit for bit: the step ends are computed by the same expression).
    fn grid_step(p: &Propagator, seg: &Segment, t: f64) -> Option<usize> {
        let step = ((t - seg.t0) / (p.h * MAX_SAMPLES as f64)).round();
        if step < 0.0 || step as usize * MAX_SAMPLES >= p.samples {
            return None;
        }
        let step = step as usize;
        (node_time(p, seg, step * MAX_SAMPLES) == t).then_some(step)
    }

    /// The state at `t` inside the step `dense` (made by `varying_step`).
    pub(super) fn varying_eval(
        &mut self,
        model: &Model,
        opts: &SolverOptions,
        dense: &Dense,
        t: f64,
    ) -> Option<State> {
        let p = self.varying_propagator(model, opts, &dense.seg, dense.contact)?;
        let step = Self::grid_step(&p, &dense.seg, dense.t0)?;
        let y0 = &dense.rc[0];
        let zeta0 = p.to_scaled(model, &dense.seg, dense.t0, y0);
        Some(p.full_state_in_step(model, step, &zeta0, y0[DISSIPATED], (t - dense.t0).max(0.0)))
    }

    /// One step of the time-varying propagation, or Dormand–Prince's where the grid does not
    /// apply (off the grid after a switch or a restart, or a declined zone).
    pub(super) fn varying_step(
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
        let on_grid = it.seg.phase0 == it.seg.zone_start;
        let found = if on_grid {
            self.varying_propagator(model, opts, &it.seg, it.contact)
                .and_then(|p| Self::grid_step(&p, &it.seg, it.t).map(|s| (p, s)))
        } else {
            None
        };
        let Some((p, step)) = found else {
            return it.step(model, opts);
        };
        it.step_start = None;
        let (t0, y0, seg, contact) = (it.t, it.y, it.seg, it.contact);
        let zeta0 = p.to_scaled(model, &seg, t0, &y0);
        if zeta0.iter().any(|v| !v.is_finite()) {
            return Err(StepError::NonFinite(t0));
        }
        // Outside its mode at the start (rounding at a boundary): switch now, as the parent.
        let start = SwitchValues::of(&model.kinematics(t0, &y0, &seg));
        if start.watched(contact).0.iter().any(|&g| g < 0.0) {
            it.switch_to(model, t0, start.mode());
            return Ok(());
        }
        let (first, count) = p.step_samples(step);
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
            let row = 2 * first + j - 1;
            (
                tau,
                p.switch_values(p.delta_rows[row].dot(&zeta0), p.rate_rows[row].dot(&zeta0)),
            )
        };
        let watch = |tau: f64, which: usize| {
            let y = p.to_state(&p.state_in_step(model, step, &zeta0, tau), 0.0);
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
                it.y = p.full_state_in_step(model, step, &zeta0, y0[DISSIPATED], t_switch - t0);
                let mut dense = dense;
                dense.t_end = t_switch;
                it.dense = Some(dense);
                let to = crate::solver::mode_after_crossing(contact, which);
                // The rest of the zone is off the grid (the switch time is no node):
                // Dormand–Prince from here, its FSAL stage set by the switch.
                it.switch_to(model, t_switch, to);
            }
            None => {
                let (beta, zeta) = p.cum[first + count - 1].apply((V::zeros(), zeta0));
                let y1 = p.to_state(&zeta, y0[DISSIPATED] + zeta.dot(&beta));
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

/// The time of sample node `i` of the zone (one expression for every use, so that a step's
/// end and the next step's start are the same bits).
fn node_time(p: &Propagator, seg: &Segment, i: usize) -> f64 {
    seg.t0 + i as f64 * p.h
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{BacklashModel, Params, StiffnessModel};
    use crate::simulator::Simulator;

    /// The drive-flank propagator of the zone containing mesh phase 0.3 at the defaults
    /// (fixed backlash, 1500 rpm), with the model and the tolerances.
    fn propagator(stiffness: StiffnessModel) -> (Model, SolverOptions, Propagator) {
        let mut params = Params::default();
        params.design.backlash_model = BacklashModel::Fixed;
        params.design.stiffness_model = stiffness;
        let sim = Simulator::new(params.clone()).unwrap();
        let model = sim.model().clone();
        let opts = *sim.solver_options();
        let seg = model.segment(
            0.0,
            0.3,
            0.0,
            params.operating_point.pinion_speed,
            params.operating_point.drive_torque,
            model.default_load_torque(),
        );
        let p = Propagator::build(&model, &opts, &seg, Contact::Drive).unwrap();
        (model, opts, p)
    }

    fn bracket<const D: usize>(
        x: &SMatrix<f64, D, D>,
        y: &SMatrix<f64, D, D>,
    ) -> SMatrix<f64, D, D> {
        x * y - y * x
    }

    /// The sixth-order exponent by its defining formula (general commutators, no use of
    /// the affine structure).
    fn omega6_by_formula<const D: usize>(
        l0: &SMatrix<f64, D, D>,
        l1: &SMatrix<f64, D, D>,
        s: f64,
        k: [f64; 3],
    ) -> SMatrix<f64, D, D> {
        let a = |i: usize| l0 + l1 * k[i];
        let alpha1 = a(1) * s;
        let alpha2 = (a(2) - a(0)) * (15f64.sqrt() / 3.0 * s);
        let alpha3 = (a(2) - a(1) * 2.0 + a(0)) * (10.0 / 3.0 * s);
        let c1 = bracket(&alpha1, &alpha2);
        let c2 = bracket(&alpha1, &(alpha3 * 2.0 + c1)) * (-1.0 / 60.0);
        alpha1 + alpha3 / 12.0 + bracket(&(-alpha1 * 20.0 - alpha3 + c1), &(alpha2 + c2)) / 240.0
    }

    #[test]
    fn the_basis_reproduces_the_commutator_formula() {
        for stiffness in [StiffnessModel::PotentialEnergy, StiffnessModel::Harmonic] {
            let (model, _, p) = propagator(stiffness);
            let (l0, l1) = (p.basis.m[0], p.basis.m[1]);
            // Van Loan's block matrices, rebuilt from the blocks the propagator keeps.
            let mut big0 = Big::zeros();
            big0.fixed_view_mut::<N, N>(0, 0)
                .copy_from(&(-l0.transpose()));
            big0.fixed_view_mut::<N, N>(0, N).copy_from(&p.upper.m[0]);
            big0.fixed_view_mut::<N, N>(N, N).copy_from(&l0);
            let mut big1 = Big::zeros();
            big1.fixed_view_mut::<N, N>(0, 0)
                .copy_from(&(-l1.transpose()));
            big1.fixed_view_mut::<N, N>(N, N).copy_from(&l1);
            for (tau, span) in [(0.0, p.h), (0.3 * p.h, 0.5 * p.h), (p.h, 3.0 * p.h)] {
                let k = p.gauss_stiffness(&model, tau, span);
                let w = omega6_weights(span, k);
                let direct = omega6_by_formula(&l0, &l1, span, k);
                let by_basis = p.basis.combine(&w);
                let err = (direct - by_basis).amax() / direct.amax();
                assert!(err < 1e-13, "{stiffness:?}: Ω {err:e}");
                let big = omega6_by_formula(&big0, &big1, span, k);
                let upper = big.fixed_view::<N, N>(0, N).into_owned();
                let err = (upper - p.upper.combine(&w)).amax() / upper.amax();
                assert!(err < 1e-13, "{stiffness:?}: upper block {err:e}");
                // The diagonal blocks of the block exponent are −Ωᵀ and Ω.
                let lower = big.fixed_view::<N, N>(N, N).into_owned();
                assert!((lower - direct).amax() <= 1e-13 * direct.amax());
                let first = big.fixed_view::<N, N>(0, 0).into_owned();
                assert!((first + direct.transpose()).amax() <= 1e-13 * direct.amax());
            }
        }
    }

    /// The exponential of the real block exponents (a sub-step of every sample, a whole
    /// sample, half of one) against nalgebra's, to rounding.
    #[test]
    fn the_block_exponential_agrees_with_nalgebra_on_the_propagators_exponents() {
        for stiffness in [StiffnessModel::PotentialEnergy, StiffnessModel::Harmonic] {
            let (model, _, p) = propagator(stiffness);
            let s = p.h / p.substeps as f64;
            for i in 0..p.samples {
                for span in [s, p.h, 0.5 * p.h] {
                    let tau = i as f64 * p.h;
                    let w = omega6_weights(span, p.gauss_stiffness(&model, tau, span));
                    let (omega, upper) = (p.basis.combine(&w), p.upper.combine(&w));
                    let err = super::super::expm::tests::van_loan_error(&omega, &upper);
                    assert!(
                        err < 1e-13,
                        "{stiffness:?} sample {i}, span {span:e}: {err:e}"
                    );
                }
            }
        }
    }

    /// E over `span` from τ by q equal sixth-order steps.
    fn propagate(p: &Propagator, model: &Model, tau: f64, span: f64, q: usize) -> M {
        let s = span / q as f64;
        (0..q).fold(M::identity(), |acc, j| {
            expm::exp(&p.omega(model, tau + j as f64 * s, s)) * acc
        })
    }

    /// The sample propagator's error against a 512-sub-step reference falls by 2⁶ when the
    /// sub-steps double (potential-energy stiffness, whose curvature varies along the
    /// zone). From 2 sub-steps: one step over a whole sample is still pre-asymptotic
    /// (‖hL̃‖_F ≈ 12), and beyond 16 the error (≈ 1e-13) meets rounding.
    #[test]
    fn the_magnus_step_converges_with_the_sixth_order() {
        let (model, _, p) = propagator(StiffnessModel::PotentialEnergy);
        let last = (p.samples - 1) as f64 * p.h;
        for tau in [0.0, 0.5 * p.h, last] {
            let reference = propagate(&p, &model, tau, p.h, 512);
            let errors: Vec<f64> = [2, 4, 8, 16]
                .iter()
                .map(|&q| (propagate(&p, &model, tau, p.h, q) - reference).amax())
                .collect();
            for pair in errors.windows(2) {
                let order = (pair[0] / pair[1]).log2();
                assert!((5.6..6.6).contains(&order), "order {order} from {errors:?}");
            }
        }
    }

    /// D inside a sub-step (the quintic Hermite interpolant) against the sixth-order Magnus
    /// step on Van Loan's block exponent from the node before, relative to D's increment
    /// over the sample, at points across the first samples, from a state off the
    /// equilibrium (so that D's rate oscillates with the modes).
    #[test]
    fn d_inside_a_sub_step_follows_the_block_magnus_step() {
        for stiffness in [StiffnessModel::PotentialEnergy, StiffnessModel::Harmonic] {
            let (model, _, p) = propagator(stiffness);
            let mut y = model.equilibrium(&p.zone);
            for (i, v) in y.iter_mut().enumerate().take(12) {
                *v *= 1.0 + 0.3 * ((i as f64) * 1.7).sin();
            }
            y[6] += 1e-3;
            y[8] -= 1e-2;
            let zeta0 = p.to_scaled(&model, &p.zone, 0.0, &y);
            let s = p.h / p.substeps as f64;
            let mut worst: f64 = 0.0;
            for sample in 0..3 {
                let (beta_h, zeta_h) = p.cum[sample].apply((V::zeros(), zeta0));
                let (beta_0, zeta_0) = p.at_node(0, sample, &zeta0);
                let increment = zeta_h.dot(&beta_h) - zeta_0.dot(&beta_0);
                for n in 1..40 {
                    let tau = (sample as f64 + n as f64 / 40.0) * p.h;
                    let ours = p.full_state_in_step(&model, 0, &zeta0, 0.0, tau)[DISSIPATED];
                    let rest = tau - sample as f64 * p.h;
                    let j = ((rest / s) as usize).min(p.substeps - 1);
                    let node = if j == 0 {
                        (beta_0, zeta_0)
                    } else {
                        p.sub[sample * (p.substeps - 1) + j - 1].apply((beta_0, zeta_0))
                    };
                    let r = rest - j as f64 * s;
                    let t = sample as f64 * p.h + j as f64 * s;
                    let w = omega6_weights(r, p.gauss_stiffness(&model, t, r));
                    let (beta, zeta) =
                        Propagator::apply_big_exp(&p.basis.combine(&w), &p.upper.combine(&w), node);
                    let reference = zeta.dot(&beta);
                    worst = worst.max((ours - reference).abs() / increment.abs());
                }
            }
            eprintln!(
                "{stiffness:?}: D inside sub-steps within {worst:e} of the sample's increment"
            );
            assert!(worst < 1e-3, "{stiffness:?}: {worst:e}");
        }
    }

    #[test]
    fn a_non_finite_exponent_gives_a_non_finite_state() {
        let mut omega = M::identity();
        omega[(0, 1)] = f64::INFINITY;
        let zeta = V::from_element(1.0);
        assert!(
            Propagator::apply_exp(&omega, &zeta)
                .iter()
                .any(|v| !v.is_finite())
        );
        omega[(0, 1)] = f64::NAN;
        assert!(
            Propagator::apply_exp(&omega, &zeta)
                .iter()
                .any(|v| !v.is_finite())
        );
    }
}
