//! The exponential integrator: propagation of the equations of motion where they are linear
//! between switches — fixed backlash; exactly with a constant or rectangular mesh stiffness
//! (below), by Magnus propagators with a stiffness varying in a zone (`varying.rs`) —
//! one stiffness zone and contact mode at a time (`docs/model.md` §8a states the method).
//!
//! In such a zone and mode, with the inputs held, the right-hand side is affine in the state
//! and in (sin 2πφ, cos 2πφ) of the transmission error. Augmenting the 13 linear states
//! (displacements, velocities, the torques' work W_T) by s = sin 2πφ, c = cos 2πφ (which
//! obey ṡ = ω c, ċ = −ω s, ω = 2π f_m) and a constant 1 makes it a linear system ż = L z of
//! 16 components, solved exactly by z(t0 + τ) = e^{τL} z(t0). The dissipated energy D is a
//! quadratic form of the same state, Ḋ = zᵀ Q z; its increment over τ is
//! z(t0)ᵀ (∫₀^τ e^{Lᵀs} Q e^{Ls} ds) z(t0), from one matrix exponential of Van Loan's block
//! matrix M = [[−Lᵀ, Q], [0, L]] (C. F. Van Loan, "Computing integrals involving the matrix
//! exponential", IEEE TAC 23, 1978): e^{τM} = [[·, B(τ)], [0, E(τ)]] with E = e^{τL} and
//! ΔD = (E z)ᵀ (B z).
//!
//! Per zone, mode and inputs (the cache key) one exponential of M is computed (nalgebra's
//! Padé scaling and squaring) at a fine time h_f = h 2^-J and squared up to the sample
//! spacing h: the squares are the "rungs" e^{M h 2^-j}, j = 0…J. From them:
//! - steps of up to 16 samples h (the zone's step cap, ≤ 0.45 of its shortest natural
//!   period) that land exactly on the zone end (h divides the zone), their propagators
//!   e^{k h M} (k ≤ 16) by products of the rung e^{hM};
//! - the switch functions δ ∓ b_t and their rates at every half sample from precomputed
//!   rows (16 multiply-adds each), with the same Hermite dip check between them as
//!   Dormand–Prince's between its step ends (at most half the cap apart: about its steps at
//!   the default tolerances; whole samples missed grazing separations, docs/model.md §8a);
//! - the state at any time, for the dense output and for locating a switch, from the
//!   sample before it by the rungs of the binary expansion of the rest and a Taylor series
//!   of M for what is left below h_f (‖h_f M‖ ≤ 1/16: at most a dozen terms to rounding),
//!   without a new matrix exponential.
//!
//! Nothing is approximated but rounding, so the tolerances do not enter (`event_tol` does,
//! for the switch times). The potential-energy and harmonic stiffness (linear, but not
//! constant in a zone) are propagated by Magnus propagators held to the tolerances
//! (`varying.rs`); the time-varying backlash models with a stiffness constant in a zone
//! (nearly linear) by ETD2 on each zone's Taylor model, its defect held to the tolerances
//! (`semilinear.rs`). Everything else — the time-varying backlash models with a stiffness
//! varying in a zone, the torque-driven mode and `fixed_step` — is integrated by
//! Dormand–Prince (`solver.rs`), which the simulator then uses instead (`supports`).

use crate::model::{Contact, Model, N_STATE, Segment, State};
use crate::params::{BacklashModel, StiffnessModel};
use crate::solver::{
    Dense, Integrator, SolverOptions, StepError, SwitchValues, ZONE_SLIVER, hermite_dip, refine,
    zone_index,
};
use nalgebra::{SMatrix, SVector};
use std::f64::consts::PI;
use std::sync::Arc;

mod expm;
mod semilinear;
mod varying;

/// Components of the augmented state z: y[0..13] (displacements, velocities, W_T), then
/// sin 2πφ, cos 2πφ and 1.
const N: usize = 16;
const N_LINEAR: usize = 13;
const SIN: usize = 13;
const COS: usize = 14;
const ONE: usize = 15;
/// Index of the dissipated energy D in the model's state (the quadratic form).
const DISSIPATED: usize = 13;
/// Samples per step at most: steps of up to 16 sample spacings (a zone of the defaults at
/// 1500 rpm takes 21 or 8 samples, so 2 + 1 steps per mesh period).
pub(crate) const MAX_SAMPLES: usize = 16;
/// Propagators kept; when full, the cache starts again (a speed sweep moves on; a run at
/// constant inputs needs 2 zones × 3 modes).
const CACHE_ENTRIES: usize = 24;

/// The finest rung has ‖h 2^-J L̃‖_F ≤ 1 / LEVEL_BOUND_INV (see `Propagator::build`).
const LEVEL_BOUND_INV: f64 = 16.0;

type V = SVector<f64, N>;
type M = SMatrix<f64, N, N>;
type Big = SMatrix<f64, { 2 * N }, { 2 * N }>;

/// Whether the exponential integrator handles this model: equations linear between the
/// switches (fixed backlash) or nearly so (time-varying backlash with a stiffness constant
/// in each zone, `semilinear.rs`), a mesh phase that is a
/// function of time (speed-driven: torque-driven, the zone ends are events of the state)
/// and adaptive steps.
pub(crate) fn supports(model: &Model, opts: &SolverOptions) -> bool {
    let d = &model.params.design;
    !model.torque_driven
        && (d.backlash_model == BacklashModel::Fixed || semilinear::applies(model))
        && opts.fixed_step == 0.0
}

/// Whether the stiffness varies inside a zone (potential energy, harmonic): then the
/// propagators are the time-varying ones of `varying.rs`.
fn varies_in_zone(model: &Model) -> bool {
    matches!(
        model.params.design.stiffness_model,
        StiffnessModel::PotentialEnergy | StiffnessModel::Harmonic
    )
}

/// What a propagator depends on besides the model: the zone, the contact mode and the inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Key {
    zone: usize,
    contact: i32,
    speed: u64,
    drive_torque: u64,
    load_torque: u64,
}

impl Key {
    fn of(model: &Model, seg: &Segment, contact: Contact) -> Key {
        Key {
            zone: zone_index(model, seg),
            contact: contact.code(),
            speed: seg.speed.to_bits(),
            drive_torque: seg.drive_torque.to_bits(),
            load_torque: seg.load_torque.to_bits(),
        }
    }
}

/// The blocks (A, B, E) of e^{τM} = [[A, B], [0, E]] for a state of K components: 16 for
/// the exact and the Magnus propagation (`Blocks`), 28 for the extended state of the
/// time-varying backlash (`semilinear.rs`).
#[derive(Debug, Clone, Copy)]
pub(super) struct BlocksOf<const K: usize> {
    pub(super) a: SMatrix<f64, K, K>,
    pub(super) b: SMatrix<f64, K, K>,
    pub(super) e: SMatrix<f64, K, K>,
}

/// The propagators of the 16-component augmented state.
type Blocks = BlocksOf<N>;

// Clippy's `op_ref` would have the products by value, which copies each operand (6 kB at
// 28 components: a quarter of the time-varying backlash's run time, measured).
#[allow(clippy::op_ref)]
impl<const K: usize> BlocksOf<K> {
    /// e^{0·M}.
    fn identity() -> Self {
        BlocksOf {
            a: SMatrix::identity(),
            b: SMatrix::zeros(),
            e: SMatrix::identity(),
        }
    }

    /// The blocks of a 2K × 2K matrix.
    fn of<const K2: usize>(big: &SMatrix<f64, K2, K2>) -> Self {
        const { assert!(K2 == 2 * K) };
        BlocksOf {
            a: big.fixed_view::<K, K>(0, 0).into_owned(),
            b: big.fixed_view::<K, K>(0, K).into_owned(),
            e: big.fixed_view::<K, K>(K, K).into_owned(),
        }
    }

    /// e^{(τ1 + τ2)M} from self = e^{τ1 M} and next = e^{τ2 M}.
    fn then(&self, next: &Self) -> Self {
        BlocksOf {
            a: &next.a * &self.a,
            b: &next.a * &self.b + &next.b * &self.e,
            e: &next.e * &self.e,
        }
    }

    /// Moves (β, ζ) on by this propagator: β ← A β + B ζ, ζ ← E ζ.
    #[inline]
    fn apply(
        &self,
        (beta, zeta): (SVector<f64, K>, SVector<f64, K>),
    ) -> (SVector<f64, K>, SVector<f64, K>) {
        (&self.a * &beta + &self.b * &zeta, &self.e * &zeta)
    }
}

/// The sample grid's propagators of Van Loan's block matrix M = [[−Lᵀ, Q], [0, L]] (L, Q
/// scaled, K components, M of 2K rows), for the exact path and the time-varying backlash's
/// extended state alike: the rungs e^{h 2^-j M}, j = 1…J (coarsest first), and the powers
/// e^{k h M}, k = 0…`MAX_SAMPLES`. One matrix exponential at the finest rung (J the smallest
/// level ≥ 3 with ‖h 2^-J L‖_F ≤ 1/16, the Frobenius norm an upper bound of the 2-norm),
/// squared up J times; `exp` is nalgebra's Padé scaling and squaring at the caller's size.
fn rungs_and_powers<const K: usize, const K2: usize>(
    l: &SMatrix<f64, K, K>,
    q: &SMatrix<f64, K, K>,
    h: f64,
    exp: impl Fn(SMatrix<f64, K2, K2>) -> SMatrix<f64, K2, K2>,
) -> (Vec<BlocksOf<K>>, Vec<BlocksOf<K>>) {
    const { assert!(K2 == 2 * K) };
    let size = (h * l.norm()).max(1e-300);
    let levels = (libm::log2(LEVEL_BOUND_INV * size).ceil().max(3.0) as usize).min(60);
    let finest = h / 2f64.powi(levels as i32);
    debug_assert!(finest * l.norm() <= 1.0 / LEVEL_BOUND_INV + 1e-12);
    let mut big = SMatrix::<f64, K2, K2>::zeros();
    big.fixed_view_mut::<K, K>(0, 0)
        .copy_from(&(-l.transpose()));
    big.fixed_view_mut::<K, K>(0, K).copy_from(q);
    big.fixed_view_mut::<K, K>(K, K).copy_from(l);
    let mut rung = exp(big * finest);
    let mut rungs = vec![BlocksOf::of(&rung)];
    for _ in 0..levels {
        rung = rung * rung;
        rungs.push(BlocksOf::of(&rung));
    }
    rungs.reverse();
    // rungs[0] = e^{hM}, rungs[j] = e^{h 2^-j M}.
    let step = rungs[0];
    let rungs = rungs[1..].to_vec();
    let mut powers = vec![BlocksOf::identity()];
    for k in 1..=MAX_SAMPLES {
        let next = powers[k - 1].then(&step);
        powers.push(next);
    }
    (rungs, powers)
}

/// Everything precomputed for one zone, contact mode and inputs, in scaled coordinates
/// ζ = S⁻¹ z (S diagonal: microns, micro-radians at the base radius, velocities times the
/// zone's fastest angular frequency, the forcing columns balanced), so that the matrices'
/// entries are of one size and the exponential's rounding is relative to all of them.
#[derive(Debug)]
struct Propagator {
    key: Key,
    scale: V,
    /// Sample spacing h (s).
    h: f64,
    /// L̃ and Q̃ (for the Taylor series below the finest rung).
    l: M,
    q: M,
    /// e^{j h 2^-J M} for j = 1…J (coarsest first).
    rungs: Vec<Blocks>,
    /// e^{k h M}, k = 0…MAX_SAMPLES.
    powers: Vec<Blocks>,
    /// Rows giving δ and δ̇ at j half samples from a state, E(j h/2)ᵀ w, j = 0…2·MAX_SAMPLES + 1:
    /// the switch functions are checked every half sample.
    delta_rows: Vec<V>,
    rate_rows: Vec<V>,
    /// b_t (constant: fixed backlash).
    backlash: f64,
}

/// The cache of propagators (not state: rebuilt bit for bit from the key when needed).
#[derive(Clone, Default)]
pub(crate) struct Exponential {
    entries: Vec<Arc<Propagator>>,
    /// The time-varying propagators (None: the zone is declined, see `varying::Declined`).
    varying: Vec<(Key, Option<Arc<varying::Propagator>>)>,
    /// The time-varying backlash propagators (`semilinear.rs`) and the last step's data.
    semilinear: Vec<Arc<semilinear::Propagator>>,
    semilinear_last: Option<Arc<semilinear::StepData>>,
}

impl std::fmt::Debug for Exponential {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Exponential {{ {} propagators }}", self.entries.len())
    }
}

/// The model's right-hand side as a function of the augmented state (SI), in the segment's
/// zone and the given mode: the 13 linear rates, the oscillator of (s, c), and Ḋ.
fn augmented_rhs(model: &Model, seg: &Segment, contact: Contact, z: &V) -> (V, f64) {
    augmented_rhs_at(model, seg, contact, seg.t0, z)
}

/// `augmented_rhs` at time t of the segment (the stiffness is that of the phase at t).
fn augmented_rhs_at(model: &Model, seg: &Segment, contact: Contact, t: f64, z: &V) -> (V, f64) {
    let mut y = [0.0; N_STATE];
    y[..N_LINEAR].copy_from_slice(&z.as_slice()[..N_LINEAR]);
    // The torques and the backlash offset are the right-hand side's constant part: they
    // become the column of z[ONE] (`affine_columns`).
    let (d, _) = model.rhs_with_ste(t, &y, seg, contact, (z[SIN], z[COS]));
    let omega = 2.0 * PI * seg.mesh_freq;
    let mut out = V::zeros();
    out.as_mut_slice()[..N_LINEAR].copy_from_slice(&d[..N_LINEAR]);
    out[SIN] = omega * z[COS];
    out[COS] = -omega * z[SIN];
    (out, d[DISSIPATED])
}

/// The columns of an affine map f(z) = A z' + f(0) (z' = z without its constant component)
/// as a linear map of the full z with z[ONE] = 1: column j = f(e_j) − f(0), column ONE =
/// f(0). The maps are exactly affine here, so unit perturbations lose nothing.
fn affine_columns<const R: usize>(f: impl Fn(&V) -> SVector<f64, R>) -> SMatrix<f64, R, N> {
    let zero = f(&V::zeros());
    let mut out = SMatrix::<f64, R, N>::zeros();
    for j in 0..N {
        let col = if j == ONE {
            zero
        } else {
            let mut e = V::zeros();
            e[j] = 1.0;
            f(&e) - zero
        };
        out.set_column(j, &col);
    }
    out
}

/// Q (SI) of the dissipated energy's rate Ḋ = zᵀ Q z in the segment's zone and mode.
fn dissipation_form(model: &Model, seg: &Segment, contact: Contact) -> M {
    // Ḋ(z) has no linear or constant part: bearing power Σ c v² and mesh damping c_m f₁²,
    // f₁ linear in the velocities and in c.
    quadratic_form(|z: &V| augmented_rhs(model, seg, contact, z).1, 0)
}

/// The symmetric matrix Q of a quadratic form q(z) = zᵀ Q z of the components `first`… of z
/// (the others' rows and columns zero), by polarisation: exact for a quadratic form but for
/// rounding (the unit perturbations are exact).
fn quadratic_form(q_of: impl Fn(&V) -> f64, first: usize) -> M {
    let mut q_si = M::zeros();
    for i in first..N {
        for j in i..N {
            let (mut p, mut m) = (V::zeros(), V::zeros());
            p[i] += 1.0;
            p[j] += 1.0;
            m[i] += 1.0;
            m[j] -= 1.0;
            let v = if i == j {
                q_of(&p) / 4.0
            } else {
                (q_of(&p) - q_of(&m)) / 4.0
            };
            q_si[(i, j)] = v;
            q_si[(j, i)] = v;
        }
    }
    q_si
}

/// The diagonal scaling S of the augmented state for the zone's L (SI) and step cap.
fn scales(model: &Model, l_si: &M, cap: f64) -> V {
    // Scales: displacements in microns (angles at the base radius), velocities times
    // the zone's fastest angular frequency (≈ 2.8 / cap: the cap is 0.45 of its
    // period), W_T and the forcing columns balanced against that frequency.
    let g = &model.geom;
    let omega_ref = 2.8 / cap;
    let mut scale = V::repeat(1.0);
    let base = [1e-6, 1e-6, 1e-6 / g.r_bp, 1e-6, 1e-6, 1e-6 / g.r_bg];
    for i in 0..6 {
        scale[i] = base[i];
        scale[6 + i] = base[i] * omega_ref;
    }
    let row_max = |i: usize, scale: &V| {
        (0..N)
            .filter(|&j| j != i)
            .map(|j| (l_si[(i, j)] * scale[j]).abs())
            .fold(0.0, f64::max)
    };
    let work = row_max(12, &scale) / omega_ref;
    scale[12] = if work > 0.0 { work } else { 1.0 };
    for cols in [&[SIN, COS][..], &[ONE][..]] {
        let largest = cols
            .iter()
            .flat_map(|&j| (0..N_LINEAR).map(move |i| (i, j)))
            .map(|(i, j)| l_si[(i, j)].abs() / scale[i])
            .fold(0.0, f64::max);
        let s = if largest > 0.0 {
            omega_ref / largest
        } else {
            1.0
        };
        for &j in cols {
            scale[j] = s;
        }
    }
    scale
}

impl Propagator {
    fn build(model: &Model, opts: &SolverOptions, seg: &Segment, contact: Contact) -> Propagator {
        let key = Key::of(model, seg, contact);
        let zone = key.zone;
        let cap = opts.zone_max_step[zone];
        // The sample spacing: the zone's length divided into steps of at most the cap.
        let h = if seg.mesh_freq > 0.0 {
            let (start, end) = model.stiffness.zones()[zone.min(model.stiffness.zones().len() - 1)];
            let length = (end - start) / seg.mesh_freq;
            length / (length / cap * (1.0 - 1e-12)).ceil().max(1.0)
        } else {
            cap
        };
        // L (SI): the rates' columns, the oscillator's rows (set by `augmented_rhs`).
        let l_si: M = affine_columns(|z| augmented_rhs(model, seg, contact, z).0);
        let q_si = dissipation_form(model, seg, contact);
        // δ and δ̇ as rows of z.
        let kin_row = |rate: bool| {
            let rows = affine_columns(|z: &V| {
                let mut y = [0.0; N_STATE];
                y[..N_LINEAR].copy_from_slice(&z.as_slice()[..N_LINEAR]);
                let k = model.kinematics_with_ste(seg.t0, &y, seg, (z[SIN], z[COS]));
                SVector::<f64, 1>::new(if rate { k.delta_rate } else { k.delta })
            });
            rows.row(0).transpose()
        };
        let (w_delta, w_rate) = (kin_row(false), kin_row(true));

        let scale = scales(model, &l_si, cap);
        let l = M::from_fn(|i, j| l_si[(i, j)] * scale[j] / scale[i]);
        let q = M::from_fn(|i, j| q_si[(i, j)] * scale[i] * scale[j]);
        let w_delta = w_delta.component_mul(&scale);
        let w_rate = w_rate.component_mul(&scale);

        let (rungs, powers) = rungs_and_powers(&l, &q, h, |big: Big| big.exp());
        // Half samples: E((k + ½) h)ᵀ w = E(h/2)ᵀ E(k h)ᵀ w.
        let half = rungs[0].e.transpose();
        let rows = |w: &V| -> Vec<V> {
            powers
                .iter()
                .flat_map(|p| {
                    let whole = p.e.transpose() * w;
                    [whole, half * whole]
                })
                .collect()
        };
        let (delta_rows, rate_rows) = (rows(&w_delta), rows(&w_rate));
        Propagator {
            key,
            scale,
            h,
            l,
            q,
            rungs,
            powers,
            delta_rows,
            rate_rows,
            backlash: model.params.design.backlash_nominal,
        }
    }

    /// ζ of the state y at time t of the segment.
    fn to_scaled(&self, model: &Model, seg: &Segment, t: f64, y: &State) -> V {
        let (s, c) = model.ste_sin_cos(t, seg);
        let mut z = V::zeros();
        z.as_mut_slice()[..N_LINEAR].copy_from_slice(&y[..N_LINEAR]);
        z[SIN] = s;
        z[COS] = c;
        z[ONE] = 1.0;
        z.component_div(&self.scale)
    }

    /// The model's state from ζ and the dissipated energy.
    fn to_state(&self, zeta: &V, dissipated: f64) -> State {
        let mut y = [0.0; N_STATE];
        for (i, v) in y.iter_mut().enumerate().take(N_LINEAR) {
            *v = zeta[i] * self.scale[i];
        }
        y[DISSIPATED] = dissipated;
        y
    }

    /// (β, ζ) at τ ≥ 0 from ζ0 (β0 = 0): ζ = e^{τL̃} ζ0, and ζᵀβ the energy dissipated over τ.
    /// The sample before τ by its power, then the rungs of the rest's binary expansion, then
    /// a Taylor series of M below the finest rung.
    fn advance(&self, zeta0: &V, tau: f64) -> (V, V) {
        let (k, mut rest) = self.split(tau);
        let p = &self.powers[k];
        let mut state = (p.b * zeta0, p.e * zeta0);
        let mut size = 0.5 * self.h;
        for rung in &self.rungs {
            if rest >= size {
                state = rung.apply(state);
                rest -= size;
            }
            size *= 0.5;
        }
        if rest > 0.0 {
            state = self.taylor(state, rest);
        }
        state
    }

    /// ζ alone at τ (as `advance`, a third of the work): for the switch functions.
    fn advance_state(&self, zeta0: &V, tau: f64) -> V {
        let (k, mut rest) = self.split(tau);
        let mut zeta = self.powers[k].e * zeta0;
        let mut size = 0.5 * self.h;
        for rung in &self.rungs {
            if rest >= size {
                zeta = rung.e * zeta;
                rest -= size;
            }
            size *= 0.5;
        }
        if rest > 0.0 {
            let (mut sum, mut term) = (zeta, zeta);
            for k in 1..=14 {
                term = (self.l * term) * (rest / k as f64);
                sum += term;
                if term.amax() <= 1e-17 * sum.amax() {
                    break;
                }
            }
            zeta = sum;
        }
        zeta
    }

    /// τ as k whole samples and the rest.
    fn split(&self, tau: f64) -> (usize, f64) {
        let k = ((tau / self.h) as usize).min(MAX_SAMPLES);
        (k, tau - k as f64 * self.h)
    }

    /// e^{τM} (β, ζ) by its Taylor series, for τ below the finest rung (‖τ L̃‖ ≤ 1/16, the
    /// blocks of M̃ are L̃ and Q̃: each term is at most 1/16 of the one before, so 14 terms
    /// reach rounding; the loop stops earlier when the terms do).
    fn taylor(&self, (beta, zeta): (V, V), tau: f64) -> (V, V) {
        let (mut sb, mut sz) = (beta, zeta);
        let (mut tb, mut tz) = (beta, zeta);
        // ζ's sum stops exactly where `advance_state`'s does, so that both give the same
        // bits (a switch located on one is past the switch on the other); β's may go on.
        let mut zeta_done = false;
        for k in 1..=14 {
            let f = tau / k as f64;
            let nb = (self.q * tz - self.l.tr_mul(&tb)) * f;
            tz = (self.l * tz) * f;
            tb = nb;
            sb += tb;
            if !zeta_done {
                sz += tz;
                zeta_done = tz.amax() <= 1e-17 * sz.amax();
            }
            if zeta_done && tb.amax() <= 1e-17 * sb.amax() {
                break;
            }
        }
        (sb, sz)
    }

    /// The switch values (δ ∓ b_t and rates) of a scaled state.
    fn switch_values(&self, delta: f64, rate: f64) -> SwitchValues {
        SwitchValues {
            g: (delta - self.backlash, delta + self.backlash),
            rate: (rate, rate),
        }
    }
}

impl Exponential {
    fn propagator(
        &mut self,
        model: &Model,
        opts: &SolverOptions,
        seg: &Segment,
        contact: Contact,
    ) -> Arc<Propagator> {
        let key = Key::of(model, seg, contact);
        if let Some(p) = self.entries.iter().find(|p| p.key == key) {
            return p.clone();
        }
        if self.entries.len() >= CACHE_ENTRIES {
            self.entries.clear();
        }
        let p = Arc::new(Propagator::build(model, opts, seg, contact));
        self.entries.push(p.clone());
        p
    }

    /// The state at time t inside the step `dense` (made by `step`): from the state at its
    /// start, without a new matrix exponential.
    pub(crate) fn eval(
        &mut self,
        model: &Model,
        opts: &SolverOptions,
        dense: &Dense,
        t: f64,
    ) -> State {
        // A step Dormand–Prince took for the time-varying propagation (off its grid) has
        // its dense output; the exponential integrator's steps keep only their start.
        if dense.rc[1..].iter().any(|r| r.iter().any(|&v| v != 0.0)) {
            return dense.eval(t);
        }
        if varies_in_zone(model) {
            if let Some(y) = self.varying_eval(model, opts, dense, t) {
                return y;
            }
            return dense.eval(t);
        }
        if semilinear::applies(model) {
            if let Some(y) = self.semilinear_eval(model, opts, dense, t) {
                return y;
            }
            return dense.eval(t);
        }
        let p = self.propagator(model, opts, &dense.seg, dense.contact);
        let y0 = &dense.rc[0];
        let zeta0 = p.to_scaled(model, &dense.seg, dense.t0, y0);
        let (beta, zeta) = p.advance(&zeta0, (t - dense.t0).max(0.0));
        p.to_state(&zeta, y0[DISSIPATED] + zeta.dot(&beta))
    }

    /// One step: up to `MAX_SAMPLES` samples, to the zone end at most, cut at the first
    /// contact switch. The step is recorded as the integrator's dense output: its start
    /// time and state (`rc[0]`; the other coefficients unused), from which `eval` computes
    /// any time inside it — so a serialised state holds it in the same layout.
    pub(crate) fn step(
        &mut self,
        it: &mut Integrator,
        model: &Model,
        opts: &SolverOptions,
    ) -> Result<(), StepError> {
        if varies_in_zone(model) {
            return self.varying_step(it, model, opts);
        }
        if semilinear::applies(model) {
            return self.semilinear_step(it, model, opts);
        }
        let t_zone = it.seg.zone_end_time();
        let room = t_zone - it.t;
        if room <= ZONE_SLIVER * it.t.abs().max(1e-3) {
            it.t = it.t.max(t_zone);
            it.next_zone(model);
            return Ok(());
        }
        it.step_start = None;
        let p = self.propagator(model, opts, &it.seg, it.contact);
        let (t0, y0, seg, contact) = (it.t, it.y, it.seg, it.contact);
        let zeta0 = p.to_scaled(model, &seg, t0, &y0);
        if zeta0.iter().any(|v| !v.is_finite()) {
            return Err(StepError::NonFinite(t0));
        }
        // The state outside its mode at the start (a switch that rounding put exactly on
        // the boundary): switch now, as Dormand–Prince does.
        // The switch values at the start and wherever a switch is located come from the
        // model's kinematics of the state (as Dormand–Prince's): the state just past a
        // located switch is then, bit for bit, outside the old mode when the next step
        // checks it. The samples in between use the precomputed rows (rounding apart, the
        // same values), and a bracket they suggest is confirmed on the kinematics.
        let start = SwitchValues::of(&model.kinematics(t0, &y0, &seg));
        if start.watched(contact).0.iter().any(|&g| g < 0.0) {
            it.switch_to(model, t0, start.mode());
            return Ok(());
        }
        // How far: `n` whole samples, then (`partial`) the rest to the zone end. From a zone
        // start the room is a whole number of samples up to the rounding of t_zone − t.
        let ratio = room / p.h;
        let whole = ratio.round();
        let rounding = 1e-13 * room + 8.0 * f64::EPSILON * t_zone.abs();
        let (n, partial, hits_zone_end) = if whole >= 1.0
            && (room - whole * p.h).abs() <= rounding
            && whole <= MAX_SAMPLES as f64
        {
            (whole as usize, false, true)
        } else if ratio > MAX_SAMPLES as f64 {
            (MAX_SAMPLES, false, false)
        } else {
            (ratio.floor() as usize, true, true)
        };
        let tau_end = if hits_zone_end { room } else { n as f64 * p.h };
        let t1 = if hits_zone_end { t_zone } else { t0 + tau_end };
        let end_partial = partial.then(|| p.advance(&zeta0, tau_end));
        // Switch samples every half sample (a quarter of the zone's shortest natural period
        // at most: the Hermite dip check between them then follows the switch functions
        // closer than Dormand–Prince's between its step ends, which at the default
        // tolerances are about half the cap), then the end of a partial step.
        let halves = 2 * n + usize::from(partial && (2 * n + 1) as f64 * 0.5 * p.h < tau_end);
        let sample = |j: usize| -> (f64, SwitchValues) {
            match &end_partial {
                Some((_, zeta)) if j > halves => (
                    tau_end,
                    p.switch_values(p.delta_rows[0].dot(zeta), p.rate_rows[0].dot(zeta)),
                ),
                _ => (
                    j as f64 * 0.5 * p.h,
                    p.switch_values(p.delta_rows[j].dot(&zeta0), p.rate_rows[j].dot(&zeta0)),
                ),
            }
        };
        let watch = |tau: f64, which: usize| {
            let y = p.to_state(&p.advance_state(&zeta0, tau), 0.0);
            SwitchValues::of(&model.kinematics(t0 + tau, &y, &seg))
                .watched(contact)
                .0[which]
        };
        let last = halves + usize::from(partial);
        let found = scan_for_switch(last, start, sample, contact, &watch, t0, opts.event_tol);
        let dense = step_record(t0, tau_end, t1, y0, contact, seg, it.counters);
        it.counters.steps += 1;
        match found {
            Some((t_switch, which)) => {
                let (beta, zeta) = p.advance(&zeta0, t_switch - t0);
                it.y = p.to_state(&zeta, y0[DISSIPATED] + zeta.dot(&beta));
                let mut dense = dense;
                dense.t_end = t_switch;
                it.dense = Some(dense);
                let to = crate::solver::mode_after_crossing(contact, which);
                it.switch_to(model, t_switch, to);
            }
            None => {
                let (beta, zeta) =
                    end_partial.unwrap_or_else(|| p.powers[n].apply((V::zeros(), zeta0)));
                let y1 = p.to_state(&zeta, y0[DISSIPATED] + zeta.dot(&beta));
                if y1.iter().any(|v| !v.is_finite()) {
                    return Err(StepError::NonFinite(t0));
                }
                it.dense = Some(dense);
                it.t = t1;
                it.y = y1;
                if hits_zone_end {
                    it.next_zone(model);
                }
            }
        }
        Ok(())
    }
}

/// The first contact switch between two samples (times τ from the step start t0, switch
/// values at each), as Dormand–Prince's `locate_switch` finds one between its step ends: a
/// watched function that leaves its mode at the later sample, or a dip of the Hermite cubic
/// of its values and rates below zero confirmed on the exact solution; refined by the
/// Illinois method to `tol`. Returns the time just past the switch and which function.
/// The first contact switch between the step's half samples 1…`count` (`sample(j)`: the
/// time after t0 and the switch values there; `start` those at t0), by [`first_bracket`]
/// on each pair of neighbours in turn: its time and which switch.
pub(crate) fn scan_for_switch(
    count: usize,
    start: SwitchValues,
    mut sample: impl FnMut(usize) -> (f64, SwitchValues),
    contact: Contact,
    watch: &impl Fn(f64, usize) -> f64,
    t0: f64,
    tol: f64,
) -> Option<(f64, usize)> {
    let mut prev = (0.0, start);
    for j in 1..=count {
        let cur = sample(j);
        if let Some(hit) = first_bracket(prev, cur, contact, watch, t0, tol) {
            return Some(hit);
        }
        prev = cur;
    }
    None
}

/// The record of an exponential step from t0 over `h` (ending at `t_end`) in the simulator's
/// [`Dense`] form: the start state and no polynomial, since the step's own propagators give
/// the states inside it.
pub(crate) fn step_record(
    t0: f64,
    h: f64,
    t_end: f64,
    y0: State,
    contact: Contact,
    seg: Segment,
    counters: crate::solver::Counters,
) -> Dense {
    Dense {
        t0,
        h,
        t_end,
        rc: [
            y0,
            [0.0; N_STATE],
            [0.0; N_STATE],
            [0.0; N_STATE],
            [0.0; N_STATE],
        ],
        contact,
        seg,
        counters,
    }
}

fn first_bracket(
    (ta, a): (f64, SwitchValues),
    (tb, b): (f64, SwitchValues),
    contact: Contact,
    watch: &impl Fn(f64, usize) -> f64,
    t0: f64,
    tol: f64,
) -> Option<(f64, usize)> {
    let (ga, ra) = a.watched(contact);
    let (gb, rb) = b.watched(contact);
    let dt = tb - ta;
    let mut best: Option<(f64, usize)> = None;
    for which in 0..2 {
        let (g0, g1) = (ga[which], gb[which]);
        let bracket = if g1 <= 0.0 && g0 >= 0.0 && !(g1 == 0.0 && g0 == 0.0) {
            // Confirmed on the kinematics (a sample's row may round to the other side).
            let g1 = watch(tb, which);
            (g1 <= 0.0).then_some((tb, g1))
        } else if g0 > 0.0 && g1 > 0.0 && g0.is_finite() && g1.is_finite() {
            hermite_dip(g0, ra[which] * dt, g1, rb[which] * dt).and_then(|theta| {
                let tm = ta + theta * dt;
                let gm = watch(tm, which);
                (gm <= 0.0).then_some((tm, gm))
            })
        } else {
            None
        };
        if let Some((t_out, g_out)) = bracket {
            let g = |t: f64| watch(t - t0, which);
            let t_switch = refine(g, t0 + ta, g0, t0 + t_out, g_out, tol);
            if best.is_none_or(|(tb_best, _)| t_switch < tb_best) {
                best = Some((t_switch, which));
            }
        }
    }
    best
}
