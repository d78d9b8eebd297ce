//! The contact-state check of a simulated speed and the error that fails one speed, shared
//! by the sweeps (`bifurcation`) and the Lyapunov exponents (`lyapunov`), so that neither
//! module depends on the other's internals.

use gearpair_core::params::Params;
use gearpair_core::simulator::{Contact, InputError, Outputs, SimError};

/// A speed that could not be simulated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpeedError {
    #[error(transparent)]
    Input(#[from] InputError),
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The integrator's contact state disagrees with δ and b_t beyond the integration
    /// tolerance: a contact switch was missed (the result would be meaningless).
    #[error(
        "missed contact switch: at t = {time} s the integrator is in {contact:?} contact but |δ| − b_t = {gap:e} m (δ = {delta:e} m, b_t = {backlash:e} m)"
    )]
    ContactState {
        time: f64,
        contact: Contact,
        delta: f64,
        backlash: f64,
        gap: f64,
    },
}

/// How far the contact state may disagree with δ and b_t.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactCheck {
    /// Disagreements above this are counted (m): the solver's absolute tolerance (right at
    /// a located switch the two differ by a rounding-size amount, ~1e-12 s × |δ̇|).
    pub count_above: f64,
    /// Disagreements above this fail the speed (m): 1e-2 b0, ten times the default
    /// counting tolerance of the diagrams, where the trajectory is no longer the model's.
    pub fail_above: f64,
}

impl ContactCheck {
    pub fn for_params(p: &Params) -> ContactCheck {
        ContactCheck {
            count_above: p.solver.abs_tol,
            fail_above: (1e-2 * p.design.backlash_nominal).max(10.0 * p.solver.abs_tol),
        }
    }

    /// Ok(true) when the state disagrees by a countable amount, Ok(false) when it agrees,
    /// an error when the disagreement fails the speed.
    pub fn check(&self, o: &Outputs) -> Result<bool, SpeedError> {
        let (d, b) = (o.dte, o.backlash);
        let violation = match o.contact {
            Contact::Drive => b - d,
            Contact::Back => d + b,
            Contact::Separated => d.abs() - b,
        };
        if violation > self.fail_above || !violation.is_finite() {
            return Err(SpeedError::ContactState {
                time: o.time,
                contact: o.contact,
                delta: d,
                backlash: b,
                gap: d.abs() - b,
            });
        }
        Ok(violation > self.count_above)
    }
}
