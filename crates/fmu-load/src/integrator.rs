//! An adaptive Dormand–Prince 5(4) integrator for θ' = ω, ω' = g(ω) that stops exactly
//! where ω reaches zero.
//!
//! Written here rather than taken from a crate: the load needs the step to end on the zero
//! of the speed (where its dry-friction term switches and may hold the load) and a step
//! sequence that depends only on the state and the step length (so FMU states restore bit
//! for bit); the ODE crates either lack event location or would bring a linear-algebra
//! stack into the FMU binary for a two-component system.

/// Relative tolerance of every component.
pub(crate) const RTOL: f64 = 1e-10;
/// Absolute tolerance (rad for the angle, rad/s for the speed).
pub(crate) const ATOL: f64 = 1e-10;
/// Most steps (accepted or rejected) in one call: a bound on the cost of a communication
/// step, reached only by parameters that make the load very stiff (c_1 / J or
/// 2 c_2 |ω| / J beyond ~1e10 1/s for a 1e-4 s step).
pub(crate) const MAX_STEPS: usize = 1_000_000;

/// The Dormand–Prince 5(4) tableau (Dormand & Prince 1980): nodes, stages, the 5th-order
/// weights and the difference of the 5th- and 4th-order weights. The system is autonomous,
/// so the nodes only serve the tableau's consistency test.
#[cfg(test)]
const C: [f64; 6] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0];
const A: [[f64; 5]; 6] = [
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
    ],
];
const B: [f64; 6] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
];
/// 5th minus 4th order weights; the 7th stage (the derivative at the end) has weight −1/40
/// in the difference.
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

/// One step of size h from (θ, ω): the new (θ, ω) and the error estimate of each.
fn step(g: &impl Fn(f64) -> f64, y: [f64; 2], h: f64) -> ([f64; 2], [f64; 2]) {
    // θ' = ω: a stage's derivative is (ω_k, g(ω_k)).
    let mut k = [[0.0; 2]; 7];
    for s in 0..6 {
        let mut w = y[1];
        for (j, a) in A[s].iter().enumerate().take(s) {
            w += h * a * k[j][1];
        }
        k[s] = [w, g(w)];
    }
    let mut out = y;
    for (s, b) in B.iter().enumerate() {
        out[0] += h * b * k[s][0];
        out[1] += h * b * k[s][1];
    }
    k[6] = [out[1], g(out[1])];
    let mut err = [0.0; 2];
    for (s, e) in E.iter().enumerate() {
        err[0] += h * e * k[s][0];
        err[1] += h * e * k[s][1];
    }
    (out, err)
}

fn error_norm(y0: [f64; 2], y1: [f64; 2], err: [f64; 2]) -> f64 {
    (0..2)
        .map(|i| err[i].abs() / (ATOL + RTOL * y0[i].abs().max(y1[i].abs())))
        .fold(0.0, f64::max)
}

/// How an integration over an interval ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum End {
    /// The end of the interval: (θ, ω) there.
    Reached([f64; 2]),
    /// ω reached zero `after` seconds, at angle `angle`.
    Zero { after: f64, angle: f64 },
}

/// Integrates θ' = ω, ω' = g(ω) from `y` over `h` seconds, or until σ ω ≤ 0 (σ = ±1, the
/// sign ω moves with: the speed reached zero), whichever comes first. Errors: the state
/// left the finite range, or [`MAX_STEPS`] did not suffice.
pub(crate) fn integrate(
    g: impl Fn(f64) -> f64,
    y: [f64; 2],
    h: f64,
    sigma: f64,
) -> Result<End, String> {
    let mut y = y;
    let mut t = 0.0;
    let mut dt = h;
    for _ in 0..MAX_STEPS {
        let last = dt >= h - t;
        if last {
            dt = h - t;
        }
        let (next, err) = step(&g, y, dt);
        let e = error_norm(y, next, err);
        if !(next[0].is_finite() && next[1].is_finite() && e.is_finite()) {
            // Overflow within the step: a shorter one may still be finite, down to a point.
            if dt <= h * 1e-12 {
                return Err("the state leaves the finite range".into());
            }
            dt *= 0.2;
            continue;
        }
        if e > 1.0 {
            dt *= (0.9 * libm::pow(e, -0.2)).max(0.2);
            continue;
        }
        if sigma * next[1] <= 0.0 {
            let (after, angle) = locate_zero(&g, y, dt, sigma);
            return Ok(End::Zero {
                after: t + after,
                angle,
            });
        }
        y = next;
        if last {
            return Ok(End::Reached(y));
        }
        t += dt;
        dt *= if e == 0.0 {
            5.0
        } else {
            (0.9 * libm::pow(e, -0.2)).clamp(0.2, 5.0)
        };
    }
    Err(format!(
        "more than {MAX_STEPS} integrator steps in one communication step (a very stiff load)"
    ))
}

/// The time τ in (0, dt] at which a step from `y` ends on ω = 0, with the angle there: the
/// step is a smooth function of its size, so the zero of τ ↦ σ ω(τ) is bracketed between 0
/// (σ ω > 0) and dt (σ ω ≤ 0) and found by regula falsi with the Illinois modification,
/// to the resolution of τ. The caller sets ω to exactly 0 there.
fn locate_zero(g: &impl Fn(f64) -> f64, y: [f64; 2], dt: f64, sigma: f64) -> (f64, f64) {
    let at = |tau: f64| step(g, y, tau).0;
    let (mut a, mut fa) = (0.0, sigma * y[1]);
    let (mut b, mut fb) = (dt, sigma * at(dt)[1]);
    // The point with the smallest |σ ω| so far (the Illinois halving changes fa and fb, not
    // the true values kept here).
    let mut best = (b, fb.abs());
    // -1: a moved last, 1: b moved last.
    let mut moved = 0;
    for _ in 0..200 {
        if fb == 0.0 || b - a <= 4.0 * f64::EPSILON * b {
            break;
        }
        let c = (a * fb - b * fa) / (fb - fa);
        if !(c > a && c < b) {
            break;
        }
        let fc = sigma * at(c)[1];
        if fc.abs() <= best.1 {
            best = (c, fc.abs());
        }
        if fc == 0.0 {
            break;
        }
        if fc > 0.0 {
            (a, fa) = (c, fc);
            if moved == -1 {
                fb *= 0.5;
            }
            moved = -1;
        } else {
            (b, fb) = (c, fc);
            if moved == 1 {
                fa *= 0.5;
            }
            moved = 1;
        }
    }
    (best.0, at(best.0)[0])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tableau_is_consistent() {
        // Row sums equal the nodes; both weight sets sum to 1 (E sums to 0).
        for s in 0..6 {
            let sum: f64 = A[s].iter().sum();
            assert!((sum - C[s]).abs() < 1e-14, "row {s}");
        }
        assert!((B.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        assert!(E.iter().sum::<f64>().abs() < 1e-15);
    }

    #[test]
    fn exponential_decay_to_the_tolerance_and_fifth_order_steps() {
        // ω' = −ω from 1: ω(2) = e^-2, θ(2) = 1 − e^-2.
        let end = integrate(|w| -w, [0.0, 1.0], 2.0, 1.0).unwrap();
        let End::Reached([th, w]) = end else {
            panic!("{end:?}")
        };
        assert!((w - (-2.0f64).exp()).abs() < 2e-10, "{w}");
        assert!((th - (1.0 - (-2.0f64).exp())).abs() < 2e-10, "{th}");
        // Single steps: the local error falls 2^6 = 64× per halving of the step.
        let e = |h: f64| (step(&|w: f64| -w, [0.0, 1.0], h).0[1] - (-h).exp()).abs();
        let ratio = e(0.2) / e(0.1);
        assert!((ratio - 64.0).abs() < 8.0, "{ratio}");
    }

    #[test]
    fn a_zero_inside_a_long_step_is_found_where_the_motion_is_linear() {
        // ω' = −7 from 2.1 over 1 s: zero at 0.3 s, found to rounding (the secant is exact
        // on a linear ω, so the bracket's far end must not be returned).
        for w0 in [2.1, 1e-3, 123.0] {
            let end = integrate(|_| -7.0, [0.0, w0], 1e3, 1.0).unwrap();
            let End::Zero { after, angle } = end else {
                panic!("{end:?}")
            };
            assert!(
                (after - w0 / 7.0).abs() < 1e-15 * (1.0 + w0),
                "{w0}: {after}"
            );
            assert!(
                (angle - w0 * w0 / 14.0).abs() < 1e-13 * (1.0 + w0 * w0),
                "{w0}: {angle}"
            );
        }
    }

    #[test]
    fn constant_deceleration_stops_exactly_at_the_zero() {
        // ω' = −3 from 6: zero at t = 2, angle 6 · 2 − 3 · 4 / 2 = 6.
        let end = integrate(|_| -3.0, [1.0, 6.0], 5.0, 1.0).unwrap();
        let End::Zero { after, angle } = end else {
            panic!("{end:?}")
        };
        assert!((after - 2.0).abs() < 1e-14, "{after}");
        assert!((angle - 7.0).abs() < 1e-13, "{angle}");
    }
}
