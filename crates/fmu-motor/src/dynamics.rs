//! The motor's equations and their exact solution over a communication step.
//!
//! ```text
//! J ω' = T_m + T_s,   θ' = ω
//! droop:     T_m = clamp(k_d (ω_set − ω), −T_max, T_max)
//! dc_motor:  T_m = k_t i,   L i' = V − R i − k_e ω     (L = 0: i = (V − k_e ω) / R)
//! ```
//!
//! The inputs (ω_set, V, T_s) are held over a step, so each law is a linear ODE with
//! constant coefficients — for droop between the instants where the torque enters or
//! leaves its limit. Those are solved in closed form (droop, and dc_motor with L = 0) or by
//! the matrix exponential of the augmented system (dc_motor with L > 0): a step's result
//! is the exact solution to rounding, whatever its length.

use nalgebra::{Matrix4, Vector4};

/// The torque laws and their Integer codes (parameter `torque_law`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Law {
    Droop,
    DcMotor,
}

impl Law {
    pub(crate) const FIRST: i32 = 0;
    pub(crate) const LAST: i32 = 1;
    /// The parameter's description, which lists the codes (it is also quoted by the error
    /// for an unknown code).
    pub(crate) const DESCRIPTION: &'static str = "Torque law: 0 droop, 1 dc_motor";

    pub(crate) fn from_code(code: i32) -> Option<Law> {
        match code {
            0 => Some(Law::Droop),
            1 => Some(Law::DcMotor),
            _ => None,
        }
    }
}

/// The parameters, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Params {
    /// Code of the [`Law`] (kept as the master set it; [`Params::check`] refuses unknown ones).
    pub(crate) torque_law: i32,
    /// Rotor inertia J (kg·m²).
    pub(crate) inertia: f64,
    pub(crate) initial_angle: f64,
    pub(crate) initial_speed: f64,
    pub(crate) initial_current: f64,
    /// Droop gain k_d (N·m·s/rad).
    pub(crate) droop_gain: f64,
    /// Torque limit T_max (N·m).
    pub(crate) torque_limit: f64,
    /// Armature resistance R (Ω).
    pub(crate) resistance: f64,
    /// Armature inductance L (H).
    pub(crate) inductance: f64,
    /// Torque constant k_t (N·m/A).
    pub(crate) torque_constant: f64,
    /// Back-EMF constant k_e (V·s/rad).
    pub(crate) back_emf_constant: f64,
}

impl Default for Params {
    /// A 0.01 kg·m² rotor (a motor of a few kW). Droop: 1 N·m per rad/s of slip, i.e. a
    /// 10 N·m load — the gear pair's default drive torque — costs 10 rad/s (6 % at 1500 rpm),
    /// limited to 100 N·m. DC motor: R = 1 Ω, L = 5 mH, k_t = k_e = 0.5 (a 0.5 V·s/rad
    /// machine: 1500 rpm with no load at 78.5 V; electrical time constant 5 ms, mechanical
    /// J R / (k_t k_e) = 40 ms).
    fn default() -> Params {
        Params {
            torque_law: 0,
            inertia: 0.01,
            initial_angle: 0.0,
            initial_speed: 0.0,
            initial_current: 0.0,
            droop_gain: 1.0,
            torque_limit: 100.0,
            resistance: 1.0,
            inductance: 5e-3,
            torque_constant: 0.5,
            back_emf_constant: 0.5,
        }
    }
}

impl Params {
    /// The law of a checked parameter set.
    pub(crate) fn law(&self) -> Law {
        Law::from_code(self.torque_law).unwrap_or(Law::Droop)
    }

    /// Every parameter's condition, each error naming the parameter. Written so that NaN
    /// fails too (the layer refuses NaN, a state file might not hold it).
    pub(crate) fn check(&self) -> Result<(), String> {
        if Law::from_code(self.torque_law).is_none() {
            return Err(format!(
                "parameter `torque_law` = {} is invalid: must be {} to {} ({})",
                self.torque_law,
                Law::FIRST,
                Law::LAST,
                Law::DESCRIPTION
            ));
        }
        let positive = [
            ("inertia", self.inertia),
            ("torque_limit", self.torque_limit),
            ("resistance", self.resistance),
            ("torque_constant", self.torque_constant),
            ("back_emf_constant", self.back_emf_constant),
        ];
        for (name, x) in positive {
            if !(x.is_finite() && x > 0.0) {
                return Err(format!(
                    "parameter `{name}` = {x:e} is invalid: must be > 0"
                ));
            }
        }
        for (name, x) in [
            ("droop_gain", self.droop_gain),
            ("inductance", self.inductance),
        ] {
            if !(x.is_finite() && x >= 0.0) {
                return Err(format!(
                    "parameter `{name}` = {x:e} is invalid: must be >= 0"
                ));
            }
        }
        for (name, x) in [
            ("initial_angle", self.initial_angle),
            ("initial_speed", self.initial_speed),
            ("initial_current", self.initial_current),
        ] {
            if !x.is_finite() {
                return Err(format!(
                    "parameter `{name}` = {x:e} is invalid: must be finite"
                ));
            }
        }
        Ok(())
    }

    /// Whether the armature current is a state (dc_motor with L > 0).
    pub(crate) fn current_is_state(&self) -> bool {
        self.law() == Law::DcMotor && self.inductance > 0.0
    }
}

/// The inputs, held over a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Inputs {
    /// Speed set-point ω_set (rad/s).
    pub(crate) speed_setpoint: f64,
    /// Armature voltage V (V).
    pub(crate) voltage: f64,
    /// Torque of the connected shaft on the rotor T_s (N·m).
    pub(crate) shaft_torque: f64,
}

/// The continuous states.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct State {
    /// Angle θ (rad).
    pub(crate) angle: f64,
    /// Speed ω (rad/s).
    pub(crate) speed: f64,
    /// Armature current i (A); a state only when [`Params::current_is_state`], 0 otherwise.
    pub(crate) current: f64,
}

impl State {
    pub(crate) fn initial(p: &Params) -> State {
        State {
            angle: p.initial_angle,
            speed: p.initial_speed,
            current: if p.current_is_state() {
                p.initial_current
            } else {
                0.0
            },
        }
    }

    pub(crate) fn is_finite(&self) -> bool {
        self.angle.is_finite() && self.speed.is_finite() && self.current.is_finite()
    }
}

/// Armature current (A): the state with inductance, the resistive law without; 0 for droop.
pub(crate) fn current(p: &Params, s: &State, u: &Inputs) -> f64 {
    match p.law() {
        Law::Droop => 0.0,
        Law::DcMotor if p.inductance > 0.0 => s.current,
        Law::DcMotor => (u.voltage - p.back_emf_constant * s.speed) / p.resistance,
    }
}

/// Electromagnetic torque T_m (N·m).
pub(crate) fn motor_torque(p: &Params, s: &State, u: &Inputs) -> f64 {
    match p.law() {
        Law::Droop => {
            (p.droop_gain * (u.speed_setpoint - s.speed)).clamp(-p.torque_limit, p.torque_limit)
        }
        Law::DcMotor => p.torque_constant * current(p, s, u),
    }
}

/// Acceleration ω' (rad/s²) at the state and inputs.
pub(crate) fn acceleration(p: &Params, s: &State, u: &Inputs) -> f64 {
    (motor_torque(p, s, u) + u.shaft_torque) / p.inertia
}

/// The state after `h` seconds with the inputs held.
pub(crate) fn advance(p: &Params, s: &State, u: &Inputs, h: f64) -> State {
    match p.law() {
        Law::Droop => advance_droop(p, s, u, h),
        Law::DcMotor if p.inductance > 0.0 => advance_dc(p, s, u, h),
        Law::DcMotor => {
            // ω' = (k_t (V − k_e ω) / R + T_s) / J: linear, rate k_t k_e / (R J).
            let r = p.torque_constant * p.back_emf_constant / (p.resistance * p.inertia);
            let (angle, speed) = linear_segment(s.angle, s.speed, acceleration(p, s, u), r, h);
            State {
                angle,
                speed,
                current: 0.0,
            }
        }
    }
}

/// (1 − e^(−x)) / x, continued by 1 at x = 0 (accurate for every x ≥ 0 through `exp_m1`).
fn phi1(x: f64) -> f64 {
    if x == 0.0 { 1.0 } else { -libm::expm1(-x) / x }
}

/// (x − 1 + e^(−x)) / x², continued by 1/2 at x = 0. Below x = 0.1 the formula loses up
/// to 2ε/x to cancellation, so the series Σ (−x)^n / (n + 2)! is summed instead (its terms
/// fall by at least 30× each, 12 of them reach ε); above, it is written (1 − φ1(x)) / x,
/// which stays finite (→ 0) as x → ∞.
fn phi2(x: f64) -> f64 {
    if x < 0.1 {
        let mut term = 0.5;
        let mut sum = 0.0;
        for n in 0..14 {
            sum += term;
            term *= -x / (n as f64 + 3.0);
        }
        sum
    } else {
        (1.0 - phi1(x)) / x
    }
}

/// θ, ω after `t` seconds of ω' = a0 − r (ω − ω0) from (θ0, ω0) — the linear torque law with
/// acceleration a0 at the start and rate r ≥ 0 (r = 0: constant acceleration):
/// ω = ω0 + a0 t φ1(r t), θ = θ0 + ω0 t + a0 t² φ2(r t).
pub(crate) fn linear_segment(theta0: f64, omega0: f64, a0: f64, r: f64, t: f64) -> (f64, f64) {
    let x = r * t;
    (
        theta0 + omega0 * t + a0 * t * t * phi2(x),
        omega0 + a0 * t * phi1(x),
    )
}

/// The time at which the linear segment's ω reaches `target`, if it does (it moves
/// monotonically towards ω0 + a0 / r).
fn time_to_reach(omega0: f64, a0: f64, r: f64, target: f64) -> Option<f64> {
    let d = (target - omega0) / a0; // the value of t φ1(r t) at the crossing
    if !(d.is_finite() && d >= 0.0) {
        return None;
    }
    if r == 0.0 {
        return Some(d);
    }
    // 1 − e^(−r t) = r d.
    let rd = r * d;
    (rd < 1.0).then(|| -(-rd).ln_1p() / r)
}

/// Droop: three linear regimes of ω — torque at +T_max below ω_lo = ω_set − T_max / k_d,
/// proportional between, at −T_max above ω_hi = ω_set + T_max / k_d. ω moves monotonically
/// (a 1-D autonomous ODE), so a step crosses at most two boundaries; each crossing time is
/// solved exactly and ω is set onto the boundary, so the next regime is found without
/// rounding doubt.
fn advance_droop(p: &Params, s: &State, u: &Inputs, h: f64) -> State {
    let (j, t_max, t_s) = (p.inertia, p.torque_limit, u.shaft_torque);
    // k_d = 0: both boundaries at infinity, the torque is 0 and ω has constant acceleration.
    let band = t_max / p.droop_gain;
    let (lo, hi) = (u.speed_setpoint - band, u.speed_setpoint + band);
    let (mut theta, mut omega, mut left) = (s.angle, s.speed, h);
    for segment in 0..3 {
        // Regime by ω; on a boundary, by the direction the (continuous) acceleration takes.
        let sat_high = omega < lo || (omega == lo && t_max + t_s < 0.0);
        let sat_low = omega > hi || (omega == hi && t_s - t_max > 0.0);
        let (torque, r, up, down) = if sat_high {
            (t_max, 0.0, Some(lo), None)
        } else if sat_low {
            (-t_max, 0.0, None, Some(hi))
        } else {
            let torque = (p.droop_gain * (u.speed_setpoint - omega)).clamp(-t_max, t_max);
            (torque, p.droop_gain / j, Some(hi), Some(lo))
        };
        let a0 = (torque + t_s) / j;
        let boundary = if a0 > 0.0 {
            up
        } else if a0 < 0.0 {
            down
        } else {
            None
        };
        let crossing = boundary
            .filter(|b| b.is_finite())
            .and_then(|b| time_to_reach(omega, a0, r, b).map(|t| (t, b)));
        match crossing {
            // The last segment runs to the end whatever: at most two crossings exist.
            Some((t, b)) if t < left && segment < 2 => {
                (theta, _) = linear_segment(theta, omega, a0, r, t);
                omega = b;
                left -= t;
            }
            _ => {
                (theta, omega) = linear_segment(theta, omega, a0, r, left);
                break;
            }
        }
    }
    State {
        angle: theta,
        speed: omega,
        current: 0.0,
    }
}

/// Largest Frobenius norm of F h handed to nalgebra's exponential as it is (see
/// [`advance_dc`]); reached only by extreme parameters (R / L · h > 1e20).
const EXP_NORM_LIMIT: f64 = 1e20;

/// DC motor with inductance: z = (θ, ω, i, 1) obeys z' = F z with
///
/// ```text
///     | 0    1        0       0    |
/// F = | 0    0        k_t/J   T_s/J|
///     | 0   −k_e/L   −R/L     V/L  |
///     | 0    0        0       0    |
/// ```
///
/// so z(h) = exp(F h) z(0) exactly (nalgebra's Padé scaling-and-squaring exponential; the
/// electrical pole −R/L may be stiff, which the exponential does not mind).
fn advance_dc(p: &Params, s: &State, u: &Inputs, h: f64) -> State {
    let (j, l) = (p.inertia, p.inductance);
    #[rustfmt::skip]
    let f = Matrix4::new(
        0.0, 1.0, 0.0, 0.0,
        0.0, 0.0, p.torque_constant / j, u.shaft_torque / j,
        0.0, -p.back_emf_constant / l, -p.resistance / l, u.voltage / l,
        0.0, 0.0, 0.0, 0.0,
    );
    let fh = f * h;
    let norm = fh.norm();
    if !norm.is_finite() {
        // Overflowing coefficients (absurd parameter or input magnitudes): report a
        // non-finite state, which the step refuses.
        return State {
            angle: f64::NAN,
            speed: f64::NAN,
            current: f64::NAN,
        };
    }
    // nalgebra forms the 6th to 10th powers of its argument before scaling it, which
    // overflow beyond a norm of ~1e30 and then make its squaring loop practically endless:
    // beyond EXP_NORM_LIMIT the step is halved k times here and the result squared back.
    let k = if norm > EXP_NORM_LIMIT {
        libm::log2(norm / EXP_NORM_LIMIT).ceil() as i32
    } else {
        0
    };
    let mut e = (fh * 2f64.powi(-k)).exp();
    for _ in 0..k {
        e = e * e;
    }
    let z = e * Vector4::new(s.angle, s.speed, s.current, 1.0);
    State {
        angle: z[0],
        speed: z[1],
        current: z[2],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Classical RK4 with a fine fixed step on the same equations, written independently
    /// of the closed forms above.
    fn rk4(p: &Params, s: &State, u: &Inputs, h: f64, n: usize) -> State {
        let rhs = |y: [f64; 3]| -> [f64; 3] {
            let st = State {
                angle: y[0],
                speed: y[1],
                current: y[2],
            };
            let di = if p.current_is_state() {
                (u.voltage - p.resistance * y[2] - p.back_emf_constant * y[1]) / p.inductance
            } else {
                0.0
            };
            [y[1], acceleration(p, &st, u), di]
        };
        let dt = h / n as f64;
        let mut y = [s.angle, s.speed, s.current];
        for _ in 0..n {
            let k1 = rhs(y);
            let k2 = rhs(std::array::from_fn(|i| y[i] + 0.5 * dt * k1[i]));
            let k3 = rhs(std::array::from_fn(|i| y[i] + 0.5 * dt * k2[i]));
            let k4 = rhs(std::array::from_fn(|i| y[i] + dt * k3[i]));
            for i in 0..3 {
                y[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        State {
            angle: y[0],
            speed: y[1],
            current: y[2],
        }
    }

    fn close(a: &State, b: &State, tol: f64) -> bool {
        (a.angle - b.angle).abs() <= tol * (1.0 + b.angle.abs())
            && (a.speed - b.speed).abs() <= tol * (1.0 + b.speed.abs())
            && (a.current - b.current).abs() <= tol * (1.0 + b.current.abs())
    }

    #[test]
    fn phi_functions_match_their_definitions_across_the_series_switch() {
        // Small x: the Taylor polynomials (their remainder is below 1e-17 at x = 1e-3);
        // larger x: the definitions, which lose only ~ε/x there.
        for x in [1e-12f64, 1e-6, 1e-3] {
            let taylor1 = 1.0 - x / 2.0 + x * x / 6.0 - x.powi(3) / 24.0 + x.powi(4) / 120.0;
            let taylor2 = 0.5 - x / 6.0 + x * x / 24.0 - x.powi(3) / 120.0 + x.powi(4) / 720.0;
            assert!((phi1(x) - taylor1).abs() < 1e-15, "{x}");
            assert!((phi2(x) - taylor2).abs() < 1e-15, "{x}");
        }
        for x in [0.05f64, 0.0999, 0.1, 0.5, 3.0, 40.0] {
            let direct1 = (1.0 - (-x).exp()) / x;
            let direct2 = (x - 1.0 + (-x).exp()) / (x * x);
            assert!((phi1(x) - direct1).abs() < 1e-14 * direct1, "{x}");
            assert!((phi2(x) - direct2).abs() < 1e-13 * direct2, "{x}");
        }
        assert_eq!(phi1(0.0), 1.0);
        assert_eq!(phi2(0.0), 0.5);
        // Continuity across x = 0.1 to a few ulps.
        assert!((phi2(0.1 - 1e-15) - phi2(0.1)).abs() < 1e-15);
    }

    #[test]
    fn droop_steps_match_a_fine_rk4_through_the_torque_limit() {
        let p = Params {
            torque_limit: 20.0,
            droop_gain: 2.0,
            ..Params::default()
        };
        // From rest to a set-point 100 rad/s away: saturated at +T_max until ω = 90, then
        // linear; with a load beyond the limit it leaves the linear band again downwards.
        for (t_s, h) in [(-5.0, 0.5), (-30.0, 0.5), (25.0, 0.2), (0.0, 0.01)] {
            let u = Inputs {
                speed_setpoint: 100.0,
                voltage: 0.0,
                shaft_torque: t_s,
            };
            let s0 = State {
                angle: 0.3,
                speed: 0.0,
                current: 0.0,
            };
            let exact = advance(&p, &s0, &u, h);
            // RK4 is only piecewise accurate across a kink in the torque: 1e5 steps keep its
            // error near 1e-9.
            let reference = rk4(&p, &s0, &u, h, 100_000);
            assert!(
                close(&exact, &reference, 1e-8),
                "{t_s}: {exact:?} vs {reference:?}"
            );
        }
    }

    #[test]
    fn dc_steps_match_a_fine_rk4_in_every_damping_regime() {
        // s² + (R/L) s + k_t k_e / (L J): overdamped, critically damped (both poles −50) and
        // underdamped, and the stiff electrical pole of a small inductance.
        for (l, r) in [(5e-3, 1.0), (1e-2, 1.0), (0.1, 0.2), (1e-5, 1.0)] {
            let p = Params {
                torque_law: 1,
                inductance: l,
                resistance: r,
                ..Params::default()
            };
            let u = Inputs {
                speed_setpoint: 0.0,
                voltage: 80.0,
                shaft_torque: -4.0,
            };
            let s0 = State {
                angle: -1.0,
                speed: 20.0,
                current: 3.0,
            };
            let h = 0.05;
            let exact = advance(&p, &s0, &u, h);
            let n = if l < 1e-4 { 200_000 } else { 20_000 };
            let reference = rk4(&p, &s0, &u, h, n);
            assert!(
                close(&exact, &reference, 1e-9),
                "L = {l}: {exact:?} vs {reference:?}"
            );
        }
    }

    /// xorshift64*: a reproducible stream of test values without a dependency.
    fn rng(state: &mut u64) -> f64 {
        *state ^= *state >> 12;
        *state ^= *state << 25;
        *state ^= *state >> 27;
        (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn random_parameters_inputs_and_steps_never_panic_and_moderate_ones_stay_finite() {
        // Half the cases over magnitudes of 10^±12 (inputs to 10^±300), where a step may
        // report a non-finite state (which `do_step` refuses) but must not panic or hang;
        // half over 10^±3 with steps up to 1 s, where every step must stay finite.
        let mut seed = 0x9e37_79b9_7f4a_7c15;
        let mut r = || rng(&mut seed);
        for case in 0..4000 {
            let moderate = case % 4 < 2;
            let (p_exp, u_exp) = if moderate { (3.0, 3.0) } else { (12.0, 300.0) };
            let mut mag = |e: f64| {
                let sign = if r() < 0.5 { -1.0 } else { 1.0 };
                sign * 10f64.powf(e * (2.0 * r() - 1.0))
            };
            let p = Params {
                torque_law: case % 2,
                inertia: mag(p_exp).abs(),
                droop_gain: mag(p_exp).abs(),
                torque_limit: mag(p_exp).abs(),
                resistance: mag(p_exp).abs(),
                inductance: if case % 8 < 2 { 0.0 } else { mag(p_exp).abs() },
                torque_constant: mag(p_exp).abs(),
                back_emf_constant: mag(p_exp).abs(),
                ..Params::default()
            };
            p.check().unwrap();
            let u = Inputs {
                speed_setpoint: mag(u_exp),
                voltage: mag(u_exp),
                shaft_torque: mag(u_exp),
            };
            let s0 = State {
                angle: mag(3.0),
                speed: mag(3.0),
                current: if p.current_is_state() { mag(3.0) } else { 0.0 },
            };
            let h = if moderate {
                10f64.powf(-6.0 + 6.0 * r())
            } else {
                10f64.powf(-9.0 + 12.0 * r())
            };
            let next = advance(&p, &s0, &u, h);
            if moderate {
                assert!(
                    next.is_finite(),
                    "case {case}: {p:?} {u:?} {s0:?} h = {h}: {next:?}"
                );
            }
        }
    }

    #[test]
    fn one_step_equals_many_steps() {
        // Exact solutions compose: the communication step changes nothing but rounding.
        for p in [
            Params {
                torque_limit: 15.0,
                ..Params::default()
            },
            Params {
                torque_law: 1,
                ..Params::default()
            },
            Params {
                torque_law: 1,
                inductance: 0.0,
                ..Params::default()
            },
        ] {
            let u = Inputs {
                speed_setpoint: 150.0,
                voltage: 60.0,
                shaft_torque: -3.0,
            };
            let s0 = State::initial(&p);
            let one = advance(&p, &s0, &u, 0.4);
            let mut many = s0;
            for _ in 0..4000 {
                many = advance(&p, &many, &u, 1e-4);
            }
            assert!(close(&one, &many, 1e-11), "{p:?}: {one:?} vs {many:?}");
        }
    }
}
