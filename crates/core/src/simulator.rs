//! The public simulation API: `Simulator::new(params)`, `set_inputs`, `advance_to`,
//! `outputs`. The FMU calls exactly this from `fmi2DoStep`.

use crate::exponential::Exponential;
pub use crate::model::Contact;
use crate::model::{Model, N_CONTROLLED, N_STATE, Segment, State};
pub use crate::outputs::Outputs;
use crate::params::{Compact, InitialState, IntegratorChoice, ParamError, Params};
use crate::solver::{Counters, Integrator, SolverOptions, StepError, SwitchEvent};
use serde::Serialize;
use std::f64::consts::PI;

/// An input value that the model cannot take.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("input `{name}` = {} is invalid: {reason}", Compact(*.value))]
pub struct InputError {
    pub name: &'static str,
    pub value: f64,
    pub reason: &'static str,
}

/// The integration could not proceed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error(
        "cannot advance to t = {}: it is before the current time {}",
        Compact(*.target),
        Compact(*.now)
    )]
    TimeBackwards { now: f64, target: f64 },
    #[error("requested time {} is not finite", Compact(*.0))]
    NonFiniteTime(f64),
    #[error(
        "step size underflow at t = {} (the solution diverges or the tolerances are too tight)",
        Compact(*.0)
    )]
    StepUnderflow(f64),
    #[error("the state became non-finite at t = {}", Compact(*.0))]
    NonFinite(f64),
    /// Reaching `target` would take more integrator steps than the work limit of one call
    /// ([`Simulator::set_max_steps_per_call`]); the simulator is unchanged.
    #[error("{}", work_limit_message(*.target, *.estimate, *.limit, .taken.as_ref()))]
    WorkLimit {
        /// The requested time (s).
        target: f64,
        /// Integrator steps the call would take: a lower bound when `taken` is `None`, else
        /// the prediction from the steps taken.
        estimate: f64,
        /// The limit (integrator steps per call).
        limit: u64,
        /// The integration done before the prediction refused the call (and then undone);
        /// `None` when the lower bound refused it before any step.
        taken: Option<StepsTaken>,
    },
}

/// The part of a call that was integrated, and undone, before the work limit refused it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepsTaken {
    /// Integrator steps taken.
    pub steps: u64,
    /// Their average size (s).
    pub average_step: f64,
    /// The time they reached (s).
    pub reached: f64,
}

fn work_limit_message(
    target: f64,
    estimate: f64,
    limit: u64,
    taken: Option<&StepsTaken>,
) -> String {
    let target = Compact(target);
    match taken {
        None => format!(
            "advancing to t = {target} needs at least {estimate:.3e} integrator steps, more than the limit of {limit} per call; nothing changed"
        ),
        Some(s) => format!(
            "advancing to t = {target} would take about {estimate:.2e} integrator steps at the {:.2e} s average of the {} taken up to t = {}, more than the limit of {limit} per call; nothing changed",
            s.average_step,
            s.steps,
            Compact(s.reached)
        ),
    }
}

/// A serialised state that cannot be restored.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StateError {
    #[error("serialised state is {got} bytes, expected {expected}")]
    Length { got: usize, expected: usize },
    #[error("serialised state has a bad magic number or version {0}")]
    Version(u32),
    #[error("serialised state fails its checksum (corrupted)")]
    Checksum,
    #[error("serialised state was made with other parameters")]
    OtherParameters,
    #[error("serialised state holds invalid values: {0}")]
    Invalid(&'static str),
}

/// The state at the last requested output time (the integrator itself may be ahead of it,
/// inside the step that contains it).
#[derive(Debug, Clone, PartialEq)]
struct Snapshot {
    y: State,
    contact: Contact,
    seg: Segment,
    counters: Counters,
}

/// The pinion speed, drive torque and load torque in force since the last change.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Inputs {
    /// Pinion speed Ω_p (rad/s).
    pub speed: f64,
    pub drive_torque: f64,
    pub load_torque: f64,
}

/// A gear-pair simulation that can be advanced in chunks of any size.
#[derive(Debug, Clone)]
pub struct Simulator {
    model: std::sync::Arc<Model>,
    opts: SolverOptions,
    integ: Integrator,
    t_out: f64,
    at_out: Snapshot,
    inputs: Inputs,
    fingerprint: u64,
    /// The work limit of one `advance_to` (integrator steps; `None`: no limit). A setting,
    /// not state: `reset` and `restore_state` keep it, `serialize_state` does not write it.
    max_steps_per_call: Option<u64>,
    /// Average integrator step of the last limited `advance_to` (s; 0 = unknown): decides
    /// whether a call is integrated in one go or in chunks. A heuristic only: chunking does
    /// not change the trajectory, so it is not serialised, and `restore_state` forgets it.
    step_estimate: f64,
    /// The exponential integrator's propagator cache, when the parameters select it and it
    /// handles the model (`exponential::supports`); None: Dormand–Prince only.
    exponential: Option<Exponential>,
    /// Which integrator takes the next steps (state: under `auto` it follows the input
    /// history, see `set_inputs`).
    use_exponential: bool,
    /// When the inputs last changed (s; −∞ before any change): what `auto` decides by.
    last_input_change: f64,
}

/// Under `integrator = auto`, inputs that change again within this many mesh periods (at
/// the new speed) make the following interval Dormand–Prince's: each change needs new
/// propagators (one per zone and contact mode), which cost about as much as
/// Dormand–Prince's integration of this many periods (`examples/integrators.rs`).
const AUTO_MIN_PERIODS: f64 = 40.0;

/// The work limit of one [`Simulator::advance_to`] unless
/// [`Simulator::set_max_steps_per_call`] sets another: 10⁶ integrator steps, ≈ 0.5–0.8 s in a
/// release build on the project machine (a debug build is ~10 times slower), so that one
/// call cannot block its caller for minutes. Some accepted parameters (e.g. a mass of 1e-9 kg)
/// make the adaptive step collapse to ~1e-12 s without reaching its underflow threshold.
///
/// Two checks enforce it. The a-priori bound (steps of at most [`Simulator::largest_step`]
/// plus a step ending at each of the two contact-zone changes per mesh period; the largest
/// step is ≈ 6.1e-5 s at the defaults, the single-contact zone's cap) refuses a call longer
/// than ≈ 56 s at 1500 rpm at once. A call longer than 100 integrator steps of the last
/// average is integrated in chunks of that many steps, and after each chunk the work for the
/// rest is predicted from the steps actually taken; this prediction is the one that binds:
/// at the defaults the error control and the double-contact zone's smaller cap keep the
/// steps at ≈ 2.9e-5 s on average, so calls up to ≈ 28 s pass. A refused call leaves the
/// simulator where it was (chunking does not change the trajectory, so the results are the
/// same bits either way). The FMU uses this default (docs/fmu.md; test
/// `the_work_limit_is_where_the_documentation_says` in tests/fmu_audit.rs); the CLI's runs
/// and the bifurcation sweep, whose lengths are the user's options, set no limit.
pub const DEFAULT_MAX_STEPS_PER_CALL: u64 = 1_000_000;

/// Integration steps per chunk when a call is integrated in chunks under the work limit.
const STEPS_PER_CHUNK: f64 = 100.0;

/// The step cap of a stiffness zone when `max_step` = 0, from the linearised pair at the
/// zone's largest mesh stiffness k: 0.35 of its shortest natural period, raised up to 0.45
/// of it where the stiffest modes are damped enough that Dormand–Prince stays stable with a
/// 10 % margin. The cap keeps the contact-switch check's cubic close to the switch
/// functions (docs/model.md §8) and the stiff mesh mode damped; for the defaults (mesh
/// damping ratio 0.25, its mode ζ ≈ 0.29) the 0.45 bound holds, for a lightly damped mesh
/// it stays at 0.35. Per zone, because the single-contact zone's softer mesh has a slower
/// stiffest mode: its cap is ≈ 29 % longer than the double-contact zone's. (Against one
/// cap of 0.35 of the period at the mean stiffness, the rule before: −15 % steps at loose
/// tolerances, −7 % in the Fig. 3 sweep.)
fn automatic_zone_max_step(model: &Model, k: f64) -> f64 {
    let f_high = crate::modal::natural_modes_at(model, k)
        .last()
        .map_or(1e4, |m| m.frequency_hz);
    let base = 0.35 / f_high;
    match crate::modal::damped_eigenvalues(model, k) {
        Some(eigenvalues) => {
            let stable = crate::solver::stable_step(&eigenvalues);
            if stable.is_finite() {
                (0.9 * stable).clamp(base, 0.45 / f_high)
            } else {
                base
            }
        }
        None => base,
    }
}

const MAX_SPEED: f64 = 1e5; // rad/s (≈ 955,000 rpm): far beyond any gear, keeps phases sane
const MAX_TORQUE: f64 = 1e7; // N·m

impl Simulator {
    /// Validates the parameters, derives the model and sets up the initial state.
    pub fn new(params: Params) -> Result<Simulator, ParamError> {
        let model = Model::new(&params)?;
        // The nominal-geometry modes, as the step caps below: a scale for the tolerances,
        // not the backlash model's own frequencies (those are `modal::natural_modes`).
        let modes = crate::modal::natural_modes_at(&model, model.stiffness.mean());
        let f_low = modes.first().map_or(1e3, |m| m.frequency_hz);
        let f_high = modes.last().map_or(1e4, |m| m.frequency_hz);
        // Velocities are scaled by the lowest natural angular frequency so that one
        // tolerance in metres means the same for displacements and velocities.
        let w_ref = 2.0 * PI * f_low;
        let g = &model.geom;
        let a = params.solver.abs_tol;
        let mut abs_tol = [
            a,
            a,
            a / g.r_bp,
            a,
            a,
            a / g.r_bg,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ];
        for i in 0..6 {
            abs_tol[6 + i] = abs_tol[i] * w_ref;
        }
        debug_assert_eq!(abs_tol.len(), N_CONTROLLED);
        // One cap per stiffness zone (a given max_step holds in all of them).
        let caps: Vec<f64> = model
            .stiffness
            .zones()
            .into_iter()
            .map(|zone| {
                if params.solver.max_step > 0.0 {
                    params.solver.max_step
                } else {
                    automatic_zone_max_step(&model, model.stiffness.zone_max(zone))
                }
            })
            .collect();
        let max_step = caps.iter().copied().fold(0.0, f64::max);
        let opts = SolverOptions {
            rel_tol: params.solver.rel_tol,
            abs_tol,
            max_step,
            // A model with one zone uses its cap for both slots.
            zone_max_step: std::array::from_fn(|i| caps[i.min(caps.len() - 1)]),
            // |hλ| ≈ 1.3 for the stiffest mode: Dormand–Prince's relative error on it is
            // then ≈ 3e-3 per step (0.1 of the period measured no more accurate, and took
            // one more step per jump).
            jump_step: caps.iter().copied().fold(0.2 / f_high, f64::min),
            fixed_step: params.solver.fixed_step,
            event_tol: params.solver.event_tol,
        };
        let inputs = Inputs {
            speed: params.operating_point.pinion_speed,
            drive_torque: params.operating_point.drive_torque,
            load_torque: model.default_load_torque(),
        };
        let fingerprint = fingerprint(&params);
        let model = std::sync::Arc::new(model);
        let mut seg = segment(&model, 0.0, 0.0, 0.0, &inputs);
        let mut y0 = match params.initial.initial_state {
            InitialState::Equilibrium => model.equilibrium(&seg),
            InitialState::Rest => [0.0; N_STATE],
        };
        if model.torque_driven {
            // The pinion starts at angle θ_p(0) (the static twist when in equilibrium) with
            // the mesh phase at 0, as speed-driven: φ = z_p (θ_p − θ_p(0)) / 2π.
            seg = model.rebase(0.0, &mut y0, &seg, Some(0.0));
        }
        let kin = model.kinematics(0.0, &y0, &seg);
        let contact = Contact::classify(kin.delta, kin.backlash);
        let integ = Integrator::new(&model, 0.0, y0, contact, seg, 0.1 * max_step);
        let exponential = match params.solver.integrator {
            IntegratorChoice::DormandPrince => None,
            IntegratorChoice::Exponential | IntegratorChoice::Auto => {
                crate::exponential::supports(&model, &opts).then(Exponential::default)
            }
        };
        let use_exponential = exponential.is_some();
        let at_out = Snapshot {
            y: y0,
            contact,
            seg,
            counters: integ.counters,
        };
        Ok(Simulator {
            model,
            opts,
            integ,
            t_out: 0.0,
            at_out,
            inputs,
            fingerprint,
            max_steps_per_call: Some(DEFAULT_MAX_STEPS_PER_CALL),
            step_estimate: 0.0,
            exponential,
            use_exponential,
            last_input_change: f64::NEG_INFINITY,
        })
    }

    pub fn params(&self) -> &Params {
        &self.model.params
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    pub fn solver_options(&self) -> &SolverOptions {
        &self.opts
    }

    pub fn inputs(&self) -> Inputs {
        self.inputs
    }

    /// Sets the work limit of one [`Simulator::advance_to`] (integrator steps; `None`: no
    /// limit); [`DEFAULT_MAX_STEPS_PER_CALL`] until set. A call that would take more is
    /// refused with [`SimError::WorkLimit`] and changes nothing. The limit changes no result:
    /// a call under it gives the same bits as one without it.
    pub fn set_max_steps_per_call(&mut self, limit: Option<u64>) {
        self.max_steps_per_call = limit;
    }

    /// The work limit of one [`Simulator::advance_to`] (integrator steps; `None`: no limit).
    pub fn max_steps_per_call(&self) -> Option<u64> {
        self.max_steps_per_call
    }

    /// The integrator's largest step (s): `fixed_step`, or the largest of the zones' step caps
    /// (`max_step`, given or derived from the highest natural frequency); for the
    /// exponential integrator, the most samples one of its steps takes, each at most a cap.
    pub fn largest_step(&self) -> f64 {
        let o = &self.opts;
        if o.fixed_step > 0.0 {
            o.fixed_step
        } else if self.integrator_in_use() == IntegratorChoice::Exponential {
            crate::exponential::MAX_SAMPLES as f64 * o.max_step
        } else {
            o.max_step
        }
    }

    /// A lower bound on the integrator steps over a duration `h` (s): steps of at most
    /// [`Simulator::largest_step`], plus a step ending at each of the two contact-zone
    /// changes per mesh period.
    fn min_integrator_steps(&self, h: f64) -> f64 {
        let zones = 2.0 * h / self.mesh_period(); // 0 at standstill (infinite period)
        let n = h / self.largest_step() + if zones.is_finite() { zones } else { 0.0 };
        if n.is_nan() { f64::INFINITY } else { n }
    }

    /// The integrator that takes the next steps: [`IntegratorChoice::Exponential`] or
    /// [`IntegratorChoice::DormandPrince`] (never `Auto`, which chooses between them).
    pub fn integrator_in_use(&self) -> IntegratorChoice {
        if self.exponential.is_some() && self.use_exponential {
            IntegratorChoice::Exponential
        } else {
            IntegratorChoice::DormandPrince
        }
    }

    /// The time of the last `advance_to` (the output time).
    pub fn time(&self) -> f64 {
        self.t_out
    }

    /// Integration counters up to the integrator's internal time.
    pub fn counters(&self) -> Counters {
        self.integ.counters
    }

    /// The last contact switch the integrator located (may lie just beyond `time()`).
    pub fn last_switch(&self) -> Option<crate::solver::SwitchEvent> {
        self.integ.last_switch
    }

    /// Starts (or stops) recording every contact switch; see `take_switches`.
    pub fn record_switches(&mut self, on: bool) {
        self.integ.switch_log = if on { Some(Vec::new()) } else { None };
    }

    /// The contact switches located since the last call (when recording is on). Switches
    /// just beyond `time()` (inside the integrator's current step) are included.
    pub fn take_switches(&mut self) -> Vec<crate::solver::SwitchEvent> {
        self.integ
            .switch_log
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    /// Replaces the mechanical state (displacements and velocities, layout as in `model`,
    /// the rotations as [`Simulator::state`] gives them) at the current time; the contact
    /// state follows from δ and b_t. The energy bookkeeping restarts at zero.
    pub fn set_state(&mut self, q: &[f64; 12]) -> Result<(), InputError> {
        if let Some(&bad) = q.iter().find(|v| !v.is_finite()) {
            return Err(InputError {
                name: "state",
                value: bad,
                reason: "every state component must be finite",
            });
        }
        let mut y = [0.0; N_STATE];
        y[..12].copy_from_slice(q);
        let mut seg = self.at_out.seg;
        if self.model.torque_driven {
            // Total rotations → rotations about the segment's reference, then a new
            // reference at them (the phase moves with the pinion angle).
            let [angle_p, angle_g, speed_p, speed_g] =
                self.model.shaft_motion(self.t_out, &[0.0; N_STATE], &seg);
            y[2] -= angle_p;
            y[5] -= angle_g;
            y[8] -= speed_p;
            y[11] -= speed_g;
            seg = self.model.rebase(self.t_out, &mut y, &seg, None);
        }
        let kin = self.model.kinematics(self.t_out, &y, &seg);
        let contact = Contact::classify(kin.delta, kin.backlash);
        self.integ.restart(&self.model, self.t_out, y, contact, seg);
        self.at_out.y = y;
        self.at_out.contact = contact;
        self.at_out.seg = seg;
        Ok(())
    }

    /// Mesh period at the current speed (s; ∞ at standstill): the pinion speed input when
    /// speed-driven, the pinion's present speed when torque-driven.
    pub fn mesh_period(&self) -> f64 {
        let speed = if self.model.torque_driven {
            self.outputs().pinion_shaft_speed
        } else {
            self.inputs.speed
        };
        1.0 / (self.model.geom.z_p * speed / (2.0 * PI))
    }

    /// Checks inputs as [`Simulator::set_inputs`] does, without applying them (a Model
    /// Exchange adapter, which integrates nothing itself, validates the host's inputs so).
    pub fn check_inputs(speed: f64, drive_torque: f64, load_torque: f64) -> Result<(), InputError> {
        let check = |name: &'static str, value: f64, ok: bool, reason: &'static str| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(InputError {
                    name,
                    value,
                    reason,
                })
            }
        };
        check(
            "pinion_speed",
            speed,
            (0.0..=MAX_SPEED).contains(&speed),
            "must be finite and in [0, 1e5] rad/s (one direction of rotation)",
        )?;
        check(
            "drive_torque",
            drive_torque,
            drive_torque.abs() <= MAX_TORQUE,
            "must be finite with |T| <= 1e7 N·m",
        )?;
        check(
            "load_torque",
            load_torque,
            load_torque.abs() <= MAX_TORQUE,
            "must be finite with |T| <= 1e7 N·m",
        )
    }

    /// Sets pinion speed Ω_p (rad/s), drive torque on the pinion T_p (N·m) and load torque on
    /// the gear T_g (N·m), in force from the current time. Unchanged values cost nothing;
    /// changed values restart the integrator at the current time (the mesh phase stays
    /// continuous). Invalid values are rejected and change nothing. Torque-driven, the speed
    /// is only the initial one (a parameter): a new value is checked, kept and not used.
    pub fn set_inputs(
        &mut self,
        speed: f64,
        drive_torque: f64,
        load_torque: f64,
    ) -> Result<(), InputError> {
        Self::check_inputs(speed, drive_torque, load_torque)?;
        let new = Inputs {
            speed,
            drive_torque,
            load_torque,
        };
        let torques_changed = (new.drive_torque, new.load_torque)
            != (self.inputs.drive_torque, self.inputs.load_torque);
        if new == self.inputs || (self.model.torque_driven && !torques_changed) {
            self.inputs = new;
            return Ok(());
        }
        self.inputs = new;
        let (y, seg) = self.restart_point(&self.model, &new);
        let counters = self.at_out.counters;
        let contact = self.at_out.contact;
        self.at_out.y = y;
        self.integ.restart(&self.model, self.t_out, y, contact, seg);
        self.integ.counters.contact_losses = counters.contact_losses;
        self.integ.counters.back_flank_impacts = counters.back_flank_impacts;
        self.integ.counters.drive_flank_impacts = counters.drive_flank_impacts;
        self.at_out.seg = seg;
        if self.model.params.solver.integrator == IntegratorChoice::Auto
            && self.exponential.is_some()
        {
            // Inputs that changed within AUTO_MIN_PERIODS mesh periods will likely change
            // again soon (a ramp, a coupled master): Dormand–Prince until they settle.
            let periods = (self.t_out - self.last_input_change) / self.mesh_period();
            self.use_exponential = periods >= AUTO_MIN_PERIODS;
        }
        self.last_input_change = self.t_out;
        Ok(())
    }

    /// The state and segment from which the integration restarts at the current time under
    /// `model` and `inputs`: the mesh phase and the reference rotation continue.
    fn restart_point(&self, model: &Model, inputs: &Inputs) -> (State, Segment) {
        let snap = &self.at_out;
        let mut y = snap.y;
        let seg = if model.torque_driven {
            let mut with_torques = snap.seg;
            with_torques.drive_torque = inputs.drive_torque;
            with_torques.load_torque = inputs.load_torque;
            model.rebase(self.t_out, &mut y, &with_torques, None)
        } else {
            let mut phase = snap.seg.phase(self.t_out);
            phase -= phase.floor();
            let angle0 = snap.seg.angle0 + snap.seg.speed * (self.t_out - snap.seg.t0);
            segment(model, self.t_out, phase, angle0, inputs)
        };
        (y, seg)
    }

    /// Changes the tunable parameters ([`crate::Parameter::tunable`]: the damping ratios,
    /// the transmission error's amplitude, the nominal backlash) from the current time on.
    /// The state, the mesh phase, the inputs, the counters and the work limit carry over;
    /// everything derived from the parameters (damping coefficients, step caps, the
    /// exponential integrator's propagators) is derived anew, as by [`Simulator::new`]. The
    /// contact mode is the state's under the new parameters: a new backlash can open or
    /// close the mesh at once. `params` must equal the parameters in force in every other
    /// parameter ([`ParamError::Fixed`] names the first that differs) and be valid; on error
    /// nothing changes.
    pub fn retune(&mut self, params: Params) -> Result<(), ParamError> {
        if let Some(p) = crate::params::PARAMETERS
            .iter()
            .find(|p| !p.tunable && (p.get)(&params) != (p.get)(self.params()))
        {
            return Err(ParamError::Fixed { field: p.name });
        }
        if &params == self.params() {
            return Ok(());
        }
        let mut fresh = Simulator::new(params)?;
        let (y, seg) = self.restart_point(&fresh.model, &self.inputs);
        let kin = fresh.model.kinematics(self.t_out, &y, &seg);
        let contact = Contact::classify(kin.delta, kin.backlash);
        // As after an input change: the work counters are the integrator's (it may have
        // stepped past the output time), the contact counters those at the output time.
        let counters = self.at_out.counters;
        fresh.integ.counters = self.integ.counters;
        fresh
            .integ
            .restart(&fresh.model, self.t_out, y, contact, seg);
        fresh.integ.counters.contact_losses = counters.contact_losses;
        fresh.integ.counters.back_flank_impacts = counters.back_flank_impacts;
        fresh.integ.counters.drive_flank_impacts = counters.drive_flank_impacts;
        fresh.t_out = self.t_out;
        fresh.at_out = Snapshot {
            y,
            contact,
            seg,
            counters,
        };
        fresh.inputs = self.inputs;
        fresh.max_steps_per_call = self.max_steps_per_call;
        fresh.use_exponential = fresh.exponential.is_some() && self.use_exponential;
        fresh.last_input_change = self.last_input_change;
        *self = fresh;
        Ok(())
    }

    /// Integrates to time `t` (≥ the current time). Any chunking gives the same trajectory.
    ///
    /// A call that would take more integrator steps than the work limit
    /// ([`Simulator::set_max_steps_per_call`], [`DEFAULT_MAX_STEPS_PER_CALL`] unless set) is
    /// refused with [`SimError::WorkLimit`] and leaves the simulator unchanged.
    pub fn advance_to(&mut self, t: f64) -> Result<(), SimError> {
        if !t.is_finite() {
            return Err(SimError::NonFiniteTime(t));
        }
        if t < self.t_out {
            return Err(SimError::TimeBackwards {
                now: self.t_out,
                target: t,
            });
        }
        if t == self.t_out {
            return Ok(());
        }
        match self.max_steps_per_call {
            None => self.integrate_to(t, false),
            Some(limit) => self.integrate_within(t, limit, false),
        }
        .map(|_| ())
    }

    /// Integrates towards `t` like [`Simulator::advance_to`], but stops at the first contact
    /// switch after the current time and before `t`, and returns it; [`Simulator::time`] is
    /// then the switch time (the integrator's step ends there) and the state is the one right
    /// after the switch (the new contact mode). `None`: `t` was reached. Where it stops
    /// changes nothing of the trajectory (the integrator's steps never depend on where
    /// output is asked for), so a run that stops at every switch gives the same bits as one
    /// that does not. This is FMI 3.0's early return at events.
    pub fn advance_to_switch(&mut self, t: f64) -> Result<Option<SwitchEvent>, SimError> {
        if !t.is_finite() {
            return Err(SimError::NonFiniteTime(t));
        }
        if t < self.t_out {
            return Err(SimError::TimeBackwards {
                now: self.t_out,
                target: t,
            });
        }
        // A switch located by the last call inside the integrator's step past the output
        // time: the integrator stands at it.
        if let Some(sw) = self.integ.last_switch
            && sw.time > self.t_out
            && sw.time < t
            && self.integ.t == sw.time
        {
            self.stop_at_integrator();
            return Ok(Some(sw));
        }
        if t == self.t_out {
            return Ok(None);
        }
        match self.max_steps_per_call {
            None => self.integrate_to(t, true),
            Some(limit) => self.integrate_within(t, limit, true),
        }
    }

    /// The analytic Jacobian of the right-hand side and the switch functions' gradients at
    /// the output time and state, in the contact mode in force there: what derivatives of
    /// the outputs with respect to the inputs are built from (the FMU's directional
    /// derivatives).
    pub fn jacobian(&self) -> (crate::jacobian::Jacobian, crate::jacobian::SwitchGradients) {
        let s = &self.at_out;
        (
            self.model.jacobian(self.t_out, &s.y, &s.seg, s.contact),
            self.model.switch_gradients(self.t_out, &s.y, &s.seg),
        )
    }

    /// Makes the integrator's present state the output state.
    fn stop_at_integrator(&mut self) {
        self.at_out = Snapshot {
            y: self.integ.y,
            contact: self.integ.contact,
            seg: self.integ.seg,
            counters: self.integ.counters,
        };
        self.t_out = self.integ.t;
    }

    /// `integrate_to(target)` with at most `limit` integrator steps (see
    /// [`DEFAULT_MAX_STEPS_PER_CALL`]); keeps the average step taken for the next call.
    ///
    /// A call that fits in [`STEPS_PER_CHUNK`] steps of the estimated size is integrated in
    /// one go. A longer one is integrated in chunks of that many estimated steps; after each
    /// chunk the work for the rest is predicted from the measured step size, and when the
    /// limit would be exceeded the simulator is restored to its state before the call
    /// (chunking leaves the trajectory unchanged, so results are the same bits either way).
    /// With `stop_at_switch`, stops at the first contact switch before `target` (see
    /// [`Simulator::advance_to_switch`]).
    fn integrate_within(
        &mut self,
        target: f64,
        limit: u64,
        stop_at_switch: bool,
    ) -> Result<Option<SwitchEvent>, SimError> {
        let max = limit as f64;
        let start = self.t_out;
        let needed = self.min_integrator_steps(target - start);
        if needed > max {
            return Err(SimError::WorkLimit {
                target,
                estimate: needed,
                limit,
                taken: None,
            });
        }
        let steps0 = self.counters().steps;
        let mut est = if self.step_estimate > 0.0 {
            self.step_estimate
        } else {
            self.largest_step()
        };
        let average = |sim: &Simulator, from: f64, steps_from: u64| {
            let n = sim.counters().steps.saturating_sub(steps_from);
            if n > 0 {
                (sim.time() - from) / n as f64
            } else {
                f64::NAN
            }
        };
        if target - start <= STEPS_PER_CHUNK * est {
            let switch = self.integrate_to(target, stop_at_switch)?;
            let avg = average(self, start, steps0);
            self.step_estimate = if avg > 0.0 { avg } else { est };
            return Ok(switch);
        }
        let before = self.clone();
        loop {
            let t = self.time();
            let end = if target - t <= STEPS_PER_CHUNK * est {
                target
            } else {
                t + STEPS_PER_CHUNK * est
            };
            let steps_before = self.counters().steps;
            let switch = match self.integrate_to(end, stop_at_switch) {
                Ok(switch) => switch,
                Err(e) => {
                    *self = before;
                    return Err(e);
                }
            };
            let avg = average(self, t, steps_before);
            if avg > 0.0 {
                est = avg;
            } else {
                // The chunk ended inside one step: the steps are longer than estimated.
                est *= 2.0;
            }
            if end >= target || switch.is_some() {
                self.step_estimate = est;
                return Ok(switch);
            }
            let done = self.counters().steps.saturating_sub(steps0);
            let predicted = done as f64 + (target - end) / est;
            if predicted > max {
                let reached = self.time();
                let average_step = (reached - start) / done.max(1) as f64;
                *self = before;
                return Err(SimError::WorkLimit {
                    target,
                    estimate: predicted,
                    limit,
                    taken: Some(StepsTaken {
                        steps: done,
                        average_step,
                        reached,
                    }),
                });
            }
        }
    }

    /// Integrates to `t` (> the output time) without a work limit; with `stop_at_switch`,
    /// stops after the step that ends at a contact switch before `t` and returns it.
    fn integrate_to(
        &mut self,
        t: f64,
        stop_at_switch: bool,
    ) -> Result<Option<SwitchEvent>, SimError> {
        while self.integ.t < t {
            let last = self.integ.last_switch;
            self.auto_return_to_exponential();
            let stepped = match self.exponential.as_mut() {
                Some(exp) if self.use_exponential => {
                    exp.step(&mut self.integ, &self.model, &self.opts)
                }
                _ => self.integ.step(&self.model, &self.opts),
            };
            if let Err(e) = stepped {
                return Err(match e {
                    StepError::Underflow(at) => SimError::StepUnderflow(at),
                    StepError::NonFinite(at) => SimError::NonFinite(at),
                });
            }
            if stop_at_switch
                && let Some(sw) = self.integ.last_switch
                && self.integ.last_switch != last
                && sw.time > self.t_out
                && sw.time < t
            {
                self.stop_at_integrator();
                return Ok(Some(sw));
            }
        }
        self.at_out = if t == self.integ.t {
            Snapshot {
                y: self.integ.y,
                contact: self.integ.contact,
                seg: self.integ.seg,
                counters: self.integ.counters,
            }
        } else {
            // t lies inside the last step: the dense output gives the state there.
            let d = self
                .integ
                .dense
                .as_ref()
                .expect("a step was taken past t, so its dense output exists");
            let y = match self.exponential.as_mut() {
                Some(exp) if self.use_exponential => exp.eval(&self.model, &self.opts, d, t),
                _ => d.eval(t),
            };
            Snapshot {
                y,
                contact: d.contact,
                seg: d.seg,
                counters: d.counters,
            }
        };
        self.t_out = t;
        Ok(None)
    }

    /// Under `auto`, back from Dormand–Prince to the exponential integrator once the inputs
    /// have been held for `AUTO_MIN_PERIODS` mesh periods, at the first zone start after
    /// that: a step boundary of both integrators, where nothing of Dormand–Prince's step
    /// (its dense output) is needed any more. Called before each step, so the decision
    /// depends on the integration alone, never on where output is asked for.
    fn auto_return_to_exponential(&mut self) {
        if self.use_exponential
            || self.exponential.is_none()
            || self.model.params.solver.integrator != IntegratorChoice::Auto
        {
            return;
        }
        let held = (self.integ.t - self.last_input_change) / self.mesh_period();
        if self.integ.t == self.integ.seg.t0 && held >= AUTO_MIN_PERIODS {
            self.use_exponential = true;
        }
    }

    /// The full state vector at the output time (see `model` for the layout). The
    /// rotations θ_p, θ_g and their rates are vibratory (about the nominal rotation) when
    /// speed-driven and total when torque-driven, as in the outputs.
    pub fn state(&self) -> State {
        let mut y = self.at_out.y;
        if self.model.torque_driven {
            let [angle_p, angle_g, speed_p, speed_g] =
                self.model.shaft_motion(self.t_out, &y, &self.at_out.seg);
            y[2] = angle_p;
            y[5] = angle_g;
            y[8] = speed_p;
            y[11] = speed_g;
        }
        y
    }

    /// Everything the model reports at the output time.
    pub fn outputs(&self) -> Outputs {
        let s = &self.at_out;
        self.model
            .outputs_at(self.t_out, &s.y, &s.seg, s.contact, &s.counters)
    }

    /// Where the outputs are evaluated: the output time, the state, its segment and the
    /// contact mode (what an adapter needs to evaluate the model's partial derivatives
    /// there, e.g. for FMI directional derivatives).
    pub fn evaluation_point(&self) -> (f64, &State, &Segment, Contact) {
        let s = &self.at_out;
        (self.t_out, &s.y, &s.seg, s.contact)
    }

    /// The right-hand side dy/dt at the output time (the state derivatives a Model
    /// Exchange host would see there).
    pub fn derivatives(&self) -> State {
        let s = &self.at_out;
        self.model.rhs(self.t_out, &s.y, &s.seg, s.contact)
    }

    /// Serialises the complete dynamic state (not the parameters): a versioned byte layout
    /// with the parameter fingerprint and a checksum.
    pub fn serialize_state(&self) -> Vec<u8> {
        let mut me = self.clone();
        let mut w = Writer(Vec::new());
        me.visit_state(&mut w);
        let mut bytes = Vec::with_capacity(24 + 8 * w.0.len());
        bytes.extend_from_slice(&STATE_MAGIC.to_le_bytes());
        bytes.extend_from_slice(&STATE_VERSION.to_le_bytes());
        bytes.extend_from_slice(&self.fingerprint.to_le_bytes());
        for v in &w.0 {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        let sum = fnv1a(&bytes);
        bytes.extend_from_slice(&sum.to_le_bytes());
        bytes
    }

    /// Restores a state made by `serialize_state` of a simulator with the same parameters.
    /// On any error the simulator is unchanged.
    pub fn restore_state(&mut self, bytes: &[u8]) -> Result<(), StateError> {
        let expected = self.serialize_state().len();
        if bytes.len() < 24 {
            return Err(StateError::Length {
                got: bytes.len(),
                expected,
            });
        }
        let word = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().unwrap());
        let magic = u32::from_le_bytes(bytes[0..4].try_into().unwrap());
        let version = u32::from_le_bytes(bytes[4..8].try_into().unwrap());
        if magic != STATE_MAGIC || version != STATE_VERSION {
            return Err(StateError::Version(version));
        }
        if bytes.len() != expected {
            return Err(StateError::Length {
                got: bytes.len(),
                expected,
            });
        }
        let n = bytes.len();
        if fnv1a(&bytes[..n - 8]) != word(n - 8) {
            return Err(StateError::Checksum);
        }
        if word(8) != self.fingerprint {
            return Err(StateError::OtherParameters);
        }
        let values: Vec<f64> = (16..n - 8)
            .step_by(8)
            .map(|i| f64::from_le_bytes(bytes[i..i + 8].try_into().unwrap()))
            .collect();
        let mut candidate = self.clone();
        let mut r = Reader {
            values: &values,
            pos: 0,
            bad: None,
        };
        candidate.visit_state(&mut r);
        if let Some(why) = r.bad {
            return Err(StateError::Invalid(why));
        }
        // The step estimate belongs to the trajectory that was replaced.
        candidate.step_estimate = 0.0;
        *self = candidate;
        Ok(())
    }

    /// Lists every piece of dynamic state once, in a fixed order, for both serialisation
    /// directions (so writer and reader cannot drift apart).
    fn visit_state(&mut self, w: &mut impl Words) {
        w.real(&mut self.t_out);
        w.real(&mut self.inputs.speed);
        w.real(&mut self.inputs.drive_torque);
        w.real(&mut self.inputs.load_torque);
        let it = &mut self.integ;
        // A cache, not state: a restored simulator recomputes it (bit-identically).
        it.step_start = None;
        w.real(&mut it.t);
        w.reals(&mut it.y);
        w.reals(&mut it.k1);
        w.real(&mut it.h);
        w.real(&mut it.err_old);
        w.contact(&mut it.contact);
        visit_segment(w, &mut it.seg);
        visit_counters(w, &mut it.counters);
        // Fixed layout: the optional parts are always written (placeholders when absent),
        // preceded by a presence flag, so every valid buffer has the same length.
        let mut has_dense = it.dense.is_some();
        w.flag(&mut has_dense);
        let mut d = it.dense.clone().unwrap_or(crate::solver::Dense {
            t0: 0.0,
            h: 1.0,
            t_end: 0.0,
            rc: [[0.0; N_STATE]; 5],
            contact: Contact::Drive,
            seg: self.at_out.seg,
            counters: Counters::default(),
        });
        w.real(&mut d.t0);
        w.real(&mut d.h);
        w.real(&mut d.t_end);
        for r in d.rc.iter_mut() {
            w.reals(r);
        }
        w.contact(&mut d.contact);
        visit_segment(w, &mut d.seg);
        visit_counters(w, &mut d.counters);
        it.dense = has_dense.then_some(d);
        let mut has_switch = it.last_switch.is_some();
        w.flag(&mut has_switch);
        let mut sw = it.last_switch.unwrap_or(crate::solver::SwitchEvent {
            time: 0.0,
            from: Contact::Drive,
            to: Contact::Drive,
        });
        w.real(&mut sw.time);
        w.contact(&mut sw.from);
        w.contact(&mut sw.to);
        it.last_switch = has_switch.then_some(sw);
        let s = &mut self.at_out;
        w.reals(&mut s.y);
        w.contact(&mut s.contact);
        visit_segment(w, &mut s.seg);
        visit_counters(w, &mut s.counters);
        // Version 2: which integrator is in use (state under `auto`), appended so that the
        // offsets of everything before stay those of version 1. A simulator without the
        // exponential integrator refuses a state that claims it.
        w.flag(&mut self.use_exponential);
        if self.use_exponential && self.exponential.is_none() {
            w.invalid("integrator");
        }
        w.real(&mut self.last_input_change);
    }

    /// Back to t = 0 with the parameters' initial state and default inputs (the work limit
    /// stays as set).
    pub fn reset(&mut self) {
        let mut fresh = Simulator::new(self.model.params.clone())
            .expect("parameters were validated when this simulator was made");
        fresh.max_steps_per_call = self.max_steps_per_call;
        *self = fresh;
    }
}

/// The speed-driven segment from t0 at mesh phase phase0 with the given inputs, continuing
/// the reference angle `angle0`.
impl Model {
    /// Everything the model reports at time t in state y (layout as in `model`, the
    /// rotations about the segment's reference), contact mode `contact` and with the
    /// switch counts of `counters`: [`Simulator::outputs`] at its output time, and a Model
    /// Exchange adapter at the host's state.
    pub fn outputs_at(
        &self,
        t: f64,
        y: &State,
        seg: &Segment,
        contact: Contact,
        counters: &Counters,
    ) -> Outputs {
        let m = self;
        let kin = m.kinematics(t, y, seg);
        let (mesh_force, _) = m.mesh_force(&kin, contact);
        let locked = m.params.design.bearings_locked;
        let bearing = |j: usize, i: usize| {
            if locked {
                0.0
            } else {
                m.bearing_k[j] * y[i] + m.bearing_c[j] * y[6 + i]
            }
        };
        let (fpx, fpy, fgx, fgy) = (bearing(0, 0), bearing(1, 1), bearing(2, 3), bearing(3, 4));
        let ratio = m.geom.z_p / m.geom.z_g;
        let [angle_p, angle_g, total_p, total_g] = m.shaft_motion(t, y, seg);
        let mesh_torques = m.generalized_forces(&kin, mesh_force);
        let (accel_p, accel_g) = m.shaft_accelerations(&mesh_torques, seg);
        // Rotations as `state` gives them: vibratory when speed-driven, total when
        // torque-driven.
        let (theta_p, theta_g, omega_p, omega_g) = if m.torque_driven {
            (angle_p, angle_g, total_p, total_g)
        } else {
            (y[2], y[5], y[8], y[11])
        };
        Outputs {
            time: t,
            mesh_force,
            dte: kin.delta,
            dte_rate: kin.delta_rate,
            x_p: y[0],
            y_p: y[1],
            theta_p,
            x_g: y[3],
            y_g: y[4],
            theta_g,
            vx_p: y[6],
            vy_p: y[7],
            omega_p,
            vx_g: y[9],
            vy_g: y[10],
            omega_g,
            backlash: kin.backlash,
            backlash_rate: kin.backlash_rate,
            pressure_angle: kin.alpha,
            line_of_action_angle: kin.psi(),
            center_distance: kin.center_distance,
            mesh_stiffness: kin.stiffness,
            mesh_phase: kin.phase - kin.phase.floor(),
            contact,
            contact_losses: counters.contact_losses,
            back_flank_impacts: counters.back_flank_impacts,
            pinion_shaft_speed: if m.torque_driven {
                total_p
            } else {
                seg.speed + y[8]
            },
            gear_shaft_speed: if m.torque_driven {
                total_g
            } else {
                seg.speed * ratio + y[11]
            },
            pinion_shaft_angle: angle_p,
            gear_shaft_angle: angle_g,
            pinion_shaft_acceleration: accel_p,
            gear_shaft_acceleration: accel_g,
            pinion_mesh_torque: mesh_torques[2],
            gear_mesh_torque: mesh_torques[5],
            torque_reaction: mesh_force * m.geom.r_bp,
            bearing_force_px: fpx,
            bearing_force_py: fpy,
            bearing_force_gx: fgx,
            bearing_force_gy: fgy,
            bearing_force_p: libm::hypot(fpx, fpy),
            bearing_force_g: libm::hypot(fgx, fgy),
            energy_kinetic: m.kinetic_energy(y, seg),
            energy_elastic: m.elastic_energy(y, &kin, contact),
            work_torques: y[12],
            energy_dissipated: y[13],
        }
    }
}

/// The speed-driven segment from t0 at mesh phase phase0 with the given inputs, continuing
/// the reference angle `angle0`.
fn segment(model: &Model, t0: f64, phase0: f64, angle0: f64, inputs: &Inputs) -> Segment {
    model.segment(
        t0,
        phase0,
        angle0,
        inputs.speed,
        inputs.drive_torque,
        inputs.load_torque,
    )
}

const STATE_MAGIC: u32 = u32::from_le_bytes(*b"SGPs");
/// 2: the integrator in use and the time of the last input change (`auto`); 3: the segment's
/// reference angle and zone start (the torque-driven mode).
const STATE_VERSION: u32 = 3;

/// FNV-1a 64: the checksum of a serialised state and the parameter fingerprint in it (not
/// cryptographic: it guards against truncation and corruption, not against forgery).
///
/// Both are persisted (the state is public bytes, and the FMU stores it in its FMU states,
/// which a master may write to a file and read back in another build), so the hash must be
/// a fixed function of the bytes: std's `DefaultHasher` may change between Rust releases.
/// The `fnv` crate computes FNV-1a (`FnvHasher::write` is the plain loop over the bytes,
/// with the standard offset basis and prime; `write`, not `Hash::hash`, which would add a
/// length prefix), so the states stay bit for bit what they were. The workspace's one
/// hand-written FNV-1a is `fmi_layer::codec`'s, kept there because the layer depends on no
/// crate; the core cannot use it (the layer is above the core: core ← FMU adapter →
/// fmi-layer).
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    use std::hash::Hasher;
    let mut h = fnv::FnvHasher::default();
    h.write(bytes);
    h.finish()
}

fn fingerprint(params: &Params) -> u64 {
    fnv1a(serde_json::to_string(params).unwrap_or_default().as_bytes())
}

trait Words {
    fn real(&mut self, v: &mut f64);
    fn reals(&mut self, v: &mut [f64]) {
        for x in v {
            self.real(x);
        }
    }
    fn count(&mut self, v: &mut u64) {
        let mut x = *v as f64;
        self.real(&mut x);
        if (0.0..9.007e15).contains(&x) && x.fract() == 0.0 {
            *v = x as u64;
        } else {
            self.invalid("counter");
        }
    }
    fn contact(&mut self, c: &mut Contact) {
        let mut x = c.code() as f64;
        self.real(&mut x);
        match Contact::from_code(x as i32) {
            Some(v) if x.fract() == 0.0 => *c = v,
            _ => self.invalid("contact state"),
        }
    }
    fn flag(&mut self, f: &mut bool) {
        let mut x = if *f { 1.0 } else { 0.0 };
        self.real(&mut x);
        if x == 0.0 || x == 1.0 {
            *f = x == 1.0;
        } else {
            self.invalid("flag");
        }
    }
    fn invalid(&mut self, what: &'static str);
}

struct Writer(Vec<f64>);
impl Words for Writer {
    fn real(&mut self, v: &mut f64) {
        self.0.push(*v);
    }
    fn invalid(&mut self, _what: &'static str) {}
}

struct Reader<'a> {
    values: &'a [f64],
    pos: usize,
    bad: Option<&'static str>,
}
impl Words for Reader<'_> {
    fn real(&mut self, v: &mut f64) {
        match self.values.get(self.pos) {
            // Infinity is legal only for a zone end at standstill; NaN never is.
            Some(x) if !x.is_nan() => *v = *x,
            Some(_) => self.invalid("NaN value"),
            None => self.invalid("too few values"),
        }
        self.pos += 1;
    }
    fn invalid(&mut self, what: &'static str) {
        self.bad.get_or_insert(what);
    }
}

fn visit_segment(w: &mut impl Words, s: &mut Segment) {
    w.real(&mut s.t0);
    w.real(&mut s.phase0);
    w.real(&mut s.zone_start);
    w.real(&mut s.zone_end);
    w.real(&mut s.mesh_freq);
    w.real(&mut s.speed);
    w.real(&mut s.angle0);
    w.real(&mut s.drive_torque);
    w.real(&mut s.load_torque);
}

fn visit_counters(w: &mut impl Words, c: &mut Counters) {
    w.count(&mut c.steps);
    w.count(&mut c.rejected);
    w.count(&mut c.rhs_evals);
    w.count(&mut c.contact_losses);
    w.count(&mut c.back_flank_impacts);
    w.count(&mut c.drive_flank_impacts);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::BacklashModel;

    fn simulator(model: BacklashModel) -> Simulator {
        Simulator::new(Params {
            design: crate::params::Design {
                backlash_model: model,
                ..Params::default().design
            },
            ..Params::default()
        })
        .unwrap()
    }

    /// Everything a caller can observe, bit for bit: the serialised dynamic state (time,
    /// inputs, integrator, output snapshot, counters) and the outputs.
    fn observed(sim: &Simulator) -> (Vec<u8>, u64, String) {
        (
            sim.serialize_state(),
            sim.time().to_bits(),
            // `{:?}` prints each f64 in its shortest round-trip form: equal text, equal bits.
            format!("{:?}", sim.outputs()),
        )
    }

    /// Stopping at every contact switch (FMI 3.0's early return) stops exactly at the
    /// switches a plain run locates, in order, and changes no bit of the trajectory; with
    /// `integrator = exponential` as well (fixed backlash, rectangular stiffness: exact;
    /// potential-energy stiffness: the Magnus propagators; time-varying backlash,
    /// rectangular stiffness: the semilinear steps).
    #[test]
    fn advance_to_switch_stops_at_each_switch_and_changes_nothing() {
        use crate::params::StiffnessModel;
        let default = Params::default().design.backlash_model;
        for (integrator, stiffness, backlash) in [
            (
                IntegratorChoice::DormandPrince,
                StiffnessModel::PotentialEnergy,
                default,
            ),
            (
                IntegratorChoice::Exponential,
                StiffnessModel::Rectangular,
                default,
            ),
            (
                IntegratorChoice::Exponential,
                StiffnessModel::PotentialEnergy,
                default,
            ),
            (
                IntegratorChoice::Exponential,
                StiffnessModel::Rectangular,
                BacklashModel::TimeVarying,
            ),
        ] {
            let mut p = Params::default();
            p.design.backlash_model = backlash;
            p.operating_point.pinion_speed = crate::units::rpm_to_rad_s(4000.0);
            p.solver.integrator = integrator;
            p.design.stiffness_model = stiffness;
            let end = 0.02;
            let mut plain = Simulator::new(p.clone()).unwrap();
            plain.record_switches(true);
            for k in 1..=200 {
                plain.advance_to(end * k as f64 / 200.0).unwrap();
            }
            let located: Vec<f64> = plain
                .take_switches()
                .iter()
                .map(|s| s.time)
                .filter(|&t| t < end)
                .collect();
            assert!(
                located.len() > 10,
                "{integrator:?} {stiffness:?}: {} switches",
                located.len()
            );

            let mut stopping = Simulator::new(p).unwrap();
            let mut stops = vec![];
            for k in 1..=200 {
                let target = end * k as f64 / 200.0;
                while let Some(sw) = stopping.advance_to_switch(target).unwrap() {
                    assert_eq!(stopping.time(), sw.time);
                    assert!(sw.time < target);
                    // The state is the one after the switch: the new contact mode.
                    assert_eq!(stopping.outputs().contact, sw.to);
                    stops.push(sw.time);
                }
                assert_eq!(stopping.time(), target);
            }
            assert_eq!(stops, located, "{integrator:?} {stiffness:?}");
            assert_eq!(
                observed(&stopping),
                observed(&plain),
                "{integrator:?} {stiffness:?}"
            );
        }
    }

    #[test]
    fn advance_to_beyond_the_work_limit_fails_and_changes_nothing() {
        let mut sim = simulator(BacklashModel::TimeVarying);
        assert_eq!(sim.max_steps_per_call(), Some(DEFAULT_MAX_STEPS_PER_CALL));
        sim.advance_to(0.01).unwrap();
        let before = observed(&sim);
        let counters = sim.counters();
        let t = sim.time();

        // The default limit (docs/fmu.md): 100 s exceeds the a-priori bound (≈ 56 s) and
        // is refused before a step; 40 s passes the bound, and the steps of the first
        // chunk predict more than 1e6.
        match sim.advance_to(t + 100.0) {
            Err(SimError::WorkLimit {
                estimate,
                limit,
                taken: None,
                ..
            }) => assert!(estimate > 1e6 && limit == DEFAULT_MAX_STEPS_PER_CALL),
            other => panic!("{other:?}"),
        }
        assert_eq!(observed(&sim), before);
        match sim.advance_to(t + 40.0) {
            Err(SimError::WorkLimit {
                estimate,
                taken: Some(taken),
                ..
            }) => {
                assert!(estimate > 1e6, "{estimate}");
                assert!(taken.steps > 0 && taken.reached > t && taken.reached < t + 1.0);
                assert!((2.5e-5..3.3e-5).contains(&taken.average_step), "{taken:?}");
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(observed(&sim), before);
        assert_eq!(sim.counters(), counters);

        // A small limit: 0.05 s needs ≈ 880 steps by the bound, ≈ 1700 as taken.
        sim.set_max_steps_per_call(Some(1000));
        let err = sim.advance_to(t + 0.05).unwrap_err();
        assert!(
            matches!(
                err,
                SimError::WorkLimit {
                    limit: 1000,
                    taken: Some(_),
                    ..
                }
            ),
            "{err:?}"
        );
        let msg = err.to_string();
        assert!(msg.contains("limit of 1000 per call") && msg.contains("nothing changed"));
        assert_eq!(observed(&sim), before);
        let err = sim.advance_to(t + 1.0).unwrap_err();
        assert!(
            matches!(err, SimError::WorkLimit { taken: None, .. }),
            "{err:?}"
        );
        let msg = err.to_string();
        assert!(
            msg.contains("needs at least ") && msg.contains("limit of 1000"),
            "{msg}"
        );
        assert_eq!(observed(&sim), before);

        // The refusals left no trace: going on gives the bits of a run never refused.
        let mut reference = simulator(BacklashModel::TimeVarying);
        reference.advance_to(0.01).unwrap();
        reference.advance_to(t + 0.05).unwrap();
        sim.set_max_steps_per_call(None);
        sim.advance_to(t + 0.05).unwrap();
        assert_eq!(observed(&sim), observed(&reference));
    }

    #[test]
    fn a_run_under_the_work_limit_gives_the_bits_of_one_without() {
        for model in [BacklashModel::Fixed, BacklashModel::TimeVarying] {
            // Without a limit `advance_to` is the integration loop as it always was.
            let mut free = simulator(model);
            free.set_max_steps_per_call(None);
            let mut limited = simulator(model);
            let mut tight = simulator(model);
            tight.set_max_steps_per_call(Some(20_000));
            // One long call (chunked under the limit), short ones (in one go), an input
            // change, and a long call again.
            let mut t = 0.0;
            for (h, speed) in [(0.3, None), (1e-4, None), (2e-3, None), (0.2, Some(120.0))] {
                t += h;
                for sim in [&mut free, &mut limited, &mut tight] {
                    if let Some(speed) = speed {
                        sim.set_inputs(speed, 12.0, 17.0).unwrap();
                    }
                    sim.advance_to(t).unwrap();
                }
                assert_eq!(observed(&limited), observed(&free), "{model:?} t = {t}");
                assert_eq!(observed(&tight), observed(&free), "{model:?} t = {t}");
            }
        }
    }

    #[test]
    fn fnv1a_is_fnv_1a_64() {
        // FNV-1a 64 test vectors: "", "a" and "foobar".
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn the_work_limit_is_a_setting_not_state() {
        let mut sim = simulator(BacklashModel::Fixed);
        sim.set_max_steps_per_call(Some(5000));
        sim.advance_to(0.05).unwrap();
        let bytes = sim.serialize_state();
        let mut other = simulator(BacklashModel::Fixed);
        other.restore_state(&bytes).unwrap();
        assert_eq!(other.max_steps_per_call(), Some(DEFAULT_MAX_STEPS_PER_CALL));
        assert_eq!(other.serialize_state(), bytes);
        sim.reset();
        assert_eq!(sim.max_steps_per_call(), Some(5000));
        assert_eq!(sim.time(), 0.0);
    }
}
