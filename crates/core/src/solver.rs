//! The integrator: Dormand–Prince 5(4) with PI step control, its 4th-order dense output,
//! contact-switch location on the dense output, and steps that end exactly on the
//! stiffness-zone boundaries.
//!
//! Hand-written because it must be event-accurate for a piecewise-smooth system and fast on
//! a fixed 14-element state: general-purpose Rust ODE crates run 0.6–5 M steps/s on a
//! 12-state system on this machine (a plain RK4 on `[f64; 12]` ≈ 9.6 M steps/s), and none
//! locates events on the dense output while stepping onto known discontinuity times.
//!
//! The step sequence depends only on the model, the tolerances and the input history — never
//! on where the caller asks for output — so `advance_to` in any chunking gives the same
//! trajectory (outputs between steps come from the dense output).

use crate::model::{Contact, MeshKinematics, Model, N_CONTROLLED, N_STATE, Segment, State};
use crate::stiffness::MAX_ZONES;
use nalgebra::Complex;
use std::f64::consts::PI;

// Dormand–Prince 5(4) tableau (Dormand & Prince 1980; Hairer, Nørsett & Wanner, Table II.5.2).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Error estimate: difference between the 5th- and 4th-order weights.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense output of order 4 (Hairer's DOPRI5 `contd5`).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// |R(z)| of Dormand–Prince 5(4)'s stability function R(z) = Σ_{k≤5} z^k/k! + z^6/600 (the
/// factor a step of size h multiplies a mode y' = λ y by, z = hλ).
fn dopri5_amplification(z: Complex<f64>) -> f64 {
    const COEF: [f64; 7] = [
        1.0,
        1.0,
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 600.0,
    ];
    COEF.iter()
        .rev()
        .fold(Complex::new(0.0, 0.0), |acc, &c| acc * z + c)
        .norm()
}

/// The distance r from the origin to the edge of Dormand–Prince 5(4)'s stability region
/// along the ray z = r e^{iθ} (|R| ≤ 1 on all of [0, r]); θ in (π/2, π] for decaying modes.
pub(crate) fn dopri5_stability_radius(theta: f64) -> f64 {
    let ray = Complex::from_polar(1.0, theta);
    let unstable = |r: f64| dopri5_amplification(ray * r) > 1.0;
    // Scan for the first unstable point, then bisect. The scan step, 0.01 of the region's
    // size (≈ 3.3), would step over an unstable sliver thinner than that on the ray, which
    // Dormand–Prince's region does not have in the left half-plane.
    let step = 1e-2;
    let mut r = step;
    while r < STABILITY_REACH && !unstable(r) {
        r += step;
    }
    let (mut lo, mut hi) = (r - step, r);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if unstable(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo
}

/// Beyond this distance from the origin Dormand–Prince 5(4) is unstable in every direction
/// (its region reaches ≈ 3.4).
const STABILITY_REACH: f64 = 5.0;

/// The longest step that keeps every eigenvalue λ (1/s) inside the stability region:
/// min over λ of radius(arg λ) / |λ| (∞ for no non-zero eigenvalue; the rigid-body zeros
/// and a growing mode, Re λ > 0, which no step size damps, are skipped). The radius is
/// found by a scan, so the eigenvalues are taken largest first, once per conjugate pair,
/// and one that cannot lower the minimum (STABILITY_REACH / |λ| above it) is skipped.
pub fn stable_step(eigenvalues: &[Complex<f64>]) -> f64 {
    let scale = eigenvalues.iter().map(|l| l.norm()).fold(0.0, f64::max);
    let mut decaying: Vec<Complex<f64>> = eigenvalues
        .iter()
        .copied()
        .filter(|l| l.norm() > 1e-9 * scale && l.re < 0.0 && l.im >= 0.0)
        .collect();
    decaying.sort_by(|a, b| b.norm().total_cmp(&a.norm()));
    let mut best = f64::INFINITY;
    for l in decaying {
        if STABILITY_REACH / l.norm() < best {
            best = best.min(dopri5_stability_radius(l.arg()) / l.norm());
        }
    }
    best
}

/// Relative length below which a zone left over from a restart is skipped (its stiffness
/// would act for less than 1e-12 of the current time).
pub(crate) const ZONE_SLIVER: f64 = 1e-12;

/// Torque-driven: steps are aimed this factor past the predicted zone crossing (see
/// `Integrator::step`).
const ZONE_AIM: f64 = 1.02;

/// Tolerances and step limits, resolved from the parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    pub rel_tol: f64,
    /// Absolute tolerance per controlled component.
    pub abs_tol: [f64; N_CONTROLLED],
    /// The largest step in any zone.
    pub max_step: f64,
    /// The largest step in each stiffness zone (`MeshStiffness::zones`).
    pub zone_max_step: [f64; MAX_ZONES],
    /// Longest step right at a jump of the mesh stiffness, where the post-jump ramp starts
    /// (see `Integrator::jump_ramp_limit`).
    pub jump_step: f64,
    /// > 0: every step has this length (except where an event or zone end cuts it).
    pub fixed_step: f64,
    pub event_tol: f64,
}

/// Counters of the integration since the start.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Counters {
    pub steps: u64,
    pub rejected: u64,
    pub rhs_evals: u64,
    /// Drive flank → separated.
    pub contact_losses: u64,
    /// Any mode → back flank.
    pub back_flank_impacts: u64,
    /// Separated → drive flank.
    pub drive_flank_impacts: u64,
}

impl Counters {
    /// Counts a contact switch from mode `from` to `to` (the integrator's and a Model
    /// Exchange adapter's event mode count alike).
    pub fn count_switch(&mut self, from: Contact, to: Contact) {
        match (from, to) {
            (Contact::Drive, Contact::Separated) => self.contact_losses += 1,
            (_, Contact::Back) => self.back_flank_impacts += 1,
            (Contact::Separated, Contact::Drive) => self.drive_flank_impacts += 1,
            _ => {}
        }
    }
}

/// The continuous extension of the last accepted step, valid on [t0, t_end].
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Dense {
    pub(crate) t0: f64,
    pub(crate) h: f64,
    pub(crate) t_end: f64,
    pub(crate) rc: [State; 5],
    pub(crate) contact: Contact,
    pub(crate) seg: Segment,
    pub(crate) counters: Counters,
}

impl Dense {
    #[inline]
    pub(crate) fn eval(&self, t: f64) -> State {
        let th = (t - self.t0) / self.h;
        let th1 = 1.0 - th;
        let mut y = [0.0; N_STATE];
        for i in 0..N_STATE {
            let r = &self.rc;
            y[i] = r[0][i] + th * (r[1][i] + th1 * (r[2][i] + th * (r[3][i] + th1 * r[4][i])));
        }
        y
    }
}

/// A contact switch located by the integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwitchEvent {
    pub time: f64,
    pub from: Contact,
    pub to: Contact,
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Integrator {
    pub(crate) t: f64,
    pub(crate) y: State,
    /// f(t, y) in the current mode and segment (first stage of the next step).
    pub(crate) k1: State,
    /// Proposed next step.
    pub(crate) h: f64,
    /// Previous error norm for the PI controller.
    pub(crate) err_old: f64,
    pub(crate) contact: Contact,
    pub(crate) seg: Segment,
    pub(crate) dense: Option<Dense>,
    pub(crate) counters: Counters,
    /// The last located contact switch, if any.
    pub(crate) last_switch: Option<SwitchEvent>,
    /// Every located switch, when recording is on (diagnostics; not part of the state).
    pub(crate) switch_log: Option<Vec<SwitchEvent>>,
    /// The switch values and the transmission error's angle at `t` when the last step
    /// ended there normally: a cache that saves one kinematics evaluation and one sin_cos
    /// per step (None after a restart or an event).
    pub(crate) step_start: Option<StepStart>,
    /// The stage rotations of the last step size (a cache: a pure function of the step).
    ste_rotation: Option<SteRotation>,
}

/// What a step needs at its start besides the state: the switch values and (sin, cos) of
/// the transmission error's angle 2π φ(t).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct StepStart {
    pub(crate) switch: SwitchValues,
    pub(crate) ste: (f64, f64),
}

impl StepStart {
    fn at(model: &Model, t: f64, y: &State, seg: &Segment) -> StepStart {
        let ste = model.ste_sin_cos(t, seg);
        StepStart {
            switch: SwitchValues::of(&model.kinematics_with_ste(t, y, seg, ste)),
            ste,
        }
    }
}

/// The transmission error's (sin, cos) at the interior stages t + c_i h (i = 2…5) by
/// rotating those at the step start through 2π f_m c_i h, instead of one sin_cos per
/// stage. With the shorter dependency chain of the right-hand side (gradient form of the
/// rates, see `Model::kinematics_with_ste`) −10 % run time at loose tolerances and −5 % at
/// the defaults; either alone measured no gain (A/B): the step was bound by both the chain
/// and the sin_cos throughput. The rotations repeat while the step size does (at the
/// cap); a changed step costs four sin_cos. The
/// step's end (stages 6 and 7) takes one direct sin_cos, which the next step starts from,
/// so that the end of a step is bit-identical to a restart there (a restored state).
#[derive(Debug, Clone, Copy, PartialEq)]
struct SteRotation {
    /// 2π f_m h: what the rotations are a function of.
    advance: f64,
    /// (sin, cos) of c_i × advance for c2…c5.
    by_stage: [(f64, f64); 4],
}

impl SteRotation {
    fn new(advance: f64) -> SteRotation {
        SteRotation {
            advance,
            by_stage: [C2, C3, C4, C5].map(|c| libm::sincos(c * advance)),
        }
    }

    /// (sin, cos) of (the angle at the step start + c_i × advance), stage index 0…3.
    #[inline(always)]
    fn rotate(&self, stage: usize, (s0, c0): (f64, f64)) -> (f64, f64) {
        let (sb, cb) = self.by_stage[stage];
        (s0 * cb + c0 * sb, c0 * cb - s0 * sb)
    }
}

/// The two switch functions g = (δ − b_t, δ + b_t) and their time derivatives at one
/// instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SwitchValues {
    pub(crate) g: (f64, f64),
    pub(crate) rate: (f64, f64),
}

impl SwitchValues {
    pub(crate) fn of(kin: &MeshKinematics) -> SwitchValues {
        SwitchValues {
            g: Model::switch_functions(kin),
            rate: (
                kin.delta_rate - kin.backlash_rate,
                kin.delta_rate + kin.backlash_rate,
            ),
        }
    }

    /// The functions watched in mode `contact` and their rates, signed so that g > 0 means
    /// "still in the mode" (∞ and rate 0 for a slot that mode does not watch).
    pub(crate) fn watched(&self, contact: Contact) -> ([f64; 2], [f64; 2]) {
        let (gd, gb) = self.g;
        let (rd, rb) = self.rate;
        match contact {
            Contact::Drive => ([gd, f64::INFINITY], [rd, 0.0]),
            Contact::Back => ([-gb, f64::INFINITY], [-rb, 0.0]),
            Contact::Separated => ([-gd, gb], [-rd, rb]),
        }
    }

    /// The mode these values put the state in: drive flank while δ − b_t > 0, back flank
    /// while δ + b_t < 0, separated otherwise (a state found outside its mode at a step's
    /// start switches to it at once).
    pub(crate) fn mode(&self) -> Contact {
        if self.g.0 > 0.0 {
            Contact::Drive
        } else if self.g.1 < 0.0 {
            Contact::Back
        } else {
            Contact::Separated
        }
    }
}

/// The mode that a crossing of the watched function `which` (`SwitchValues::watched`) leads
/// to from `contact`.
pub(crate) fn mode_after_crossing(contact: Contact, which: usize) -> Contact {
    match (contact, which) {
        (Contact::Drive, _) | (Contact::Back, _) => Contact::Separated,
        (Contact::Separated, 0) => Contact::Drive,
        (Contact::Separated, _) => Contact::Back,
    }
}

/// Why a step could not be taken.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum StepError {
    Underflow(f64),
    NonFinite(f64),
}

/// y + h Σ c_j k_j, with the number of terms known at compile time so the loops unroll.
/// The last stage, which the others wait on, enters last through one multiply-add:
/// (y + h Σ_{j<K} c_j k_j) + (h c_K) k_K.
#[inline(always)]
fn axpy<const K: usize>(y: &State, h: f64, c: [f64; K], k: [&State; K]) -> State {
    let mut out = *y;
    let h_last = h * c[K - 1];
    for i in 0..N_STATE {
        if K > 1 {
            let mut s = 0.0;
            for j in 0..K - 1 {
                s += c[j] * k[j][i];
            }
            out[i] += h * s;
        }
        out[i] += h_last * k[K - 1][i];
    }
    out
}

/// Exponent β of the previous error in the PI step-size controller (Hairer's DOPRI5).
const PI_BETA: f32 = 0.04;
/// Exponent of the current error: 1/5 − 0.75 β.
const PI_ALPHA: f32 = 0.2 - 0.75 * PI_BETA;

/// The factor the PI controller multiplies the step by, 0.9 err^(−α) err_old^β, from the
/// square of the current error norm and the previous norm, clamped to a change of 0.2–10×.
/// A factor to multiply (not a divisor): a division less on the chain between steps.
#[inline(always)]
fn pi_step_factor(err_squared: f64, err_old: f64) -> f64 {
    // In single precision: the factor is a heuristic, and the two double-precision pows
    // were 5 % of the run time.
    let factor =
        0.9 * libm::powf(err_squared as f32, -0.5 * PI_ALPHA) * libm::powf(err_old as f32, PI_BETA);
    f64::from(factor).clamp(0.2, 10.0)
}

/// Σ x in four interleaved partial sums: a quarter of the dependent additions of a
/// running sum.
#[inline(always)]
fn interleaved_sum<const N: usize>(x: &[f64; N]) -> f64 {
    let mut acc = [0.0; 4];
    for (i, v) in x.iter().enumerate() {
        acc[i % 4] += v;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// End of the stiffness zone that starts at (or contains) `phase` ∈ [0, 1): the next
/// switch phase of the stiffness model, or 1 (the mesh-period boundary, used by every
/// model so that the phase stays in [0, 1)).
pub(crate) fn zone_end_after(model: &Model, phase: f64) -> f64 {
    model
        .stiffness
        .switch_phases()
        .iter()
        .copied()
        .find(|&s| s > phase)
        .unwrap_or(1.0)
}

/// The stiffness zone [start, end) that contains `phase` ∈ [0, 1).
pub fn zone_bounds(model: &Model, phase: f64) -> (f64, f64) {
    let start = model
        .stiffness
        .switch_phases()
        .iter()
        .copied()
        .rfind(|&s| s <= phase)
        .unwrap_or(0.0);
    (start, zone_end_after(model, phase))
}

/// The index of the stiffness zone a segment is in (`MeshStiffness::zones`): the zone that
/// ends at its `zone_end`.
pub(crate) fn zone_index(model: &Model, seg: &Segment) -> usize {
    let below = model
        .stiffness
        .switch_phases()
        .iter()
        .filter(|&&s| s < seg.zone_end);
    below.count().saturating_sub(1).min(MAX_ZONES - 1)
}

/// How fast the step limit after a stiffness jump grows back to the cap: by this factor per
/// step (see `Integrator::jump_ramp_limit`).
const JUMP_RAMP_GROWTH: f64 = 1.25;

/// Time since the stiffness last jumped (the start of the current zone), extrapolated with
/// the segment's mesh frequency; None for a smooth stiffness model or at standstill.
fn time_since_stiffness_jump(model: &Model, seg: &Segment, t: f64) -> Option<f64> {
    let switches = model.stiffness.switch_phases();
    if switches.is_empty() || seg.mesh_freq <= 0.0 {
        return None;
    }
    let zone_start = switches
        .iter()
        .copied()
        .rfind(|&s| s <= seg.phase0)
        .unwrap_or(0.0);
    Some(((seg.phase(t) - zone_start) / seg.mesh_freq).max(0.0))
}

impl Integrator {
    /// The longest step allowed at time t after a jump of the mesh stiffness: `jump_step`
    /// right at the jump, growing by `JUMP_RAMP_GROWTH` per step (h_k = h_0 g^k, which after
    /// τ = Σ h is h_0 + (g − 1) τ) until the zone's cap takes over, four to five steps later
    /// for the defaults. The jump rings the stiff mesh mode, which steps near the cap
    /// (|hλ| ≈ 2.7) misintegrate at loose tolerances while the error estimate misjudges
    /// it. Measured on the SciPy comparison's case (rectangular stiffness, rel_tol 1e-3,
    /// abs_tol 1e-6 m): DTE error 1.64e-7 → 6.1e-8 m for 3 % more steps; with the default
    /// potential-energy stiffness no gain at loose tolerances (3 % more steps), no change at
    /// the default ones (docs/model.md §8).
    fn jump_ramp_limit(&self, model: &Model, opts: &SolverOptions) -> f64 {
        match time_since_stiffness_jump(model, &self.seg, self.t) {
            Some(tau) => opts.jump_step + (JUMP_RAMP_GROWTH - 1.0) * tau,
            None => f64::INFINITY,
        }
    }

    pub(crate) fn new(
        model: &Model,
        t: f64,
        y: State,
        contact: Contact,
        seg: Segment,
        h0: f64,
    ) -> Self {
        let k1 = model.rhs(t, &y, &seg, contact);
        Integrator {
            t,
            y,
            k1,
            h: h0,
            err_old: 1e-4,
            contact,
            seg,
            dense: None,
            counters: Counters::default(),
            last_switch: None,
            switch_log: None,
            step_start: None,
            ste_rotation: None,
        }
    }

    /// Restarts from (t, y) with a new segment (inputs changed): drops the dense output and
    /// the FSAL stage.
    pub(crate) fn restart(
        &mut self,
        model: &Model,
        t: f64,
        y: State,
        contact: Contact,
        seg: Segment,
    ) {
        self.t = t;
        self.y = y;
        self.contact = contact;
        self.seg = seg;
        self.k1 = model.rhs(t, &y, &seg, contact);
        self.counters.rhs_evals += 1;
        self.dense = None;
        self.step_start = None;
    }

    /// The square of the RMS error norm, err². Squared because the step control needs no
    /// square root: it sits on the chain from one step to the next (as does the sum, which
    /// is not a running one, and the mean, a multiplication).
    fn error_norm_squared(opts: &SolverOptions, y0: &State, y1: &State, err: &State) -> f64 {
        let mut squares = [0.0; N_CONTROLLED];
        for i in 0..N_CONTROLLED {
            let sc = opts.abs_tol[i] + opts.rel_tol * y0[i].abs().max(y1[i].abs());
            let e = err[i] / sc;
            squares[i] = e * e;
        }
        interleaved_sum(&squares) * (1.0 / N_CONTROLLED as f64)
    }

    /// Moves to the next stiffness zone (called when t has reached the zone end; when
    /// torque-driven, when the phase has left the zone, in either direction).
    pub(crate) fn next_zone(&mut self, model: &Model) {
        self.enter_zone(model, None);
    }

    /// `next_zone`; when torque-driven, with the phase taken as `phase` instead of the one
    /// of the state (a crossing that rounding left a hair ahead).
    fn enter_zone(&mut self, model: &Model, phase: Option<f64>) {
        if model.torque_driven {
            self.seg = model.rebase(self.t, &mut self.y, &self.seg, phase);
        } else {
            let mut phase0 = self.seg.zone_end;
            if phase0 >= 1.0 {
                phase0 = 0.0;
            }
            // The reference angle only keeps count here (the phase law is in time).
            self.seg.angle0 += self.seg.speed * (self.t - self.seg.t0);
            self.seg.t0 = self.t;
            self.seg.phase0 = phase0;
            self.seg.zone_start = phase0;
            self.seg.zone_end = zone_end_after(model, phase0);
        }
        // The phase law changed: recompute rather than reuse (keeps every run bit-identical
        // to one restored from a serialised state, which has no cache).
        self.step_start = None;
        self.k1 = model.rhs(self.t, &self.y, &self.seg, self.contact);
        self.counters.rhs_evals += 1;
    }

    /// One accepted step (with as many rejected attempts as the error control needs),
    /// ending at the first contact switch or zone boundary it meets.
    pub(crate) fn step(&mut self, model: &Model, opts: &SolverOptions) -> Result<(), StepError> {
        let torque = model.torque_driven;
        let (t_zone, room) = if torque {
            // The zone ends are events of the pinion angle: the step is aimed a little past
            // the predicted crossing, which `locate_zone_crossing` then finds on the dense
            // output (aiming exactly would leave slivers half of the time).
            let phase = model.mesh_phase(self.t, &self.y, &self.seg);
            if phase >= self.seg.zone_end || phase < self.seg.zone_start {
                self.next_zone(model);
                return Ok(());
            }
            let rate = model.mesh_phase_rate(&self.y, &self.seg);
            let (room, towards) = if rate > 0.0 {
                ((self.seg.zone_end - phase) / rate, self.seg.zone_end)
            } else if rate < 0.0 {
                // Just below the zone start: the previous zone.
                let below = self.seg.zone_start - ZONE_SLIVER;
                ((self.seg.zone_start - phase) / rate, below)
            } else {
                (f64::INFINITY, phase)
            };
            // A crossing within rounding of the current time: change zones without a step,
            // as below.
            if room <= ZONE_SLIVER * self.t.abs().max(1e-3) {
                self.enter_zone(model, Some(towards));
                return Ok(());
            }
            (f64::INFINITY, ZONE_AIM * room)
        } else {
            let t_zone = self.seg.zone_end_time();
            let room = t_zone - self.t;
            // A zone end within rounding of the current time (a restart a hair before a
            // boundary): switch zones without a step. The threshold sits well above the
            // step-underflow limit below, so such slivers can never end in an underflow.
            if room <= ZONE_SLIVER * self.t.abs().max(1e-3) {
                self.t = self.t.max(t_zone);
                self.next_zone(model);
                return Ok(());
            }
            (t_zone, room)
        };
        // The switch functions at the step start; if the state already lies outside the
        // current mode (a switch that rounding put exactly on the boundary, or one the
        // sampling missed), switch now, without a step.
        let start = self
            .step_start
            .unwrap_or_else(|| StepStart::at(model, self.t, &self.y, &self.seg));
        if start
            .switch
            .watched(self.contact)
            .0
            .iter()
            .any(|&g| g < 0.0)
        {
            self.switch_to(model, self.t, start.switch.mode());
            return Ok(());
        }
        let fixed = opts.fixed_step > 0.0;
        let mut h = if fixed {
            opts.fixed_step
        } else {
            self.h
                .min(opts.zone_max_step[zone_index(model, &self.seg)])
                .min(self.jump_ramp_limit(model, opts))
        };
        loop {
            let hits_zone_end = !torque && h >= room;
            if hits_zone_end {
                h = room;
            } else if torque {
                h = h.min(room);
            }
            if h <= 1e-14 * self.t.abs().max(1e-3) {
                return Err(StepError::Underflow(self.t));
            }
            let t = self.t;
            let seg = self.seg;
            let c = self.contact;
            let advance = 2.0 * PI * seg.mesh_freq * h;
            let rot = match self.ste_rotation {
                Some(rot) if rot.advance == advance => rot,
                _ => *self.ste_rotation.insert(SteRotation::new(advance)),
            };
            let y = &self.y;
            let k1 = &self.k1;
            let f = |tt: f64, yy: &State, ste| model.rhs_with_ste(tt, yy, &seg, c, ste).0;
            let ste_at = |stage| rot.rotate(stage, start.ste);
            let k2 = f(t + C2 * h, &axpy(y, h, [A21], [k1]), ste_at(0));
            let k3 = f(t + C3 * h, &axpy(y, h, [A31, A32], [k1, &k2]), ste_at(1));
            let k4 = f(
                t + C4 * h,
                &axpy(y, h, [A41, A42, A43], [k1, &k2, &k3]),
                ste_at(2),
            );
            let k5 = f(
                t + C5 * h,
                &axpy(y, h, [A51, A52, A53, A54], [k1, &k2, &k3, &k4]),
                ste_at(3),
            );
            let t1 = if hits_zone_end { t_zone } else { t + h };
            let ste_end = model.ste_sin_cos(t1, &seg);
            let k6 = f(
                t1,
                &axpy(y, h, [A61, A62, A63, A64, A65], [k1, &k2, &k3, &k4, &k5]),
                ste_end,
            );
            let y1 = axpy(y, h, [A71, A73, A74, A75, A76], [k1, &k3, &k4, &k5, &k6]);
            let (k7, kin_end) = model.rhs_with_ste(t1, &y1, &seg, c, ste_end);
            self.counters.rhs_evals += 6;
            let mut err = [0.0; N_STATE];
            for i in 0..N_STATE {
                err[i] = h
                    * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            }
            let en2 = Self::error_norm_squared(opts, y, &y1, &err);
            if !en2.is_finite() || y1.iter().any(|v| !v.is_finite()) {
                if fixed {
                    return Err(StepError::NonFinite(t));
                }
                self.counters.rejected += 1;
                h *= 0.1;
                continue;
            }
            if !fixed && en2 > 1.0 {
                // Rejected: shrink (no growth right after a rejection).
                self.counters.rejected += 1;
                h *= (0.9 * libm::pow(en2, -0.1)).clamp(0.2, 1.0); // 0.9 err^(−1/5)
                continue;
            }
            // Accepted: PI controller of Hairer's DOPRI5 (β = 0.04).
            if !fixed {
                let factor = pi_step_factor(en2, self.err_old);
                self.h = if hits_zone_end {
                    // A step cut short by the zone end says nothing about the next zone:
                    // keep the longer proposal (a stiffness jump there is met by
                    // `jump_ramp_limit`).
                    self.h.max(h * factor)
                } else {
                    h * factor
                };
                self.err_old = en2.sqrt().max(1e-4);
            }
            let mut rc = [[0.0; N_STATE]; 5];
            for i in 0..N_STATE {
                let ydiff = y1[i] - y[i];
                let bspl = h * k1[i] - ydiff;
                rc[0][i] = y[i];
                rc[1][i] = ydiff;
                rc[2][i] = bspl;
                rc[3][i] = ydiff - h * k7[i] - bspl;
                rc[4][i] = h
                    * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i]);
            }
            let dense = Dense {
                t0: t,
                h,
                t_end: t1,
                rc,
                contact: c,
                seg,
                counters: self.counters,
            };
            self.counters.steps += 1;
            let switch = self.locate_switch(model, opts, &dense, t1, start.switch, &kin_end);
            if torque
                && let Some(t_cross) = locate_zone_crossing(model, opts, &dense, &y1, t1)
                && switch.is_none_or(|(t_switch, _)| t_cross < t_switch)
            {
                let mut dense = dense;
                dense.t_end = t_cross;
                self.y = dense.eval(t_cross);
                self.dense = Some(dense);
                self.t = t_cross;
                self.step_start = None;
                self.next_zone(model);
                return Ok(());
            }
            match switch {
                Some((t_switch, new_contact)) => {
                    let y_switch = dense.eval(t_switch);
                    let mut dense = dense;
                    dense.t_end = t_switch;
                    self.dense = Some(dense);
                    self.y = y_switch;
                    self.switch_to(model, t_switch, new_contact);
                }
                None => {
                    self.dense = Some(dense);
                    self.t = t1;
                    self.y = y1;
                    self.step_start = Some(StepStart {
                        switch: SwitchValues::of(&kin_end),
                        ste: ste_end,
                    });
                    if hits_zone_end {
                        self.next_zone(model);
                    } else {
                        self.k1 = k7;
                    }
                }
            }
            return Ok(());
        }
    }

    /// Enters contact mode `to` at time `t` (the state `self.y` already belongs to `t`):
    /// counts the switch, logs it, restarts the FSAL stage.
    pub(crate) fn switch_to(&mut self, model: &Model, t: f64, to: Contact) {
        let from = self.contact;
        let event = SwitchEvent { time: t, from, to };
        self.t = t;
        self.last_switch = Some(event);
        if let Some(log) = self.switch_log.as_mut() {
            log.push(event);
        }
        self.counters.count_switch(from, to);
        self.contact = to;
        self.step_start = None;
        self.k1 = model.rhs(self.t, &self.y, &self.seg, self.contact);
        self.counters.rhs_evals += 1;
    }

    /// Looks for the first contact switch in (t0, t1] of the step. A watched function
    /// that is outside its mode at the step end brackets a switch by sign. One that is
    /// inside at both ends may still have dipped out and back in between (a grazing
    /// separation): the cubic Hermite interpolant of its values and rates at the two ends
    /// is checked for a dip, and the function evaluated on the dense output at the dip's
    /// minimum. Steps are at most 0.35–0.45 of the zone's shortest natural period (2.2–2.8
    /// rad of its fastest mode, see `automatic_zone_max_step` in simulator.rs), over which
    /// the cubic follows the switch function to 6–15 % of its oscillation — inside the
    /// margin of the dip test (a quarter of the end values).
    /// A second sample in mid-step (the previous design) found the same switches in every
    /// check (Fig. 3 and the switch tests of tests/physics.rs) and cost 14 % of the
    /// run time. The first bracket is refined by the Illinois method to `event_tol`.
    /// Returns the time just past the switch (the right end of the final bracket, where the
    /// new mode is already true) and the new mode.
    fn locate_switch(
        &mut self,
        model: &Model,
        opts: &SolverOptions,
        dense: &Dense,
        t1: f64,
        start: SwitchValues,
        kin_end: &MeshKinematics,
    ) -> Option<(f64, Contact)> {
        let seg = &dense.seg;
        let contact = dense.contact;
        // g > 0 means "still in the current mode" for each watched function.
        let watch = |t: f64, which: usize| {
            SwitchValues::of(&model.kinematics(t, &dense.eval(t), seg))
                .watched(contact)
                .0[which]
        };
        let target = |which: usize| mode_after_crossing(contact, which);
        let t0 = dense.t0;
        let dt = t1 - t0;
        // The step start is the previous step's end unless the integrator restarted there.
        let (g0, r0) = start.watched(contact);
        let (g1, r1) = SwitchValues::of(kin_end).watched(contact);
        // Earliest crossing among the watched functions in (t0, t1].
        let mut best: Option<(f64, usize)> = None;
        for which in 0..2 {
            let (ga, gb) = (g0[which], g1[which]);
            // A bracket: from inside (g ≥ 0, a start exactly on the boundary included) to
            // outside; or a dip of the interpolant below zero between two positive ends,
            // confirmed on the dense output.
            let bracket = if gb <= 0.0 && ga >= 0.0 && !(gb == 0.0 && ga == 0.0) {
                Some((t1, gb))
            } else if ga > 0.0 && gb > 0.0 && ga.is_finite() && gb.is_finite() {
                hermite_dip(ga, r0[which] * dt, gb, r1[which] * dt).and_then(|theta| {
                    let tm = t0 + theta * dt;
                    let gm = watch(tm, which);
                    (gm <= 0.0).then_some((tm, gm))
                })
            } else {
                None
            };
            if let Some((t_out, g_out)) = bracket {
                let tb = refine(|t| watch(t, which), t0, ga, t_out, g_out, opts.event_tol);
                if best.is_none_or(|(tb_best, _)| tb < tb_best) {
                    best = Some((tb, which));
                }
            }
        }
        best.map(|(tb, which)| (tb, target(which)))
    }
}

/// Torque-driven: the first time in (t0, t1] of the step at which the mesh phase leaves the
/// current stiffness zone (forwards past its end or backwards past its start), refined to
/// `event_tol` on the dense output (the right end of the final bracket: the phase is then
/// already in the next zone). The phase is monotone over a step unless the pinion reverses
/// within it, so the end values decide.
fn locate_zone_crossing(
    model: &Model,
    opts: &SolverOptions,
    dense: &Dense,
    y1: &State,
    t1: f64,
) -> Option<f64> {
    let seg = &dense.seg;
    let y0 = &dense.rc[0];
    let phase = |t: f64, y: &State| model.mesh_phase(t, y, seg);
    let (p0, p1) = (phase(dense.t0, y0), phase(t1, y1));
    // g > 0 inside the zone.
    let ends = [
        (seg.zone_end - p0, seg.zone_end - p1, true),
        (p0 - seg.zone_start, p1 - seg.zone_start, false),
    ];
    ends.into_iter()
        .filter(|&(ga, gb, _)| ga > 0.0 && gb <= 0.0)
        .map(|(ga, gb, forward)| {
            let g = |t: f64| {
                let p = phase(t, &dense.eval(t));
                if forward {
                    seg.zone_end - p
                } else {
                    p - seg.zone_start
                }
            };
            refine(g, dense.t0, ga, t1, gb, opts.event_tol)
        })
        .min_by(f64::total_cmp)
}

/// The position θ ∈ (0, 1) of an interior minimum of the cubic Hermite interpolant with
/// values p0, p1 and scaled slopes m0, m1 (= rate × interval) at θ = 0, 1, when that minimum
/// comes below a quarter of the smaller end value (so that the true function is worth
/// evaluating there); None otherwise. Both end values are positive.
#[inline(always)]
pub(crate) fn hermite_dip(p0: f64, m0: f64, p1: f64, m1: f64) -> Option<f64> {
    // The cubic lies within the hull of its Bernstein control points p0, p0 + m0/3,
    // p1 − m1/3, p1: when those stay above the threshold there is nothing to look for (the
    // common case, a few operations inlined into the step).
    let threshold = 0.25 * p0.min(p1);
    if (p0 + m0 * (1.0 / 3.0)).min(p1 - m1 * (1.0 / 3.0)) >= threshold {
        return None;
    }
    hermite_minimum(p0, m0, p1, m1, threshold)
}

/// The interior minimum of the Hermite cubic if it lies below `threshold` (see
/// `hermite_dip`).
#[cold]
#[inline(never)]
fn hermite_minimum(p0: f64, m0: f64, p1: f64, m1: f64, threshold: f64) -> Option<f64> {
    // p′(θ) = a θ² + b θ + c.
    let a = 6.0 * (p0 - p1) + 3.0 * (m0 + m1);
    let b = -6.0 * (p0 - p1) - 4.0 * m0 - 2.0 * m1;
    let c = m0;
    let value = |t: f64| {
        let (t2, t3) = (t * t, t * t * t);
        (2.0 * t3 - 3.0 * t2 + 1.0) * p0
            + (t3 - 2.0 * t2 + t) * m0
            + (-2.0 * t3 + 3.0 * t2) * p1
            + (t3 - t2) * m1
    };
    let mut roots = [f64::NAN; 2];
    if a.abs() <= 1e-12 * (b.abs() + c.abs()) {
        if b != 0.0 {
            roots[0] = -c / b;
        }
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc >= 0.0 {
            // Numerically stable pair of roots.
            let q = -0.5 * (b + b.signum() * disc.sqrt());
            roots = [q / a, if q != 0.0 { c / q } else { f64::NAN }];
        }
    }
    roots
        .into_iter()
        .filter(|&t| t > 0.0 && t < 1.0 && 2.0 * a * t + b > 0.0)
        .map(|t| (t, value(t)))
        .filter(|&(_, v)| v < threshold)
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .map(|(t, _)| t)
}

/// Illinois (modified regula falsi) on a bracket with g(ta) > 0 ≥ g(tb): returns the right
/// end of a bracket no wider than `tol` (or the point where g is exactly 0).
pub(crate) fn refine(
    g: impl Fn(f64) -> f64,
    mut ta: f64,
    mut ga: f64,
    mut tb: f64,
    mut gb: f64,
    tol: f64,
) -> f64 {
    let mut side = 0i8;
    for _ in 0..200 {
        if tb - ta <= tol {
            break;
        }
        let mut tm = (ta * gb - tb * ga) / (gb - ga);
        // Keep the new point strictly inside; fall back to bisection on degenerate secants.
        if !(tm > ta && tm < tb) {
            tm = 0.5 * (ta + tb);
        }
        let gm = g(tm);
        if gm > 0.0 {
            ta = tm;
            ga = gm;
            if side == 1 {
                gb *= 0.5;
            }
            side = 1;
        } else {
            tb = tm;
            gb = gm;
            if side == -1 {
                ga *= 0.5;
            }
            side = -1;
        }
    }
    tb
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_dip_finds_the_minimum_of_a_cubic_between_positive_ends() {
        // g(θ) = (θ − 0.4)² − 0.05 + 0.2 θ³: positive at both ends, negative near θ = 0.4;
        // a cubic, so its Hermite data reproduce it exactly.
        let g = |t: f64| (t - 0.4) * (t - 0.4) - 0.05 + 0.2 * t * t * t;
        let dg = |t: f64| 2.0 * (t - 0.4) + 0.6 * t * t;
        let theta = hermite_dip(g(0.0), dg(0.0), g(1.0), dg(1.0)).expect("a dip");
        assert!(dg(theta).abs() < 1e-12, "θ = {theta} is the minimum");
        assert!(g(theta) < 0.0);
        // Monotone data, or a shallow dip that stays well above zero: nothing to check.
        assert_eq!(hermite_dip(1.0, 0.5, 2.0, 0.5), None);
        assert_eq!(hermite_dip(1.0, -0.1, 1.0, 0.1), None);
        // Falling steeply at the start and rising steeply at the end: the cubic dips far
        // below a quarter of the end values, so the minimum is reported.
        assert!(hermite_dip(1.0, -4.0, 1.0, 4.0).is_some());
    }

    #[test]
    fn stability_radius_matches_the_known_edges_of_the_region() {
        // Negative real axis: R(−r) = 1 − r + r²/2 − … crosses −1 at r ≈ 3.3066.
        let real = dopri5_stability_radius(std::f64::consts::PI);
        assert!((real - 3.3066).abs() < 1e-3, "{real}");
        // At the edge the amplification is 1; just inside it is below.
        let theta = 1.87; // ≈ 107°, the heavily damped mesh mode
        let r = dopri5_stability_radius(theta);
        let z = |r: f64| Complex::from_polar(r, theta);
        assert!((dopri5_amplification(z(r)) - 1.0).abs() < 1e-9);
        assert!(dopri5_amplification(z(0.99 * r)) < 1.0);
        assert!(r > 3.0 && r < 3.4, "{r}");
        // The step that keeps two modes stable is set by the harder one.
        let modes = [
            Complex::from_polar(1e4, 3.0),
            Complex::from_polar(6e4, theta),
        ];
        let h = stable_step(&modes);
        assert!((h - r / 6e4).abs() < 1e-12 * h);
        assert_eq!(stable_step(&[Complex::new(0.0, 0.0)]), f64::INFINITY);
    }

    #[test]
    fn illinois_finds_the_root_of_a_cubic_to_tolerance() {
        let root = 0.3f64;
        let g = |t: f64| (root - t) * (1.0 + t * t);
        let tb = refine(g, 0.0, g(0.0), 1.0, g(1.0), 1e-13);
        assert!(tb >= root && tb - root < 2e-13, "tb = {tb}");
    }
}
