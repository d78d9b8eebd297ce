//! The state and its sensitivity to the initial state, integrated together over whole mesh
//! periods: the monodromy matrix of the stroboscopic map y(t0) → y(t0 + nT) of the
//! speed-driven pair (T the mesh period, the 12 mechanical states), through every contact
//! switch and stiffness-zone change.
//!
//! **Method.** The trajectory is the core's own: the Dormand–Prince 5(4) integrator of
//! `solver.rs` with its event location, at the fixed tolerances [`FLOW_REL_TOL`],
//! [`FLOW_ABS_TOL`] and [`FLOW_EVENT_TOL`] (much tighter than a simulation's defaults:
//! the sensitivity is a derivative, and the shooting Newton iteration needs it to ~1e-8).
//! On every accepted step the sensitivity Φ (Φ̇ = J Φ, J = ∂f/∂y of the right-hand side in
//! the step's contact mode) is advanced by the fourth-order Magnus method at the two Gauss
//! points of the step, Φ ← exp(h/2 (A₁ + A₂) + √3 h²/12 [A₂, A₁]) Φ (Blanes, Casas, Oteo &
//! Ros, Phys. Rep. 470, 2009, eq. 253), with J evaluated on the step's dense output. Magnus
//! rather than a Runge–Kutta stage scheme because it is exact for a constant J — the pair
//! in contact with constant or rectangular stiffness and fixed backlash, whose multipliers
//! the tests compare with exp(λT) to 1e-8 — and its error depends on how fast J changes
//! (the mesh stiffness over the mesh period), not on the stiff mesh mode's |hλ| ≈ 2.8 at
//! the step caps.
//!
//! **Events.** At a contact switch, where the right-hand side jumps from f⁻ to f⁺ across the
//! switching surface g(y, t) = 0 (g = δ − b_t between the drive flank and separation,
//! δ + b_t between separation and the back flank), the sensitivity jumps by the saltation
//! matrix S = I + (f⁺ − f⁻) ∇gᵀ / ġ, with ġ = ∇g·f⁻ + ∂g/∂t the rate at which the
//! trajectory crosses (the transmission error makes g depend on time; g does not depend on
//! the velocities, so ġ is the same in both modes). A stiffness-zone boundary is a time
//! event when speed-driven (the phase is a function of time only): ∇g = 0 and S = I, so the
//! jump of the stiffness changes Φ only through J on either side.
//!
//! Torque-driven, the zone boundaries are events of the pinion angle and the phase enters
//! J; that mode is declined ([`FlowError::TorqueDriven`]).

use crate::model::{Contact, Model, N_STATE, Segment, State};
use crate::params::{DriveMode, IntegratorChoice, ParamError, Params};
use crate::simulator::Simulator;
use crate::solver::{Integrator, SolverOptions, StepError, zone_bounds};
use nalgebra::SMatrix;
use std::f64::consts::PI;

/// The 12 mechanical states (displacements, then velocities; layout as in `model`).
pub const N_MECH: usize = 12;
/// A 12 × 12 matrix over the mechanical states.
pub type Matrix12 = SMatrix<f64, N_MECH, N_MECH>;

/// Relative tolerance of the trajectory under the sensitivity.
pub const FLOW_REL_TOL: f64 = 1e-11;
/// Absolute tolerance (m) of the trajectory: 1e-10 of the default backlash b0, ~6e-9 of the
/// static tooth deflection at the default torque (1.7 µm).
pub const FLOW_ABS_TOL: f64 = 1e-14;
/// Tolerance (s) on the time of a contact switch: a switch time off by dt moves Φ by about
/// dt |f⁺ − f⁻| / |ġ| per unit, ~1e-10 here.
pub const FLOW_EVENT_TOL: f64 = 1e-15;

/// Why a flow could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FlowError {
    #[error("invalid parameters: {0}")]
    Params(#[from] ParamError),
    #[error(
        "the variational integration covers the speed-driven mode only (drive_mode = speed): torque-driven, the zone boundaries are events of the state"
    )]
    TorqueDriven,
    #[error("pinion_speed = {0} rad/s: the stroboscopic map needs a positive speed")]
    Speed(f64),
    #[error("periods = 0: the map needs at least one mesh period")]
    NoPeriods,
    #[error("initial state component {0} is not finite")]
    NonFinite(usize),
    #[error("integration failed at t = {0} s (step size underflow or non-finite state)")]
    Integration(f64),
    #[error("the integration took more than {0} steps")]
    WorkLimit(u64),
}

/// A contact switch met on the way, with the crossing rate of its switching surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowEvent {
    pub time: f64,
    pub from: Contact,
    pub to: Contact,
    /// ġ (m/s) at the crossing: small values mean a nearly grazing crossing, where the
    /// saltation matrix is large.
    pub crossing_rate: f64,
}

/// Measures of the dynamic transmission error δ and of the distances to the two switching
/// surfaces over the integrated interval, from the step ends and the two Gauss points of
/// every step (so a minimum is located to within the sampling of a step, ~1e-6 of its
/// oscillation at these tolerances).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowMeasures {
    /// Largest and smallest δ (m).
    pub dte_max: f64,
    pub dte_min: f64,
    /// Root mean square of δ over the time (m; two-point Gauss quadrature per step).
    pub dte_rms: f64,
    /// Mean of δ over the time (m).
    pub dte_mean: f64,
    /// min (δ − b_t) (m): negative when the drive flanks separate somewhere; its zero is a
    /// grazing contact loss.
    pub drive_gap_min: f64,
    /// min (δ + b_t) (m): negative when the back flanks touch; its zero is a grazing
    /// back-flank impact.
    pub back_gap_min: f64,
}

/// The state after n mesh periods and its sensitivity to the initial state.
#[derive(Debug, Clone, PartialEq)]
pub struct Flow {
    /// Mechanical state at t0 + nT.
    pub end: [f64; N_MECH],
    /// ∂y(t0 + nT) / ∂y(t0): the monodromy matrix of the n-period stroboscopic map.
    pub monodromy: Matrix12,
    /// The contact switches, in order.
    pub events: Vec<FlowEvent>,
    pub measures: FlowMeasures,
    /// Accepted integrator steps.
    pub steps: u64,
    /// The mesh period T (s).
    pub mesh_period: f64,
}

/// Integrator steps after which [`stroboscopic_flow`] gives up: 2e7, ≈ 600 mesh periods
/// at these tolerances, far beyond any shooting interval.
const MAX_FLOW_STEPS: u64 = 20_000_000;

/// The speed-driven pair of `params`, set up for the variational flow: the model, the
/// integrator options at the flow's tolerances and the operating point.
#[derive(Debug, Clone)]
pub struct FlowSetup {
    model: std::sync::Arc<Model>,
    opts: SolverOptions,
    speed: f64,
    drive_torque: f64,
    load_torque: f64,
}

impl FlowSetup {
    /// Validates `params` and derives the model; the solver settings of `params` are
    /// replaced by the flow's fixed tolerances (Dormand–Prince, automatic step caps).
    pub fn new(params: &Params) -> Result<FlowSetup, FlowError> {
        if params.design.drive_mode == DriveMode::Torque {
            return Err(FlowError::TorqueDriven);
        }
        let speed = params.operating_point.pinion_speed;
        if !(speed > 0.0 && speed.is_finite()) {
            return Err(FlowError::Speed(speed));
        }
        let mut p = params.clone();
        p.solver.rel_tol = FLOW_REL_TOL;
        p.solver.abs_tol = FLOW_ABS_TOL;
        p.solver.event_tol = FLOW_EVENT_TOL;
        p.solver.fixed_step = 0.0;
        p.solver.max_step = 0.0;
        p.solver.integrator = IntegratorChoice::DormandPrince;
        // The simulator resolves the options (tolerance scaling and step caps) exactly as
        // for a simulation: one definition of them.
        let sim = Simulator::new(p)?;
        let inputs = sim.inputs();
        Ok(FlowSetup {
            model: std::sync::Arc::new(sim.model().clone()),
            opts: *sim.solver_options(),
            speed: inputs.speed,
            drive_torque: inputs.drive_torque,
            load_torque: inputs.load_torque,
        })
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Mesh period T (s): 2π / (z_p Ω_p).
    pub fn mesh_period(&self) -> f64 {
        2.0 * PI / (self.model.geom.z_p * self.speed)
    }

    /// The segment at t = 0, mesh phase 0 (where the stroboscopic map samples).
    fn start_segment(&self) -> Segment {
        let (zone_start, zone_end) = zone_bounds(&self.model, 0.0);
        Segment {
            t0: 0.0,
            phase0: 0.0,
            zone_start,
            zone_end,
            mesh_freq: self.model.geom.z_p * self.speed / (2.0 * PI),
            speed: self.speed,
            angle0: 0.0,
            drive_torque: self.drive_torque,
            load_torque: self.load_torque,
        }
    }

    /// Integrates the mechanical state `y0` (at t = 0, mesh phase 0) over `periods` mesh
    /// periods together with its sensitivity (see the module note).
    pub fn flow(&self, y0: &[f64; N_MECH], periods: u32) -> Result<Flow, FlowError> {
        self.integrate(y0, periods, true)
    }

    /// [`FlowSetup::flow`] without the sensitivity (`monodromy` is the identity): the map
    /// alone, at a fraction of the cost (finite differences in a parameter).
    pub fn map_only(&self, y0: &[f64; N_MECH], periods: u32) -> Result<Flow, FlowError> {
        self.integrate(y0, periods, false)
    }

    fn integrate(
        &self,
        y0: &[f64; N_MECH],
        periods: u32,
        sensitivity: bool,
    ) -> Result<Flow, FlowError> {
        if periods == 0 {
            return Err(FlowError::NoPeriods);
        }
        if let Some(i) = y0.iter().position(|v| !v.is_finite()) {
            return Err(FlowError::NonFinite(i));
        }
        let model = &*self.model;
        let seg = self.start_segment();
        let mut y: State = [0.0; N_STATE];
        y[..N_MECH].copy_from_slice(y0);
        let kin = model.kinematics(0.0, &y, &seg);
        let contact = Contact::classify(kin.delta, kin.backlash);
        let mut integ = Integrator::new(model, 0.0, y, contact, seg, 0.1 * self.opts.max_step);
        let mut phi = Matrix12::identity();
        let mut events = Vec::new();
        let mut acc = MeasureAccumulator::new(model, 0.0, &y, &seg);
        let mut wraps = 0u32;
        while wraps < periods {
            if integ.counters.steps >= MAX_FLOW_STEPS {
                return Err(FlowError::WorkLimit(MAX_FLOW_STEPS));
            }
            let (t0, contact0, seg0) = (integ.t, integ.contact, integ.seg);
            integ.step(model, &self.opts).map_err(|e| match e {
                StepError::Underflow(t) | StepError::NonFinite(t) => FlowError::Integration(t),
            })?;
            if integ.t > t0 {
                let dense = integ
                    .dense
                    .as_ref()
                    .expect("a step that moved the time leaves its dense output");
                debug_assert!(dense.t0 == t0 && dense.t_end == integ.t);
                let (t_end, seg_step, mode) = (dense.t_end, dense.seg, dense.contact);
                let at = |t: f64| dense.eval(t);
                if sensitivity {
                    phi = magnus_step(model, &seg_step, mode, t0, t_end, &at) * phi;
                }
                acc.add_step(model, &seg_step, t0, t_end, &at);
            }
            if integ.contact != contact0 {
                let (s, rate) = saltation(
                    model,
                    integ.t,
                    &integ.y,
                    &integ.seg,
                    contact0,
                    integ.contact,
                );
                if sensitivity {
                    phi = s * phi;
                }
                events.push(FlowEvent {
                    time: integ.t,
                    from: contact0,
                    to: integ.contact,
                    crossing_rate: rate,
                });
            }
            // A new mesh period starts where the zone wraps to phase 0 (the period boundary
            // is a zone end of every stiffness model, so the integrator steps onto it).
            if integ.seg != seg0 && integ.seg.phase0 == 0.0 && integ.seg.t0 == integ.t {
                wraps += 1;
            }
        }
        let mut end = [0.0; N_MECH];
        end.copy_from_slice(&integ.y[..N_MECH]);
        Ok(Flow {
            end,
            monodromy: phi,
            events,
            measures: acc.finish(),
            steps: integ.counters.steps,
            mesh_period: self.mesh_period(),
        })
    }
}

/// ∂f/∂y of the right-hand side's 12 mechanical rows over the 12 mechanical states, at
/// (t, y) in contact mode `contact` (the core's analytic Jacobian; the two quadrature states
/// neither feed back into the mechanics nor are part of the map).
fn state_jacobian(model: &Model, t: f64, y: &State, seg: &Segment, contact: Contact) -> Matrix12 {
    model
        .jacobian(t, y, seg, contact)
        .state
        .fixed_view::<N_MECH, N_MECH>(0, 0)
        .into_owned()
}

/// The fourth-order Magnus propagator of Φ̇ = J(t) Φ over [t0, t1], J on the trajectory
/// `at` (the step's dense output).
fn magnus_step(
    model: &Model,
    seg: &Segment,
    contact: Contact,
    t0: f64,
    t1: f64,
    at: &impl Fn(f64) -> State,
) -> Matrix12 {
    let h = t1 - t0;
    let offset = 3f64.sqrt() / 6.0;
    let ta = t0 + (0.5 - offset) * h;
    let tb = t0 + (0.5 + offset) * h;
    let a1 = state_jacobian(model, ta, &at(ta), seg, contact);
    let a2 = state_jacobian(model, tb, &at(tb), seg, contact);
    let omega = (a1 + a2) * (0.5 * h) + (a2 * a1 - a1 * a2) * (3f64.sqrt() / 12.0 * h * h);
    omega.exp()
}

/// The saltation matrix of the contact switch `from` → `to` at (t, y), and the crossing
/// rate ġ of its switching surface.
fn saltation(
    model: &Model,
    t: f64,
    y: &State,
    seg: &Segment,
    from: Contact,
    to: Contact,
) -> (Matrix12, f64) {
    // The back flank's surface δ + b_t = 0 when either side is the back flank, else the
    // drive flank's δ − b_t = 0.
    let back = from == Contact::Back || to == Contact::Back;
    let (grad, rate) = switch_gradient(model, t, y, seg, back);
    let f_minus = model.rhs(t, y, seg, from);
    let f_plus = model.rhs(t, y, seg, to);
    let mut s = Matrix12::identity();
    for r in 0..N_MECH {
        let jump = (f_plus[r] - f_minus[r]) / rate;
        for c in 0..N_MECH {
            s[(r, c)] += jump * grad[c];
        }
    }
    (s, rate)
}

/// ∇g over the 12 mechanical states and ġ at (t, y) for the switch function
/// g = δ − b_t (`back` false) or δ + b_t (`back` true), from the core's analytic switch
/// gradients.
fn switch_gradient(
    model: &Model,
    t: f64,
    y: &State,
    seg: &Segment,
    back: bool,
) -> ([f64; N_MECH], f64) {
    let sw = model.switch_gradients(t, y, seg);
    let sign = if back { 1.0 } else { -1.0 };
    let grad = std::array::from_fn(|j| sw.delta_state[j] + sign * sw.backlash_state[j]);
    (grad, sw.delta_rate + sign * sw.backlash_rate)
}

/// Running measures of δ and the switch distances (see [`FlowMeasures`]).
struct MeasureAccumulator {
    m: FlowMeasures,
    integral: f64,
    integral_sq: f64,
    time: f64,
}

impl MeasureAccumulator {
    fn new(model: &Model, t: f64, y: &State, seg: &Segment) -> MeasureAccumulator {
        let k = model.kinematics(t, y, seg);
        MeasureAccumulator {
            m: FlowMeasures {
                dte_max: k.delta,
                dte_min: k.delta,
                dte_rms: 0.0,
                dte_mean: 0.0,
                drive_gap_min: k.delta - k.backlash,
                back_gap_min: k.delta + k.backlash,
            },
            integral: 0.0,
            integral_sq: 0.0,
            time: 0.0,
        }
    }

    fn sample(&mut self, model: &Model, t: f64, y: &State, seg: &Segment) -> f64 {
        let k = model.kinematics(t, y, seg);
        let m = &mut self.m;
        m.dte_max = m.dte_max.max(k.delta);
        m.dte_min = m.dte_min.min(k.delta);
        m.drive_gap_min = m.drive_gap_min.min(k.delta - k.backlash);
        m.back_gap_min = m.back_gap_min.min(k.delta + k.backlash);
        k.delta
    }

    fn add_step(
        &mut self,
        model: &Model,
        seg: &Segment,
        t0: f64,
        t1: f64,
        at: &impl Fn(f64) -> State,
    ) {
        let h = t1 - t0;
        let offset = 3f64.sqrt() / 6.0;
        for c in [0.5 - offset, 0.5 + offset] {
            let t = t0 + c * h;
            let d = self.sample(model, t, &at(t), seg);
            self.integral += 0.5 * h * d;
            self.integral_sq += 0.5 * h * d * d;
        }
        self.sample(model, t1, &at(t1), seg);
        self.time += h;
    }

    fn finish(mut self) -> FlowMeasures {
        if self.time > 0.0 {
            self.m.dte_mean = self.integral / self.time;
            self.m.dte_rms = (self.integral_sq / self.time).max(0.0).sqrt();
        }
        self.m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::BacklashModel;
    use crate::units::rpm_to_rad_s;

    /// Positions in metres (rotations times their base radius), velocities divided by
    /// ω_ref = 2π f₁: the scaling in which entries of the monodromy are compared.
    fn scaling(model: &Model) -> [f64; N_MECH] {
        let g = &model.geom;
        let f1 = crate::modal::natural_modes_at(model, model.stiffness.mean())[0].frequency_hz;
        let w = 1.0 / (2.0 * PI * f1);
        [
            1.0,
            1.0,
            g.r_bp,
            1.0,
            1.0,
            g.r_bg,
            w,
            w,
            w * g.r_bp,
            w,
            w,
            w * g.r_bg,
        ]
    }

    fn params(model: BacklashModel, rpm: f64) -> Params {
        let mut p = Params::default();
        p.design.backlash_model = model;
        p.operating_point.pinion_speed = rpm_to_rad_s(rpm);
        p
    }

    /// The state at a mesh-period boundary after `periods` periods of a default simulation
    /// (phase 0, so it can start the map at t = 0).
    fn settled(p: &Params, periods: u32) -> [f64; N_MECH] {
        let mut sim = Simulator::new(p.clone()).unwrap();
        sim.set_max_steps_per_call(None);
        sim.advance_to(periods as f64 * sim.mesh_period()).unwrap();
        let mut y = [0.0; N_MECH];
        y.copy_from_slice(&sim.state()[..N_MECH]);
        y
    }

    /// The stroboscopic map by the core's Simulator alone, at tolerances tighter than the
    /// flow's: an independent computation of the same map.
    fn map_by_simulator(p: &Params, y0: &[f64; N_MECH], periods: u32) -> [f64; N_MECH] {
        let mut q = p.clone();
        q.solver.rel_tol = 1e-13;
        q.solver.abs_tol = 1e-16;
        q.solver.event_tol = 1e-15;
        let mut sim = Simulator::new(q).unwrap();
        sim.set_max_steps_per_call(None);
        sim.set_state(y0).unwrap();
        sim.advance_to(periods as f64 * sim.mesh_period()).unwrap();
        let mut y = [0.0; N_MECH];
        y.copy_from_slice(&sim.state()[..N_MECH]);
        y
    }

    /// Central differences of the map, column by column, with steps of `eps` in the scaled
    /// coordinates; returns the relative Frobenius distance to the flow's monodromy (both
    /// scaled) and the flow.
    fn compare_with_finite_differences(
        p: &Params,
        y0: &[f64; N_MECH],
        periods: u32,
    ) -> (f64, Flow) {
        let setup = FlowSetup::new(p).unwrap();
        let flow = setup.flow(y0, periods).unwrap();
        let d = scaling(setup.model());
        let eps = 1e-9; // m in the scaled coordinates: 1e-5 of the backlash
        let mut fd = Matrix12::zeros();
        for c in 0..N_MECH {
            let (mut yp, mut ym) = (*y0, *y0);
            yp[c] += eps / d[c];
            ym[c] -= eps / d[c];
            let (a, b) = (
                map_by_simulator(p, &yp, periods),
                map_by_simulator(p, &ym, periods),
            );
            for r in 0..N_MECH {
                // Scaled: D M D⁻¹.
                fd[(r, c)] = d[r] * (a[r] - b[r]) / (2.0 * eps);
            }
        }
        let scaled = Matrix12::from_fn(|r, c| d[r] * flow.monodromy[(r, c)] / d[c]);
        ((scaled - fd).norm() / fd.norm(), flow)
    }

    #[test]
    fn monodromy_equals_finite_differences_through_contact_losses() {
        // Period-1 orbits with one contact loss per mesh period.
        for (model, rpm) in [
            (BacklashModel::Fixed, 4500.0),
            (BacklashModel::TimeVarying, 6000.0),
        ] {
            let p = params(model, rpm);
            let y0 = settled(&p, 300);
            let (rel, flow) = compare_with_finite_differences(&p, &y0, 1);
            let losses = flow
                .events
                .iter()
                .filter(|e| e.from == Contact::Drive && e.to == Contact::Separated)
                .count();
            assert!(
                losses >= 1,
                "{model:?}: premise, the teeth separate ({:?})",
                flow.events
            );
            assert!(flow.measures.drive_gap_min < 0.0);
            eprintln!("{model:?} {rpm} rpm: relative difference {rel:e}");
            assert!(rel < 1e-6, "{model:?}: relative difference {rel:e}");
        }
    }

    #[test]
    fn monodromy_equals_finite_differences_in_permanent_contact() {
        let p = params(BacklashModel::Fixed, 1500.0);
        let y0 = settled(&p, 100);
        let (rel, flow) = compare_with_finite_differences(&p, &y0, 2);
        assert!(
            flow.events.is_empty(),
            "premise: no contact switch ({:?})",
            flow.events
        );
        assert!(flow.measures.drive_gap_min > 0.0);
        eprintln!("permanent contact: relative difference {rel:e}");
        assert!(rel < 1e-6, "relative difference {rel:e}");
    }

    #[test]
    fn the_end_state_is_the_simulators_and_bad_input_is_refused() {
        let p = params(BacklashModel::Fixed, 4500.0);
        let y0 = settled(&p, 50);
        let flow = FlowSetup::new(&p).unwrap().flow(&y0, 3).unwrap();
        let reference = map_by_simulator(&p, &y0, 3);
        let d = scaling(FlowSetup::new(&p).unwrap().model());
        for i in 0..N_MECH {
            assert!(
                ((flow.end[i] - reference[i]) * d[i]).abs() < 1e-12,
                "{i}: {} vs {}",
                flow.end[i],
                reference[i]
            );
        }
        let setup = FlowSetup::new(&p).unwrap();
        assert_eq!(setup.flow(&y0, 0), Err(FlowError::NoPeriods));
        let mut bad = y0;
        bad[4] = f64::NAN;
        assert_eq!(setup.flow(&bad, 1), Err(FlowError::NonFinite(4)));
        let mut torque = p.clone();
        torque.design.drive_mode = DriveMode::Torque;
        assert_eq!(
            FlowSetup::new(&torque).unwrap_err(),
            FlowError::TorqueDriven
        );
        let mut still = p;
        still.operating_point.pinion_speed = 0.0;
        assert!(matches!(FlowSetup::new(&still), Err(FlowError::Speed(_))));
    }
}
