//! The partial derivatives of the core's right-hand side at one point, in the shape of
//! the core's analytic Jacobian (`gearpair_core::jacobian`).
//!
//! TEMPORARY STAND-IN: central differences until the core's analytic Jacobian is merged;
//! then this file calls it and nothing else changes.

use gearpair_core::Contact;
use gearpair_core::model::{Model, N_STATE, Segment, State};

/// ∂f/∂y, ∂f/∂φ, ∂f/∂(dφ/dt), ∂f/∂T_p, ∂f/∂T_g of `Model::rhs(t, y, seg, contact)`.
pub(crate) struct Partials {
    pub(crate) state: [[f64; N_STATE]; N_STATE],
    pub(crate) phase: [f64; N_STATE],
    pub(crate) mesh_rate: [f64; N_STATE],
    pub(crate) drive_torque: [f64; N_STATE],
    pub(crate) load_torque: [f64; N_STATE],
}

fn central(f: impl Fn(f64) -> State, h: f64) -> [f64; N_STATE] {
    let (a, b) = (f(h), f(-h));
    std::array::from_fn(|i| (a[i] - b[i]) / (2.0 * h))
}

pub(crate) fn partials(
    model: &Model,
    t: f64,
    y: &State,
    seg: &Segment,
    contact: Contact,
) -> Partials {
    // The same segment started at t: φ then stays fixed when the phase rate changes.
    let mut at_t = *seg;
    at_t.phase0 += seg.mesh_freq * (t - seg.t0);
    at_t.t0 = t;
    let seg = &at_t;
    let col = |j: usize| {
        let scale = match j {
            0..6 => 1e-6,
            6..12 => 1e-2,
            _ => 1.0,
        };
        let h = 1e-6 * y[j].abs().max(scale);
        central(
            |d| {
                let mut z = *y;
                z[j] += d;
                model.rhs(t, &z, seg, contact)
            },
            h,
        )
    };
    let mut state = [[0.0; N_STATE]; N_STATE];
    for j in 0..N_STATE {
        let c = col(j);
        for i in 0..N_STATE {
            state[i][j] = c[i];
        }
    }
    let with = |edit: &dyn Fn(&mut Segment, f64), h: f64| {
        central(
            |d| {
                let mut s = *seg;
                edit(&mut s, d);
                model.rhs(t, y, &s, contact)
            },
            h,
        )
    };
    Partials {
        state,
        phase: with(&|s, d| s.phase0 += d, 1e-6),
        mesh_rate: with(
            &|s, d| s.mesh_freq += d,
            1e-4 * seg.mesh_freq.abs().max(1.0),
        ),
        drive_torque: with(
            &|s, d| s.drive_torque += d,
            1e-4 * seg.drive_torque.abs().max(1.0),
        ),
        load_torque: with(
            &|s, d| s.load_torque += d,
            1e-4 * seg.load_torque.abs().max(1.0),
        ),
    }
}
