//! The analytic Jacobian of the right-hand side: ∂f/∂y of [`Model::rhs`] in one contact mode,
//! and its derivatives with respect to the mesh phase, the mesh frequency and the two
//! torques. Model Exchange's directional derivatives, the variational equations of the
//! shooting method and the saltation matrices at contact switches are built on it.
//!
//! Forward mode by hand: every quantity on the way from the state to the right-hand side
//! carries its gradient over the 16 directions (the 14 states, the phase φ and its rate φ̇),
//! following `Model::kinematics_with_ste`, `mesh_force` and `generalized_forces` line by line
//! (`docs/model.md` §6 states the equations). The only part that is not a few products is the
//! centre geometry of the time-varying backlash models (pressure angle, backlash and line of
//! action as functions of the centres' displacement); its gradients and their derivatives are
//! taken exactly with dual numbers through the very function the right-hand side uses
//! (`Model::centre_geometry`), so the two can never disagree. Tests compare every entry with
//! central finite differences of `Model::rhs`.

use crate::model::{CentreGeometry, Contact, Model, N_STATE, Segment, State};
use crate::params::BacklashModel;
use nalgebra::{SMatrix, SVector, U1, U2};
use num_dual::DualSVec64;
use std::f64::consts::PI;

/// Directions of differentiation: the states 0…13, then the mesh phase and its rate.
const PHASE: usize = N_STATE;
const RATE: usize = N_STATE + 1;
const DIRECTIONS: usize = N_STATE + 2;
type Grad = SVector<f64, DIRECTIONS>;

/// The derivatives of [`Model::rhs`]`(t, y, seg, contact)` (see [`Model::jacobian`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Jacobian {
    /// ∂f_i/∂y_j. Torque-driven, column 2 (θ_p) includes the dependence through the mesh
    /// phase, which follows the pinion (φ = φ_seg(t) + z_p θ_p / 2π).
    pub state: SMatrix<f64, N_STATE, N_STATE>,
    /// ∂f/∂φ at fixed y: through the stiffness slope dk_m/dφ, the transmission error and
    /// (torque-driven) the lever r_bp − e_a z_p cos 2πφ.
    pub phase: SVector<f64, N_STATE>,
    /// ∂f/∂φ̇ (per mesh period per second) at fixed y and φ: through the transmission
    /// error's rate ė = 2π e_a φ̇ cos 2πφ.
    pub mesh_rate: SVector<f64, N_STATE>,
    /// ∂f/∂T_p (drive torque) and ∂f/∂T_g (load torque).
    pub drive_torque: SVector<f64, N_STATE>,
    pub load_torque: SVector<f64, N_STATE>,
}

/// The contact switch functions δ − b_t (drive flank) and δ + b_t (back flank) at one
/// instant, with their gradients (see [`Model::switch_gradients`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SwitchGradients {
    /// Dynamic transmission error δ and its rate δ̇.
    pub delta: f64,
    pub delta_rate: f64,
    /// Backlash b_t and its rate ḃ_t.
    pub backlash: f64,
    pub backlash_rate: f64,
    /// ∂δ/∂y (torque-driven, column 2 includes the phase's dependence on θ_p).
    pub delta_state: SVector<f64, N_STATE>,
    /// ∂b_t/∂y.
    pub backlash_state: SVector<f64, N_STATE>,
    /// ∂δ/∂φ at fixed y (−de/dφ; b_t does not depend on φ).
    pub delta_phase: f64,
}

/// A quantity and its gradient.
#[derive(Clone, Copy)]
struct Diff {
    value: f64,
    grad: Grad,
}

impl Diff {
    fn constant(value: f64) -> Diff {
        Diff {
            value,
            grad: Grad::zeros(),
        }
    }

    fn variable(value: f64, direction: usize) -> Diff {
        let mut grad = Grad::zeros();
        grad[direction] = 1.0;
        Diff { value, grad }
    }

    fn times(self, other: Diff) -> Diff {
        Diff {
            value: self.value * other.value,
            grad: self.grad * other.value + other.grad * self.value,
        }
    }

    fn scaled(self, c: f64) -> Diff {
        Diff {
            value: self.value * c,
            grad: self.grad * c,
        }
    }

    fn plus(self, other: Diff) -> Diff {
        Diff {
            value: self.value + other.value,
            grad: self.grad + other.grad,
        }
    }

    fn minus(self, other: Diff) -> Diff {
        Diff {
            value: self.value - other.value,
            grad: self.grad - other.grad,
        }
    }
}

/// A field of the centre geometry as a function of (dx, dy) = (x_p − x_g, y_p − y_g),
/// lifted to the state directions.
fn lift(d: &DualSVec64<2>) -> Diff {
    let e = d.eps.unwrap_generic(U2, U1);
    let mut grad = Grad::zeros();
    grad[0] = e[0];
    grad[3] = -e[0];
    grad[1] = e[1];
    grad[4] = -e[1];
    Diff { value: d.re, grad }
}

/// The centre geometry and its gradients.
struct Geometry {
    sin_psi: Diff,
    cos_psi: Diff,
    delta_grad: (Diff, Diff),
    backlash: Diff,
    backlash_grad: (Diff, Diff),
    sin_alpha: Diff,
    da: (Diff, Diff),
}

impl Geometry {
    fn of(model: &Model, dx: f64, dy: f64) -> Geometry {
        match model.params.design.backlash_model {
            BacklashModel::Fixed => {
                let sp = Diff::constant(model.sin_alpha0);
                let cp = Diff::constant(model.cos_alpha0);
                let zero = Diff::constant(0.0);
                Geometry {
                    sin_psi: sp,
                    cos_psi: cp,
                    delta_grad: (sp, cp),
                    backlash: Diff::constant(model.params.design.backlash_nominal),
                    backlash_grad: (zero, zero),
                    sin_alpha: sp,
                    da: (zero, zero),
                }
            }
            BacklashModel::TimeVarying | BacklashModel::TimeVaryingConsistent => {
                let c: CentreGeometry<DualSVec64<2>> = model.centre_geometry(
                    DualSVec64::from_re(dx).derivative(0),
                    DualSVec64::from_re(dy).derivative(1),
                );
                Geometry {
                    sin_psi: lift(&c.sin_psi),
                    cos_psi: lift(&c.cos_psi),
                    delta_grad: (lift(&c.delta_grad.0), lift(&c.delta_grad.1)),
                    backlash: lift(&c.backlash),
                    backlash_grad: (lift(&c.backlash_grad.0), lift(&c.backlash_grad.1)),
                    sin_alpha: lift(&c.sin_alpha),
                    da: (lift(&c.da.0), lift(&c.da.1)),
                }
            }
        }
    }
}

/// δ, δ̇, b_t, ḃ_t with gradients, and the pieces the forces are made of.
struct Mesh {
    delta: Diff,
    delta_rate: Diff,
    backlash: Diff,
    backlash_rate: Diff,
    stiffness: Diff,
    lever_p: Diff,
    geometry: Geometry,
}

impl Model {
    fn mesh_with_gradients(&self, t: f64, y: &State, seg: &Segment) -> Mesh {
        let g = &self.geom;
        let kin = self.kinematics(t, y, seg);
        // The phase and its rate as functions of the directions: explicit, and through θ_p
        // and θ̇_p when torque-driven.
        let mut phase = Diff::variable(kin.phase, PHASE);
        let mut rate = Diff::variable(self.mesh_phase_rate(y, seg), RATE);
        if self.torque_driven {
            phase.grad[2] = self.phase_per_angle;
            rate.grad[8] = self.phase_per_angle;
        }
        let (s2, c2) = libm::sincos(2.0 * PI * kin.phase);
        let e_a = self.params.design.transmission_error_amplitude;
        // e = e_a sin 2πφ, ė = 2π e_a φ̇ cos 2πφ.
        let ste = Diff {
            value: kin.ste,
            grad: phase.grad * (e_a * 2.0 * PI * c2),
        };
        let ste_rate = Diff {
            value: e_a * 2.0 * PI * rate.value * c2,
            grad: rate.grad * (e_a * 2.0 * PI * c2)
                - phase.grad * (e_a * 4.0 * PI * PI * rate.value * s2),
        };
        let lever_p = if self.torque_driven {
            Diff {
                value: kin.lever_p,
                grad: phase.grad * (e_a * g.z_p * 2.0 * PI * s2),
            }
        } else {
            Diff::constant(kin.lever_p)
        };
        let stiffness = Diff {
            value: kin.stiffness,
            grad: phase.grad * self.stiffness.slope(kin.stiffness_phase),
        };

        let (dx, dy) = (y[0] - y[3], y[1] - y[4]);
        let (dvx, dvy) = (y[6] - y[9], y[7] - y[10]);
        let velocity_x = Diff::variable(y[6], 6).minus(Diff::variable(y[9], 9));
        let velocity_y = Diff::variable(y[7], 7).minus(Diff::variable(y[10], 10));
        debug_assert!(velocity_x.value == dvx && velocity_y.value == dvy);
        let torsion = Diff::variable(y[2], 2)
            .scaled(g.r_bp)
            .minus(Diff::variable(y[5], 5).scaled(g.r_bg));
        let torsion_rate = Diff::variable(y[8], 8)
            .scaled(g.r_bp)
            .minus(Diff::variable(y[11], 11).scaled(g.r_bg));
        let geometry = Geometry::of(self, dx, dy);
        // δ = dx sin ψ + dy cos ψ + τ − e, whose gradient in (dx, dy) is `delta_grad`;
        // δ̇ = v · delta_grad + τ̇ − ė, so its gradient holds delta_grad's derivatives too.
        let mut delta_grad = torsion.grad - ste.grad;
        delta_grad[0] += geometry.delta_grad.0.value;
        delta_grad[3] -= geometry.delta_grad.0.value;
        delta_grad[1] += geometry.delta_grad.1.value;
        delta_grad[4] -= geometry.delta_grad.1.value;
        let delta_rate = velocity_x
            .times(geometry.delta_grad.0)
            .plus(velocity_y.times(geometry.delta_grad.1))
            .plus(torsion_rate)
            .minus(ste_rate);
        let backlash_rate = velocity_x
            .times(geometry.backlash_grad.0)
            .plus(velocity_y.times(geometry.backlash_grad.1));
        Mesh {
            delta: Diff {
                value: kin.delta,
                grad: delta_grad,
            },
            delta_rate: Diff {
                value: kin.delta_rate,
                grad: delta_rate.grad,
            },
            backlash: geometry.backlash,
            backlash_rate: Diff {
                value: kin.backlash_rate,
                grad: backlash_rate.grad,
            },
            stiffness,
            lever_p,
            geometry,
        }
    }

    /// The derivatives of [`Model::rhs`]`(t, y, seg, contact)` with respect to the state, the
    /// mesh phase, the mesh phase's rate and the two torques (see [`Jacobian`]). Exact up to
    /// rounding: no finite differences. The contact mode is held (a switch is an event, not
    /// a derivative): in `Contact::Separated` the mesh contributes nothing.
    pub fn jacobian(&self, t: f64, y: &State, seg: &Segment, contact: Contact) -> Jacobian {
        let g = &self.geom;
        let mesh = self.mesh_with_gradients(t, y, seg);
        let sign = match contact {
            Contact::Drive => 1.0,
            Contact::Back => -1.0,
            Contact::Separated => 0.0,
        };
        // F = k f + c_m f₁, f = δ − s b_t, f₁ = δ̇ − s ḃ_t.
        let f = mesh.delta.minus(mesh.backlash.scaled(sign));
        let f1 = mesh.delta_rate.minus(mesh.backlash_rate.scaled(sign));
        let force = if contact == Contact::Separated {
            Diff::constant(0.0)
        } else {
            mesh.stiffness.times(f).plus(f1.scaled(self.mesh_damping))
        };
        let f1 = if contact == Contact::Separated {
            Diff::constant(0.0)
        } else {
            f1
        };
        // q = F (−sin ψ, −cos ψ, −lever_p, sin ψ, cos ψ, r_bg).
        let geo = &mesh.geometry;
        let fs = force.times(geo.sin_psi);
        let fc = force.times(geo.cos_psi);
        let mut q = [
            fs.scaled(-1.0),
            fc.scaled(-1.0),
            force.times(mesh.lever_p).scaled(-1.0),
            fs,
            fc,
            force.scaled(g.r_bg),
        ];
        if self.params.design.backlash_model == BacklashModel::TimeVaryingConsistent {
            // Radial push |F| sin α ∂a/∂q (see `Model::generalized_forces`).
            let abs_force = if force.value < 0.0 {
                force.scaled(-1.0)
            } else {
                force
            };
            let radial = abs_force.times(geo.sin_alpha);
            let (rx, ry) = (radial.times(geo.da.0), radial.times(geo.da.1));
            q[0] = q[0].minus(rx);
            q[1] = q[1].minus(ry);
            q[3] = q[3].plus(rx);
            q[4] = q[4].plus(ry);
        }

        let mut rows = [Grad::zeros(); N_STATE];
        let locked = self.params.design.bearings_locked;
        for (i, row) in rows.iter_mut().enumerate().take(6) {
            let translational = i != 2 && i != 5;
            if !(locked && translational) {
                row[6 + i] = 1.0;
            }
        }
        let mut dissipation = f1.grad * (2.0 * self.mesh_damping * f1.value);
        if !locked {
            for (j, &i) in [0usize, 1, 3, 4].iter().enumerate() {
                let mut row = q[i].grad;
                row[i] -= self.bearing_k[j];
                row[6 + i] -= self.bearing_c[j];
                rows[6 + i] = row * self.inv_mass[i];
                dissipation[6 + i] += 2.0 * self.bearing_c[j] * y[6 + i];
            }
        }
        rows[8] = q[2].grad * self.inv_mass[2];
        rows[11] = q[5].grad * self.inv_mass[5];
        // W_T: T_p ω_p − T_g ω_g (the reference speeds are constants of the segment).
        rows[12][8] = seg.drive_torque;
        rows[12][11] = -seg.load_torque;
        rows[13] = dissipation;

        let mut jac = Jacobian {
            state: SMatrix::zeros(),
            phase: SVector::zeros(),
            mesh_rate: SVector::zeros(),
            drive_torque: SVector::zeros(),
            load_torque: SVector::zeros(),
        };
        for (r, row) in rows.iter().enumerate() {
            for c in 0..N_STATE {
                jac.state[(r, c)] = row[c];
            }
            jac.phase[r] = row[PHASE];
            jac.mesh_rate[r] = row[RATE];
        }
        jac.drive_torque[8] = self.inv_mass[2];
        jac.load_torque[11] = -self.inv_mass[5];
        let reference = if self.torque_driven { seg.speed } else { 0.0 };
        jac.drive_torque[12] = reference + y[8];
        jac.load_torque[12] = -(reference * self.reference_ratio + y[11]);
        jac
    }

    /// The contact switch functions δ ∓ b_t at (t, y) and their gradients: the event
    /// indicators of Model Exchange and the normals of the saltation matrices.
    pub fn switch_gradients(&self, t: f64, y: &State, seg: &Segment) -> SwitchGradients {
        let mesh = self.mesh_with_gradients(t, y, seg);
        let head = |d: &Diff| SVector::<f64, N_STATE>::from_fn(|i, _| d.grad[i]);
        SwitchGradients {
            delta: mesh.delta.value,
            delta_rate: mesh.delta_rate.value,
            backlash: mesh.backlash.value,
            backlash_rate: mesh.backlash_rate.value,
            delta_state: head(&mesh.delta),
            backlash_state: head(&mesh.backlash),
            delta_phase: mesh.delta.grad[PHASE],
        }
    }
}

#[cfg(test)]
mod tests;
