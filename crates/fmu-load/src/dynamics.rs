//! The load's equations and their integration over a communication step.
//!
//! ```text
//! J ω' = T_s − T_L(ω),   θ' = ω
//! T_L(ω) = T_0 sgn(ω) + c_1 ω + c_2 ω |ω|      (each law keeps its own terms)
//! at ω = 0:  held at rest while |T_s| ≤ T_0 (T_L = T_s), else T_L = T_0 sgn(T_s)
//! ```
//!
//! The constant term is dry friction: a constant-torque load (a conveyor, a hoist brake,
//! bearing friction) opposes the motion whichever way it turns and does not drive the load
//! backwards once it has stopped. With the input T_s held, ω' = g(ω) is a decreasing
//! function of ω (all coefficients ≥ 0), so ω moves monotonically towards its equilibrium:
//! within a step it reaches zero at most once, where the load either sticks (for the rest of
//! the step) or goes on in the other direction. Between those instants each region's
//! equation is a polynomial in ω and is integrated by `integrator`.

use crate::integrator::{End, integrate};

/// The load laws and their Integer codes (parameter `load_law`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Law {
    Constant,
    Linear,
    Quadratic,
    Combined,
}

impl Law {
    pub(crate) const FIRST: i32 = 0;
    pub(crate) const LAST: i32 = 3;
    /// The parameter's description, which lists the codes (it is also quoted by the error
    /// for an unknown code).
    pub(crate) const DESCRIPTION: &'static str =
        "Load law: 0 constant, 1 linear, 2 quadratic, 3 combined";

    pub(crate) fn from_code(code: i32) -> Option<Law> {
        match code {
            0 => Some(Law::Constant),
            1 => Some(Law::Linear),
            2 => Some(Law::Quadratic),
            3 => Some(Law::Combined),
            _ => None,
        }
    }
}

/// The parameters, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Params {
    /// Code of the [`Law`] (kept as the master set it; [`Params::check`] refuses unknown ones).
    pub(crate) load_law: i32,
    /// Load inertia J (kg·m²).
    pub(crate) inertia: f64,
    pub(crate) initial_angle: f64,
    pub(crate) initial_speed: f64,
    /// Dry-friction torque T_0 (N·m).
    pub(crate) constant_torque: f64,
    /// Viscous coefficient c_1 (N·m·s/rad).
    pub(crate) linear_coefficient: f64,
    /// Fan coefficient c_2 (N·m·s²/rad²).
    pub(crate) quadratic_coefficient: f64,
}

impl Default for Params {
    /// A fan of 0.05 kg·m² whose c_2 = 1.5e-3 N·m·s²/rad² takes 16 N·m at 1000 rpm (about
    /// the gear pair's default gear torque, 15.2 N·m, near its default gear speed, 988 rpm);
    /// T_0 = 1 N·m and c_1 = 0.05 N·m·s/rad for the other laws.
    fn default() -> Params {
        Params {
            load_law: 2,
            inertia: 0.05,
            initial_angle: 0.0,
            initial_speed: 0.0,
            constant_torque: 1.0,
            linear_coefficient: 0.05,
            quadratic_coefficient: 1.5e-3,
        }
    }
}

impl Params {
    /// Every parameter's condition, each error naming the parameter. Written so that NaN
    /// fails too (the layer refuses NaN, a state file might not hold it).
    pub(crate) fn check(&self) -> Result<(), String> {
        if Law::from_code(self.load_law).is_none() {
            return Err(format!(
                "parameter `load_law` = {} is invalid: must be {} to {} ({})",
                self.load_law,
                Law::FIRST,
                Law::LAST,
                Law::DESCRIPTION
            ));
        }
        if !(self.inertia.is_finite() && self.inertia > 0.0) {
            return Err(format!(
                "parameter `inertia` = {:e} is invalid: must be > 0",
                self.inertia
            ));
        }
        for (name, x) in [
            ("constant_torque", self.constant_torque),
            ("linear_coefficient", self.linear_coefficient),
            ("quadratic_coefficient", self.quadratic_coefficient),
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
        ] {
            if !x.is_finite() {
                return Err(format!(
                    "parameter `{name}` = {x:e} is invalid: must be finite"
                ));
            }
        }
        Ok(())
    }

    /// (T_0, c_1, c_2) of the selected law: the terms it does not have are 0.
    pub(crate) fn terms(&self) -> (f64, f64, f64) {
        let (t0, c1, c2) = (
            self.constant_torque,
            self.linear_coefficient,
            self.quadratic_coefficient,
        );
        match Law::from_code(self.load_law) {
            Some(Law::Constant) => (t0, 0.0, 0.0),
            Some(Law::Linear) => (0.0, c1, 0.0),
            Some(Law::Quadratic) | None => (0.0, 0.0, c2),
            Some(Law::Combined) => (t0, c1, c2),
        }
    }
}

/// The continuous states.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct State {
    /// Angle θ (rad).
    pub(crate) angle: f64,
    /// Speed ω (rad/s).
    pub(crate) speed: f64,
}

impl State {
    pub(crate) fn initial(p: &Params) -> State {
        State {
            angle: p.initial_angle,
            speed: p.initial_speed,
        }
    }
}

/// Load torque T_L (N·m) at speed ω with shaft torque T_s; at rest the holding torque.
pub(crate) fn load_torque(p: &Params, speed: f64, shaft_torque: f64) -> f64 {
    let (t0, c1, c2) = p.terms();
    if speed == 0.0 {
        shaft_torque.clamp(-t0, t0)
    } else {
        t0 * speed.signum() + c1 * speed + c2 * speed * speed.abs()
    }
}

/// Acceleration ω' (rad/s²).
pub(crate) fn acceleration(p: &Params, speed: f64, shaft_torque: f64) -> f64 {
    (shaft_torque - load_torque(p, speed, shaft_torque)) / p.inertia
}

/// The state after `h` seconds with the shaft torque held.
pub(crate) fn advance(p: &Params, s: &State, shaft_torque: f64, h: f64) -> Result<State, String> {
    let (t0, c1, c2) = p.terms();
    let j = p.inertia;
    let (mut angle, mut speed, mut left) = (s.angle, s.speed, h);
    // Monotone motion: at most one zero of the speed, so two regions.
    for _ in 0..2 {
        let sigma = if speed != 0.0 {
            speed.signum()
        } else if shaft_torque.abs() <= t0 {
            // Held at rest for the rest of the step.
            return Ok(State { angle, speed });
        } else {
            shaft_torque.signum()
        };
        // T_L on the σ side of zero, a polynomial that continues smoothly past it (the
        // integrator needs a smooth right-hand side up to the crossing it locates).
        let g = |w: f64| (shaft_torque - sigma * t0 - c1 * w - sigma * c2 * w * w) / j;
        match integrate(g, [angle, speed], left, sigma)? {
            End::Reached([a, w]) => {
                return Ok(State { angle: a, speed: w });
            }
            End::Zero { after, angle: a } => {
                angle = a;
                speed = 0.0;
                left -= after;
                if left <= 0.0 {
                    break;
                }
            }
        }
    }
    // Either the step ended on the zero, or the second region crossed zero again, which
    // monotone motion excludes but rounding at a double crossing could fake: rest there.
    Ok(State { angle, speed })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law(code: i32) -> Params {
        Params {
            load_law: code,
            inertia: 0.2,
            constant_torque: 3.0,
            linear_coefficient: 0.4,
            quadratic_coefficient: 0.01,
            ..Params::default()
        }
    }

    #[test]
    fn each_law_keeps_its_own_terms() {
        assert_eq!(load_torque(&law(0), 10.0, 0.0), 3.0);
        assert_eq!(load_torque(&law(1), 10.0, 0.0), 4.0);
        assert_eq!(load_torque(&law(2), 10.0, 0.0), 1.0);
        assert_eq!(load_torque(&law(3), 10.0, 0.0), 8.0);
        assert_eq!(load_torque(&law(3), -10.0, 0.0), -8.0);
        // At rest: the holding torque up to T_0, then T_0 against the shaft torque.
        assert_eq!(load_torque(&law(0), 0.0, 2.0), 2.0);
        assert_eq!(load_torque(&law(0), 0.0, -5.0), -3.0);
        assert_eq!(acceleration(&law(0), 0.0, -5.0), -2.0 / 0.2);
        assert_eq!(load_torque(&law(1), 0.0, 2.0), 0.0);
    }

    #[test]
    fn constant_law_stops_and_sticks_or_reverses() {
        // T_0 = 3 N·m, J = 0.2: from 30 rad/s with no shaft torque ω' = −15 rad/s², zero
        // at 2 s after 30 rad of travel, then held.
        let p = law(0);
        let s = advance(
            &p,
            &State {
                angle: 1.0,
                speed: 30.0,
            },
            0.0,
            5.0,
        )
        .unwrap();
        assert_eq!(s.speed, 0.0);
        assert!((s.angle - 31.0).abs() < 1e-12, "{}", s.angle);
        // With −5 N·m it decelerates at 40 rad/s² to zero (0.75 s), then reverses at
        // 10 rad/s² for the remaining 0.25 s.
        let s = advance(
            &p,
            &State {
                angle: 0.0,
                speed: 30.0,
            },
            -5.0,
            1.0,
        )
        .unwrap();
        assert!((s.speed + 2.5).abs() < 1e-11, "{}", s.speed);
        let angle = 30.0 * 0.75 / 2.0 - 10.0 * 0.25 * 0.25 / 2.0;
        assert!((s.angle - angle).abs() < 1e-11, "{}", s.angle);
    }

    /// xorshift64*: a reproducible stream of test values without a dependency.
    fn rng(state: &mut u64) -> f64 {
        *state ^= *state >> 12;
        *state ^= *state << 25;
        *state ^= *state >> 27;
        (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn random_parameters_inputs_and_steps_never_panic_and_moderate_ones_succeed() {
        // Moderate cases (J 1e-2..1e2, coefficients 1e-3..1e1, speeds and torques to 1e3,
        // steps to 0.1 s: at most ~1e5 sub-steps) must give finite states; extreme ones
        // (magnitudes 10^±12, torques to 10^±300) may be refused but must not panic.
        let mut seed = 0x2545_f491_4f6c_dd1d;
        let mut mag = |lo: f64, hi: f64| 10f64.powf(lo + (hi - lo) * rng(&mut seed));
        for case in 0..600 {
            let moderate = case % 3 != 0;
            let p = if moderate {
                Params {
                    load_law: case % 4,
                    inertia: mag(-2.0, 2.0),
                    constant_torque: mag(-3.0, 1.0),
                    linear_coefficient: mag(-3.0, 1.0),
                    quadratic_coefficient: mag(-3.0, 1.0),
                    ..Params::default()
                }
            } else {
                Params {
                    load_law: case % 4,
                    inertia: mag(-12.0, 12.0),
                    constant_torque: mag(-12.0, 12.0),
                    linear_coefficient: mag(-12.0, 12.0),
                    quadratic_coefficient: mag(-12.0, 12.0),
                    ..Params::default()
                }
            };
            p.check().unwrap();
            let (w_max, t_exp) = if moderate { (3.0, 3.0) } else { (6.0, 300.0) };
            // The sign from the case number: mag's stream stays the only borrow of the seed.
            let sign = |k: i32| if (case / k) % 2 == 0 { -1.0 } else { 1.0 };
            let s0 = State {
                angle: 0.0,
                speed: if case % 5 == 0 {
                    0.0
                } else {
                    sign(7) * mag(-3.0, w_max)
                },
            };
            let t_s = sign(11) * mag(-t_exp, t_exp);
            let h = if moderate {
                mag(-6.0, -1.0)
            } else {
                mag(-9.0, 3.0)
            };
            let next = advance(&p, &s0, t_s, h);
            if moderate {
                let s = next.unwrap_or_else(|e| panic!("case {case}: {p:?} {s0:?} {t_s} {h}: {e}"));
                assert!(s.angle.is_finite() && s.speed.is_finite(), "case {case}");
            }
        }
    }

    #[test]
    fn one_step_equals_many_steps_through_the_stop() {
        let p = law(3);
        let s0 = State::initial(&Params {
            initial_speed: 40.0,
            ..p
        });
        let one = advance(&p, &s0, -1.0, 3.0).unwrap();
        let mut many = s0;
        for _ in 0..3000 {
            many = advance(&p, &many, -1.0, 1e-3).unwrap();
        }
        assert_eq!(one.speed, 0.0, "held: |−1| < T_0");
        assert_eq!(many.speed, 0.0);
        assert!(
            (one.angle - many.angle).abs() < 1e-9 * one.angle,
            "{one:?} {many:?}"
        );
    }
}
