//! Equations of motion of the 6-DOF gear pair: paper eqs. 4–11 with the pressure angle α
//! replaced by the line-of-action angle ψ and the radii R by the base radii r_b, the mesh
//! force entering as the generalised forces −F_m ∂δ/∂q.
//! `docs/model.md` states each equation exactly as written here.
//!
//! State vector (N_STATE = 14, SI units):
//!  0 x_p, 1 y_p, 2 θ_p, 3 x_g, 4 y_g, 5 θ_g      displacements (θ: vibratory rotation about
//!                                                the nominal rotation set by the pinion speed)
//!  6..12                                         their time derivatives
//!  12 W_T = ∫ (T_p θ̇_p − T_g θ̇_g) dt             work of the external torques
//!  13 D   = ∫ (Σ c_b v² + c_m f₁²) dt             energy dissipated by bearing and mesh damping
//! The two quadrature states exist for the energy balance (test and outputs); they are
//! excluded from error control.

use crate::geometry::{Geometry, disc};
use crate::params::{BacklashModel, DriveMode, ParamError, Params};
use crate::stiffness::MeshStiffness;
use num_dual::DualNum;
use serde::Serialize;
use std::f64::consts::PI;

pub const N_STATE: usize = 14;
/// Components under error control (the 12 mechanical states).
pub(crate) const N_CONTROLLED: usize = 12;
pub type State = [f64; N_STATE];

/// Which flank carries the load: the mode of the piecewise-smooth equations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Contact {
    /// δ > b_t: the drive flanks touch (normal operation).
    Drive,
    /// |δ| ≤ b_t: the teeth are apart (inside the backlash).
    Separated,
    /// δ < −b_t: the back flanks touch.
    Back,
}

impl Contact {
    /// 1 drive flank, 0 separated, −1 back flank (FMU output `contact`).
    pub fn code(self) -> i32 {
        match self {
            Contact::Drive => 1,
            Contact::Separated => 0,
            Contact::Back => -1,
        }
    }

    pub(crate) fn from_code(code: i32) -> Option<Contact> {
        match code {
            1 => Some(Contact::Drive),
            0 => Some(Contact::Separated),
            -1 => Some(Contact::Back),
            _ => None,
        }
    }

    /// The contact state that the sign of δ against ±b implies.
    pub fn classify(delta: f64, backlash: f64) -> Contact {
        if delta > backlash {
            Contact::Drive
        } else if delta < -backlash {
            Contact::Back
        } else {
            Contact::Separated
        }
    }
}

/// What is held constant between two restarts of the integrator: the inputs, the stiffness
/// zone and the reference rotation. The pinion turns by angle0 + speed (t − t0) + θ_p and the
/// gear by (angle0 + speed (t − t0)) r_bp / r_bg + θ_g, where θ_p, θ_g are the state's
/// rotations about this reference.
///
/// Speed-driven (the paper's model): the reference is the nominal rotation at the pinion
/// speed input, and the mesh phase is φ(t) = phase0 + mesh_freq (t − t0). Torque-driven: the
/// reference is moved onto the pinion's actual angle and speed at every restart (θ_p = θ̇_p = 0
/// at t0, see `Model::rebase`), and the phase follows the pinion's actual angle,
/// φ = phase0 + mesh_freq (t − t0) + z_p θ_p / 2π.
///
/// The stiffness is evaluated as the smooth continuation of the current zone (so that
/// rounding at a switch can never pick the neighbouring zone's value).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub t0: f64,
    /// Mesh phase at t0, in [0, 1).
    pub phase0: f64,
    /// Start of the current stiffness zone (phase, ≤ phase0).
    pub zone_start: f64,
    /// End of the current stiffness zone (phase, ≤ 1).
    pub zone_end: f64,
    /// Mesh frequency (Hz) of the reference rotation: z_p Ω_p / 2π.
    pub mesh_freq: f64,
    /// Speed of the reference rotation Ω_p (rad/s): the pinion speed input when
    /// speed-driven, the pinion's speed at t0 when torque-driven.
    pub speed: f64,
    /// Angle of the reference rotation at t0 (rad): the pinion's total rotation since the
    /// start, less θ_p.
    pub angle0: f64,
    pub drive_torque: f64,
    pub load_torque: f64,
}

impl Segment {
    /// Mesh phase at time t, unwrapped (may exceed 1 only through rounding at the zone end).
    #[inline]
    pub(crate) fn phase(&self, t: f64) -> f64 {
        self.phase0 + self.mesh_freq * (t - self.t0)
    }

    /// The time at which the current stiffness zone ends (∞ at standstill).
    pub(crate) fn zone_end_time(&self) -> f64 {
        if self.mesh_freq > 0.0 {
            self.t0 + (self.zone_end - self.phase0) / self.mesh_freq
        } else {
            f64::INFINITY
        }
    }
}

/// Kinematics of the mesh at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MeshKinematics {
    pub(crate) delta: f64,
    pub(crate) delta_rate: f64,
    pub(crate) backlash: f64,
    pub(crate) backlash_rate: f64,
    /// Operating pressure angle α(t).
    pub(crate) alpha: f64,
    /// Operating centre distance a(t).
    pub(crate) center_distance: f64,
    pub(crate) stiffness: f64,
    /// The phase the stiffness was evaluated at: φ held inside the current zone.
    pub(crate) stiffness_phase: f64,
    /// Static transmission error e(t).
    pub(crate) ste: f64,
    pub(crate) phase: f64,
    // Pieces reused for the generalised forces.
    pub(crate) sin_psi: f64,
    pub(crate) cos_psi: f64,
    /// ∂a/∂x_g = −∂a/∂x_p and ∂a/∂y_g = −∂a/∂y_p (consistent model only).
    pub(crate) da_dx: f64,
    pub(crate) da_dy: f64,
    pub(crate) sin_alpha: f64,
    /// ∂δ/∂θ_p: r_bp, less de/dθ_p when torque-driven (the phase follows θ_p).
    pub(crate) lever_p: f64,
}

/// Derived model constants: everything the right-hand side needs, computed once.
#[derive(Debug, Clone)]
pub struct Model {
    pub(crate) params: Params,
    pub geom: Geometry,
    pub stiffness: MeshStiffness,
    pub mass_p: f64,
    pub mass_g: f64,
    pub inertia_p: f64,
    pub inertia_g: f64,
    /// Equivalent torsional mass m_e = I_p I_g / (I_p r_bg² + I_g r_bp²).
    pub mass_equivalent: f64,
    /// Bearing stiffness and damping [x_p, y_p, x_g, y_g].
    pub bearing_k: [f64; 4],
    pub bearing_c: [f64; 4],
    /// Mesh damping c_m = 2 ξ_m √(k̄ m_e).
    pub mesh_damping: f64,
    pub(crate) sin_alpha0: f64,
    pub(crate) cos_alpha0: f64,
    /// ℓ0² = a0² − L0² and ℓ0: the line of action between the base-circle tangents at the
    /// nominal centre distance, computed exactly as the hot path computes ℓ at a = a0, so
    /// that α − α0 and b_t − b0 are exactly 0 there.
    los0_squared: f64,
    los0: f64,
    /// Taylor coefficients of α − α0 in powers of ℓ − ℓ0 (see `dalpha_series`).
    dalpha_coef: [f64; DALPHA_TERMS],
    /// 1 / mass or inertia of (x_p, y_p, θ_p, x_g, y_g, θ_g): the right-hand side
    /// multiplies (divisions sit on its critical path).
    pub(crate) inv_mass: [f64; 6],
    /// Torque-driven (`DriveMode::Torque`): the mesh phase follows the pinion angle.
    pub(crate) torque_driven: bool,
    /// z_p / 2π: mesh periods per radian of pinion rotation.
    pub(crate) phase_per_angle: f64,
    /// r_bp / r_bg: gear rotation per pinion rotation of the reference.
    pub(crate) reference_ratio: f64,
}

impl MeshKinematics {
    /// Line-of-action angle ψ used in δ and in the force projection (the hot path keeps only
    /// its sine and cosine).
    pub(crate) fn psi(&self) -> f64 {
        if self.da_dx != 0.0 || self.da_dy != 0.0 {
            // Consistent variant: δ projects y with cos α0 and no x; report α0.
            libm::acos(self.cos_psi)
        } else {
            libm::atan2(self.sin_psi, self.cos_psi)
        }
    }
}

impl Model {
    pub fn new(params: &Params) -> Result<Model, ParamError> {
        params.validate()?;
        let geom = Geometry::new(params)?;
        let stiffness = MeshStiffness::new(params, &geom)?;
        let (disc_mp, disc_ip) = disc(
            params.design.density,
            params.design.face_width,
            geom.r_bore_p,
            geom.r_p,
        );
        let (disc_mg, disc_ig) = disc(
            params.design.density,
            params.design.face_width,
            geom.r_bore_g,
            geom.r_g,
        );
        let or = |v: f64, derived: f64| if v > 0.0 { v } else { derived };
        let mass_p = or(params.design.mass_pinion, disc_mp);
        let mass_g = or(params.design.mass_gear, disc_mg);
        let inertia_p = or(params.design.inertia_pinion, disc_ip);
        let inertia_g = or(params.design.inertia_gear, disc_ig);
        let mass_equivalent =
            inertia_p * inertia_g / (inertia_p * geom.r_bg.powi(2) + inertia_g * geom.r_bp.powi(2));
        let bearing_k = [
            params.design.bearing_stiffness_pinion_x,
            params.design.bearing_stiffness_pinion_y,
            params.design.bearing_stiffness_gear_x,
            params.design.bearing_stiffness_gear_y,
        ];
        let masses = [mass_p, mass_p, mass_g, mass_g];
        let mut bearing_c = [0.0; 4];
        for i in 0..4 {
            bearing_c[i] =
                2.0 * params.design.bearing_damping_ratio * (bearing_k[i] * masses[i]).sqrt();
        }
        let mesh_damping =
            2.0 * params.design.mesh_damping_ratio * (stiffness.mean() * mass_equivalent).sqrt();
        let alpha0 = geom.alpha0;
        let los0_squared = geom.a0 * geom.a0 - geom.l0 * geom.l0;
        let los0 = los0_squared.max(0.0).sqrt();
        let model = Model {
            params: params.clone(),
            stiffness,
            mass_p,
            mass_g,
            inertia_p,
            inertia_g,
            mass_equivalent,
            bearing_k,
            bearing_c,
            mesh_damping,
            sin_alpha0: libm::sin(alpha0),
            cos_alpha0: libm::cos(alpha0),
            los0_squared,
            los0,
            dalpha_coef: dalpha_series(geom.l0, los0),
            inv_mass: [
                1.0 / mass_p,
                1.0 / mass_p,
                1.0 / inertia_p,
                1.0 / mass_g,
                1.0 / mass_g,
                1.0 / inertia_g,
            ],
            torque_driven: params.design.drive_mode == DriveMode::Torque,
            phase_per_angle: geom.z_p / (2.0 * PI),
            reference_ratio: geom.r_bp / geom.r_bg,
            geom,
        };
        if !(model.mesh_damping.is_finite() && model.mass_equivalent > 0.0) {
            return Err(ParamError::Inconsistent(
                "derived mesh damping or equivalent mass is not finite".into(),
            ));
        }
        Ok(model)
    }

    /// Balanced load torque (N·m): T_p r_bg / r_bp.
    /// The segment that starts at time `t0` at mesh phase `phase0` ∈ [0, 1), with the
    /// reference rotation at angle `angle0` turning at `speed` (rad/s), and the torques held:
    /// what [`Model::rhs`] and [`Model::jacobian`] need to be evaluated outside the
    /// `Simulator` (Model Exchange, shooting). The stiffness zone is the one containing
    /// `phase0`.
    pub fn segment(
        &self,
        t0: f64,
        phase0: f64,
        angle0: f64,
        speed: f64,
        drive_torque: f64,
        load_torque: f64,
    ) -> Segment {
        let (zone_start, zone_end) = crate::solver::zone_bounds(self, phase0);
        Segment {
            t0,
            phase0,
            zone_start,
            zone_end,
            angle0,
            mesh_freq: self.geom.z_p * speed / (2.0 * PI),
            speed,
            drive_torque,
            load_torque,
        }
    }

    pub(crate) fn balanced_load_torque(&self, drive_torque: f64) -> f64 {
        drive_torque * self.geom.r_bg / self.geom.r_bp
    }

    /// The load torque the parameters ask for (explicit, or balanced).
    pub fn default_load_torque(&self) -> f64 {
        self.params
            .operating_point
            .load_torque
            .unwrap_or_else(|| self.balanced_load_torque(self.params.operating_point.drive_torque))
    }

    /// (sin, cos) of the static transmission error's angle 2π φ(t).
    #[inline(always)]
    pub(crate) fn ste_sin_cos(&self, t: f64, seg: &Segment) -> (f64, f64) {
        libm::sincos(2.0 * PI * seg.phase(t))
    }

    /// Mesh kinematics δ, δ̇, b_t, ḃ_t, ψ, α, a, k_m, e at time t and state y.
    #[inline(always)]
    pub(crate) fn kinematics(&self, t: f64, y: &State, seg: &Segment) -> MeshKinematics {
        self.kinematics_with_ste(t, y, seg, self.ste_sin_cos(t, seg))
    }

    /// `kinematics` with the transmission error's (sin, cos) 2π φ(t) given: the integrator
    /// has them from one rotation per stage instead of a libm call (see
    /// `solver::SteRotation`).
    // Always inlined: the right-hand side is latency-bound, and inlining into the stages
    // lets the compiler keep the state in registers (measured −9 % per simulated second).
    #[inline(always)]
    pub(crate) fn kinematics_with_ste(
        &self,
        t: f64,
        y: &State,
        seg: &Segment,
        (s2, c2): (f64, f64),
    ) -> MeshKinematics {
        let g = &self.geom;
        // Stiffness: smooth continuation of the current zone (see `Segment`).
        const INSIDE: f64 = 1e-12;
        let (phase, k_phase, (s2, c2), phase_rate, lever_p) = if self.torque_driven {
            // The phase follows the pinion, which may also turn backwards within the zone.
            let phase = self.mesh_phase(t, y, seg);
            let k_phase = phase
                .max(seg.zone_start + INSIDE)
                .min(seg.zone_end - INSIDE);
            let (s2, c2) = libm::sincos(2.0 * PI * phase);
            // ∂δ/∂θ_p = r_bp − de/dθ_p: the transmission error moves with the pinion.
            let e_a = self.params.design.transmission_error_amplitude;
            let lever_p = g.r_bp - e_a * g.z_p * c2;
            (
                phase,
                k_phase,
                (s2, c2),
                self.mesh_phase_rate(y, seg),
                lever_p,
            )
        } else {
            let phase = seg.phase(t);
            // max/min, not clamp: a segment may start within INSIDE of its zone end (inputs
            // changed at a phase a rounding error below a switch), where clamp would panic.
            let k_phase = phase.max(seg.phase0 + INSIDE).min(seg.zone_end - INSIDE);
            (phase, k_phase, (s2, c2), seg.mesh_freq, g.r_bp)
        };
        let stiffness = self.stiffness.at(k_phase);
        let e_a = self.params.design.transmission_error_amplitude;
        let ste = e_a * s2;
        let ste_rate = e_a * 2.0 * PI * phase_rate * c2;

        let (dx, dy) = (y[0] - y[3], y[1] - y[4]); // pinion minus gear
        let (dvx, dvy) = (y[6] - y[9], y[7] - y[10]);
        let torsion = g.r_bp * y[2] - g.r_bg * y[5];
        let torsion_rate = g.r_bp * y[8] - g.r_bg * y[11];

        match self.params.design.backlash_model {
            BacklashModel::Fixed => {
                let (sp, cp) = (self.sin_alpha0, self.cos_alpha0);
                MeshKinematics {
                    delta: dx * sp + dy * cp + torsion - ste,
                    delta_rate: dvx * sp + dvy * cp + torsion_rate - ste_rate,
                    backlash: self.params.design.backlash_nominal,
                    backlash_rate: 0.0,
                    alpha: g.alpha0,
                    center_distance: g.a0,
                    stiffness,
                    stiffness_phase: k_phase,
                    ste,
                    phase,
                    sin_psi: sp,
                    cos_psi: cp,
                    da_dx: 0.0,
                    da_dy: 0.0,
                    sin_alpha: sp,
                    lever_p,
                }
            }
            BacklashModel::TimeVarying | BacklashModel::TimeVaryingConsistent => {
                let c = self.centre_geometry(dx, dy);
                // The rates are gradients (from the positions) dotted with the velocities:
                // the velocities, which each stage waits on, then reach the force through
                // one multiply-add per component instead of a chain of products.
                let backlash_rate = dvx * c.backlash_grad.0 + dvy * c.backlash_grad.1;
                if self.params.design.backlash_model == BacklashModel::TimeVarying {
                    let (sp, cp) = (c.sin_psi, c.cos_psi);
                    MeshKinematics {
                        delta: dx * sp + dy * cp + torsion - ste,
                        delta_rate: (dvx * c.delta_grad.0 + dvy * c.delta_grad.1)
                            + (torsion_rate - ste_rate),
                        backlash: c.backlash,
                        backlash_rate,
                        alpha: c.alpha,
                        center_distance: c.center_distance,
                        stiffness,
                        stiffness_phase: k_phase,
                        ste,
                        phase,
                        sin_psi: sp,
                        cos_psi: cp,
                        da_dx: 0.0,
                        da_dy: 0.0,
                        sin_alpha: c.sin_alpha,
                        lever_p,
                    }
                } else {
                    // Consistent variant: δ projects only y and θ (ψ = α0); the radial
                    // effect enters through b_t(a) alone.
                    let cp = c.cos_psi;
                    MeshKinematics {
                        delta: dy * cp + torsion - ste,
                        delta_rate: dvy * cp + torsion_rate - ste_rate,
                        backlash: c.backlash,
                        backlash_rate,
                        alpha: c.alpha,
                        center_distance: c.center_distance,
                        stiffness,
                        stiffness_phase: k_phase,
                        ste,
                        phase,
                        sin_psi: 0.0,
                        cos_psi: cp,
                        da_dx: c.da.0,
                        da_dy: c.da.1,
                        sin_alpha: c.sin_alpha,
                        lever_p,
                    }
                }
            }
        }
    }

    /// Mesh force F_m = k f(δ, b) + c_m f₁(δ, b) in the given contact mode (paper eqs. 4–5),
    /// and the penetration rate f₁.
    #[inline]
    pub(crate) fn mesh_force(&self, kin: &MeshKinematics, contact: Contact) -> (f64, f64) {
        let sign = match contact {
            Contact::Drive => 1.0,
            Contact::Back => -1.0,
            Contact::Separated => return (0.0, 0.0),
        };
        let f = kin.delta - sign * kin.backlash;
        let f1 = kin.delta_rate - sign * kin.backlash_rate;
        (kin.stiffness * f + self.mesh_damping * f1, f1)
    }

    /// Generalised mesh forces on (x_p, y_p, θ_p, x_g, y_g, θ_g) for mesh force `force`.
    #[inline]
    pub(crate) fn generalized_forces(&self, kin: &MeshKinematics, force: f64) -> [f64; 6] {
        let g = &self.geom;
        let fs = force * kin.sin_psi;
        let fc = force * kin.cos_psi;
        let mut q = [-fs, -fc, -force * kin.lever_p, fs, fc, force * g.r_bg];
        if self.params.design.backlash_model == BacklashModel::TimeVaryingConsistent {
            // −∂E/∂q of E = ½ k (|δ| − b(a))²: |F| ∂b/∂q with ∂b/∂a = sin α always pushes
            // the centres apart, on either flank.
            let radial = force.abs() * kin.sin_alpha;
            q[0] -= radial * kin.da_dx;
            q[1] -= radial * kin.da_dy;
            q[3] += radial * kin.da_dx;
            q[4] += radial * kin.da_dy;
        }
        q
    }

    /// Right-hand side dy/dt in contact mode `contact`.
    #[inline]
    pub fn rhs(&self, t: f64, y: &State, seg: &Segment, contact: Contact) -> State {
        self.rhs_with_kinematics(t, y, seg, contact).0
    }

    /// The right-hand side and the mesh kinematics it was computed from (the integrator
    /// reuses the latter for the contact-switch test at the step end).
    #[inline(always)]
    pub(crate) fn rhs_with_kinematics(
        &self,
        t: f64,
        y: &State,
        seg: &Segment,
        contact: Contact,
    ) -> (State, MeshKinematics) {
        self.rhs_with_ste(t, y, seg, contact, self.ste_sin_cos(t, seg))
    }

    /// `rhs_with_kinematics` with the transmission error's (sin, cos) 2π φ(t) given.
    #[inline(always)]
    pub(crate) fn rhs_with_ste(
        &self,
        t: f64,
        y: &State,
        seg: &Segment,
        contact: Contact,
        ste_sin_cos: (f64, f64),
    ) -> (State, MeshKinematics) {
        let kin = self.kinematics_with_ste(t, y, seg, ste_sin_cos);
        let (force, f1) = self.mesh_force(&kin, contact);
        let q = self.generalized_forces(&kin, force);
        let mut d = [0.0; N_STATE];
        d[..6].copy_from_slice(&y[6..12]);
        let mut bearing_power = 0.0;
        if !self.params.design.bearings_locked {
            for (j, &i) in [0usize, 1, 3, 4].iter().enumerate() {
                let damping = self.bearing_c[j] * y[6 + i];
                // The mesh force, at the end of the longest chain, is added last.
                d[6 + i] = (q[i] - (self.bearing_k[j] * y[i] + damping)) * self.inv_mass[i];
                bearing_power += damping * y[6 + i];
            }
        } else {
            for i in [0usize, 1, 3, 4] {
                d[i] = 0.0;
            }
        }
        d[8] = (q[2] + seg.drive_torque) * self.inv_mass[2];
        d[11] = (q[5] - seg.load_torque) * self.inv_mass[5];
        d[12] = if self.torque_driven {
            // The torques act on the whole rotation, reference included.
            seg.drive_torque * (seg.speed + y[8])
                - seg.load_torque * (seg.speed * self.reference_ratio + y[11])
        } else {
            seg.drive_torque * y[8] - seg.load_torque * y[11]
        };
        d[13] = bearing_power + self.mesh_damping * f1 * f1;
        (d, kin)
    }

    /// Angular accelerations (θ̈_p, θ̈_g) under the generalised mesh forces `q`: the
    /// right-hand side's, for the outputs (without evaluating the rest of it).
    pub(crate) fn shaft_accelerations(&self, q: &[f64; 6], seg: &Segment) -> (f64, f64) {
        (
            (q[2] + seg.drive_torque) * self.inv_mass[2],
            (q[5] - seg.load_torque) * self.inv_mass[5],
        )
    }

    /// Static equilibrium of the loaded pair under the mean stiffness, mesh phase 0: the
    /// mesh force balances the drive torque (F = T_p / r_bp), the bearings carry its
    /// components, the gear's vibratory rotation is zero by convention; the torsional
    /// velocities make δ̇ = 0 against the transmission error.
    pub(crate) fn equilibrium(&self, seg: &Segment) -> State {
        let g = &self.geom;
        let force = seg.drive_torque / g.r_bp;
        let k_mean = self.stiffness.mean();
        let mut y = [0.0; N_STATE];
        // δ that carries `force`: on the drive flank for F > 0, the back flank for F < 0.
        // The geometry (ψ, b_t) depends on the bearing deflections: fixed-point iteration,
        // which contracts fast because the deflections are microns against a0.
        for _ in 0..100 {
            let kin = self.kinematics(seg.t0, &y, seg);
            let q = self.generalized_forces(&kin, force);
            let mut next = y;
            if !self.params.design.bearings_locked {
                for (j, &i) in [0usize, 1, 3, 4].iter().enumerate() {
                    next[i] = q[i] / self.bearing_k[j];
                }
            }
            let delta = if force > 0.0 {
                kin.backlash + force / k_mean
            } else if force < 0.0 {
                -kin.backlash + force / k_mean
            } else {
                0.0
            };
            // δ is affine in θ_p: set θ_p so that δ takes the required value.
            next[2] = 0.0;
            next[5] = 0.0;
            let kin_next = self.kinematics(seg.t0, &next, seg);
            next[2] = (delta - kin_next.delta) / g.r_bp;
            let change = (0..6).map(|i| (next[i] - y[i]).abs()).fold(0.0, f64::max);
            y = next;
            if change < 1e-18 {
                break;
            }
        }
        // Velocities: the mesh follows the transmission error, δ̇ = 0, without moving the
        // rigid-body rotation (its momentum I_p θ̇_p / r_bp + I_g θ̇_g / r_bg stays 0):
        // θ̇_p = ė m_e r_bp / I_p, θ̇_g = −ė m_e r_bg / I_g.
        let ste_rate = self.params.design.transmission_error_amplitude
            * 2.0
            * PI
            * seg.mesh_freq
            * libm::cos(2.0 * PI * seg.phase0);
        y[8] = ste_rate * self.mass_equivalent * g.r_bp / self.inertia_p;
        y[11] = -ste_rate * self.mass_equivalent * g.r_bg / self.inertia_g;
        y
    }

    /// Kinetic energy (J): of the vibratory motion when speed-driven, of the whole motion
    /// (the reference rotation included) when torque-driven.
    pub(crate) fn kinetic_energy(&self, y: &State, seg: &Segment) -> f64 {
        let (wp, wg) = if self.torque_driven {
            (seg.speed + y[8], seg.speed * self.reference_ratio + y[11])
        } else {
            (y[8], y[11])
        };
        0.5 * (self.mass_p * (y[6] * y[6] + y[7] * y[7])
            + self.mass_g * (y[9] * y[9] + y[10] * y[10])
            + self.inertia_p * wp * wp
            + self.inertia_g * wg * wg)
    }

    /// Mesh phase at (t, y), unwrapped relative to the segment (see `Segment`).
    #[inline(always)]
    pub(crate) fn mesh_phase(&self, t: f64, y: &State, seg: &Segment) -> f64 {
        if self.torque_driven {
            seg.phase(t) + self.phase_per_angle * y[2]
        } else {
            seg.phase(t)
        }
    }

    /// dφ/dt at y (mesh periods per second).
    #[inline(always)]
    pub(crate) fn mesh_phase_rate(&self, y: &State, seg: &Segment) -> f64 {
        if self.torque_driven {
            seg.mesh_freq + self.phase_per_angle * y[8]
        } else {
            seg.mesh_freq
        }
    }

    /// Total rotation angles and speeds (θ_p, θ_g, ω_p, ω_g) of pinion and gear at (t, y).
    pub(crate) fn shaft_motion(&self, t: f64, y: &State, seg: &Segment) -> [f64; 4] {
        let reference = seg.angle0 + seg.speed * (t - seg.t0);
        [
            reference + y[2],
            reference * self.reference_ratio + y[5],
            seg.speed + y[8],
            seg.speed * self.reference_ratio + y[11],
        ]
    }

    /// Torque-driven: the segment that starts at (t, y) with the reference rotation moved
    /// onto the pinion's present angle and speed, and `y` rewritten about it (θ_p = θ̇_p = 0;
    /// θ_g, θ̇_g keep r_bp θ_p − r_bg θ_g and its rate, so δ and δ̇ are unchanged up to
    /// rounding). The phase and the stiffness zone follow from the pinion angle. Keeping the
    /// states small this way keeps the error control about the vibration (as when
    /// speed-driven) instead of about a growing total angle.
    /// `phase`, when given, replaces the state's phase (a zone crossing that rounding left
    /// a hair ahead, see `Integrator::enter_zone`).
    pub(crate) fn rebase(
        &self,
        t: f64,
        y: &mut State,
        seg: &Segment,
        phase: Option<f64>,
    ) -> Segment {
        let mut phase = phase.unwrap_or_else(|| self.mesh_phase(t, y, seg));
        let [angle, _, speed, _] = self.shaft_motion(t, y, seg);
        y[5] -= y[2] * self.reference_ratio;
        y[11] -= y[8] * self.reference_ratio;
        y[2] = 0.0;
        y[8] = 0.0;
        phase -= phase.floor();
        if phase >= 1.0 {
            // −tiny + 1 rounds to 1.
            phase = 0.0;
        }
        let (zone_start, zone_end) = crate::solver::zone_bounds(self, phase);
        Segment {
            t0: t,
            phase0: phase,
            zone_start,
            zone_end,
            mesh_freq: speed * self.phase_per_angle,
            speed,
            angle0: angle,
            drive_torque: seg.drive_torque,
            load_torque: seg.load_torque,
        }
    }

    /// Elastic energy of bearings and mesh (J): ½ Σ k x² + ½ k_m f².
    pub(crate) fn elastic_energy(&self, y: &State, kin: &MeshKinematics, contact: Contact) -> f64 {
        let bearings = if self.params.design.bearings_locked {
            0.0
        } else {
            0.5 * (self.bearing_k[0] * y[0] * y[0]
                + self.bearing_k[1] * y[1] * y[1]
                + self.bearing_k[2] * y[3] * y[3]
                + self.bearing_k[3] * y[4] * y[4])
        };
        let f = match contact {
            Contact::Drive => kin.delta - kin.backlash,
            Contact::Back => kin.delta + kin.backlash,
            Contact::Separated => 0.0,
        };
        bearings + 0.5 * kin.stiffness * f * f
    }

    /// Event function whose sign change ends the contact mode `contact`, and the mode
    /// entered. In separation there are two: towards the drive and the back flank.
    #[inline]
    pub(crate) fn switch_functions(kin: &MeshKinematics) -> (f64, f64) {
        (kin.delta - kin.backlash, kin.delta + kin.backlash)
    }
}

/// Terms kept of the series of α − α0 in ℓ − ℓ0.
const DALPHA_TERMS: usize = 6;
/// |ℓ − ℓ0| / a0 up to which the series is used (its radius of convergence is a0, so the
/// first omitted term is then below 1e-18 of the sum). Beyond, libm's atan (a change of the
/// centre distance by tens of microns or more: not reached with physical parameters).
const DALPHA_SERIES_LIMIT: f64 = 1e-3;

/// Taylor coefficients c₁…c_N of α(ℓ) − α0 = Σ c_k (ℓ − ℓ0)^k for α = atan(ℓ / L0):
/// α′(ℓ) = L0 / (L0² + ℓ²) = L0 / (A + 2ℓ0 d + d²) with d = ℓ − ℓ0, A = L0² + ℓ0²; the series
/// 1/(A + 2ℓ0 d + d²) = Σ r_n dⁿ follows from r_n = −(2ℓ0 r_{n−1} + r_{n−2}) / A, and
/// c_k = L0 r_{k−1} / k. Hand-written: the pressure angle only ever moves by micro-radians,
/// and a short polynomial is much cheaper on the critical path than acos or atan.
fn dalpha_series(l0: f64, los0: f64) -> [f64; DALPHA_TERMS] {
    let big_a = l0 * l0 + los0 * los0;
    let mut r = [0.0; DALPHA_TERMS];
    r[0] = 1.0 / big_a;
    for n in 1..DALPHA_TERMS {
        let r2 = if n >= 2 { r[n - 2] } else { 0.0 };
        r[n] = -(2.0 * los0 * r[n - 1] + r2) / big_a;
    }
    let mut c = [0.0; DALPHA_TERMS];
    for k in 1..=DALPHA_TERMS {
        c[k - 1] = l0 * r[k - 1] / k as f64;
    }
    c
}

/// The part of the time-varying backlash geometry that depends on the relative displacement
/// (dx, dy) of the pinion's centre from the gear's alone: the centre distance, the pressure
/// angle, the backlash and the line of action, with the gradients the rates are made of.
/// Generic over the number type: the right-hand side evaluates it with `f64`, the analytic
/// Jacobian (`jacobian.rs`) with dual numbers, so both differentiate the very same lines.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CentreGeometry<T> {
    /// a(t).
    pub(crate) center_distance: T,
    /// sin α = ℓ / a.
    pub(crate) sin_alpha: T,
    /// α(t).
    pub(crate) alpha: T,
    /// b_t (clamped at 0) and ∂b_t/∂(dx, dy) (0 where clamped).
    pub(crate) backlash: T,
    pub(crate) backlash_grad: (T, T),
    /// sin ψ, cos ψ of the line of action in δ (the consistent variant: 0, cos α0).
    pub(crate) sin_psi: T,
    pub(crate) cos_psi: T,
    /// ∂(dx sin ψ + dy cos ψ)/∂(dx, dy): δ's gradient in the centres' displacement.
    pub(crate) delta_grad: (T, T),
    /// ∂a/∂(x_g, y_g) = −∂a/∂(x_p, y_p) (consistent variant; 0 otherwise).
    pub(crate) da: (T, T),
}

impl Model {
    /// The centre geometry at relative displacement (dx, dy) (time-varying backlash models).
    // Operands of + and × are ordered so that the constants come last (f64 + T, not T + f64,
    // exists only for T = f64); IEEE addition and multiplication commute, so the numbers are
    // those of the formulas as written in docs/model.md.
    #[inline(always)]
    pub(crate) fn centre_geometry<T>(&self, dx: T, dy: T) -> CentreGeometry<T>
    where
        T: DualNum<Primitive = f64> + Copy,
    {
        let g = &self.geom;
        // Centre line from pinion to gear: X along x, Y along y.
        let big_x = T::from(g.a0) - dx;
        let big_y = -dy;
        // Everything below follows from a² and the length of the line of action between
        // the base-circle tangents, ℓ = √(a² − L0²) = a sin α, so that the chain from the
        // state to the force has one square root and no inverse trigonometric call (the
        // right-hand side is latency-bound: each stage of a step waits for the previous
        // one; libm's acos alone was a quarter of the run time).
        let a2 = big_x * big_x + big_y * big_y;
        let inv_a2 = T::from(1.0) / a2;
        // a² − a0² without cancellation; ℓ² = (a0² − L0²) + (a² − a0²). ℓ = 0 (clamped) if
        // a < L0 would put the base circles through each other.
        let da2 = dx * (dx - 2.0 * g.a0) + dy * dy;
        let los2 = da2 + self.los0_squared;
        let los = if los2 > 0.0 {
            los2.sqrt()
        } else {
            T::from(0.0)
        };
        let a = a2.sqrt();
        let sin_alpha = los / a;
        // α = atan(ℓ / L0); α − α0 from its series in ℓ − ℓ0 (see `dalpha_series`).
        let dlos = los - self.los0;
        let dalpha = self.pressure_angle_change(dlos);
        let alpha = dalpha + g.alpha0;
        // b_t − b0 = L0 (inv α − inv α0) = (ℓ − ℓ0) − L0 (α − α0), as L0 tan α = ℓ.
        let tv_backlash = (dlos - dalpha * g.l0) + self.params.design.backlash_nominal;
        // ∂b_t/∂(dx, dy) = −ℓ (X, Y)/a² (ḃ_t = sin α ȧ = L0 tan²α α̇). b_t cannot be
        // negative: clamp (and freeze its rate) if a huge approach of the centres would
        // close the backlash entirely.
        let zero = T::from(0.0);
        let (backlash, backlash_grad) = if tv_backlash > 0.0 {
            let los_inv_a2 = los * inv_a2;
            (tv_backlash, (-los_inv_a2 * big_x, -los_inv_a2 * big_y))
        } else {
            (zero, (zero, zero))
        };
        if self.params.design.backlash_model == BacklashModel::TimeVarying {
            // ψ = α − β without trigonometric calls: with cos α = L0/a, sin α = ℓ/a,
            // cos β = X/a, sin β = Y/a.
            let sp = (los * big_x - big_y * g.l0) * inv_a2;
            let cp = (big_x * g.l0 + los * big_y) * inv_a2;
            // ψ_x, ψ_y = ∂ψ/∂(dx, dy) from α̇ = L0 (X Ẋ + Y Ẏ)/(a² ℓ), β̇ = (X Ẏ − Y Ẋ)/a²
            // (Ẋ = −dẋ, Ẏ = −dẏ); then δ_x = sin ψ + ψ_x u, δ_y = cos ψ + ψ_y u with
            // u = dx cos ψ − dy sin ψ.
            let l0_over_los = if los > 0.0 { T::from(g.l0) / los } else { zero };
            let psi_x = -(l0_over_los * big_x + big_y) * inv_a2;
            let psi_y = (big_x - l0_over_los * big_y) * inv_a2;
            let lever = dx * cp - dy * sp;
            CentreGeometry {
                center_distance: a,
                sin_alpha,
                alpha,
                backlash,
                backlash_grad,
                sin_psi: sp,
                cos_psi: cp,
                delta_grad: (sp + psi_x * lever, cp + psi_y * lever),
                da: (zero, zero),
            }
        } else {
            let cp = T::from(self.cos_alpha0);
            CentreGeometry {
                center_distance: a,
                sin_alpha,
                alpha,
                backlash,
                backlash_grad,
                sin_psi: zero,
                cos_psi: cp,
                delta_grad: (zero, cp),
                da: (big_x / a, big_y / a),
            }
        }
    }

    /// α − α0 for a change dlos = ℓ − ℓ0 of the line of action (exactly 0 for dlos = 0).
    #[inline(always)]
    fn pressure_angle_change<T>(&self, dlos: T) -> T
    where
        T: DualNum<Primitive = f64> + Copy,
    {
        let g = &self.geom;
        if dlos.re().abs() < DALPHA_SERIES_LIMIT * g.a0 {
            // Estrin's scheme: three multiply-add levels instead of six (latency).
            let c = &self.dalpha_coef;
            let d2 = dlos * dlos;
            let p01 = dlos * c[1] + c[0];
            let p23 = dlos * c[3] + c[2];
            let p45 = dlos * c[5] + c[4];
            dlos * (p01 + d2 * (p23 + d2 * p45))
        } else {
            // tan(α − α0) = L0 d / (L0² + ℓ ℓ0), free of cancellation.
            (dlos * g.l0 / ((dlos + self.los0) * self.los0 + g.l0 * g.l0)).atan()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pressure_angle_series_matches_libm_on_both_sides_of_its_limit() {
        let model = Model::new(&Params::default()).unwrap();
        let g = &model.geom;
        for &d in &[
            1e-12,
            -3e-7,
            2.5e-5,
            -8e-5,
            0.99e-3 * g.a0,
            1.01e-3 * g.a0,
            -2e-3,
        ] {
            let los = model.los0 + d;
            // tan(α − α0) = L0 d / (L0² + ℓ ℓ0): no cancellation for small d.
            let exact = (g.l0 * d / (g.l0 * g.l0 + los * model.los0)).atan();
            let ours = model.pressure_angle_change(d);
            assert!(
                (ours - exact).abs() <= 1e-15 * exact.abs().max(1e-12),
                "d = {d}: {ours} vs {exact}"
            );
        }
        assert_eq!(model.pressure_angle_change(0.0), 0.0);
    }

    #[test]
    fn time_varying_pressure_angle_and_backlash_follow_the_centre_distance() {
        // Pull the gear 20 µm away along x: a = a0 + 20 µm exactly, so cos α = L0 / a and
        // b_t − b0 = L0 (inv α − inv α0) can be checked against libm's acos and tan.
        let mut params = Params::default();
        params.design.backlash_model = BacklashModel::TimeVarying;
        let model = Model::new(&params).unwrap();
        let seg = Segment {
            t0: 0.0,
            phase0: 0.0,
            zone_end: 0.5,
            zone_start: 0.0,
            angle0: 0.0,
            mesh_freq: 0.0,
            speed: 0.0,
            drive_torque: 0.0,
            load_torque: 0.0,
        };
        let g = &model.geom;
        let nominal = model.kinematics(0.0, &[0.0; N_STATE], &seg);
        assert_eq!(
            nominal.backlash, params.design.backlash_nominal,
            "b_t = b0 exactly at a = a0"
        );
        assert_eq!(nominal.alpha, g.alpha0);
        let mut y = [0.0; N_STATE];
        y[3] = 20e-6;
        let kin = model.kinematics(0.0, &y, &seg);
        let a = g.a0 + 20e-6;
        let alpha = (g.l0 / a).acos();
        let inv = |x: f64| x.tan() - x;
        let alpha0 = (g.l0 / g.a0).acos();
        let backlash = params.design.backlash_nominal + g.l0 * (inv(alpha) - inv(alpha0));
        assert!(
            (kin.alpha - alpha).abs() < 1e-13,
            "{} vs {alpha}",
            kin.alpha
        );
        assert!(
            (kin.backlash - backlash).abs() < 1e-15,
            "{} vs {backlash}",
            kin.backlash
        );
        assert!(
            kin.backlash > params.design.backlash_nominal,
            "pulling the centres apart opens the gap"
        );
        // The line of action turns with the centre line: ψ = α − β, here β = 0.
        assert!((kin.psi() - alpha).abs() < 1e-13);
    }
}
