//! Physics and integrator invariants of the dynamics core, each checked against something
//! the code cannot fake: static equilibrium, eigen-analysis, energy balance, convergence
//! order, chunk independence, event location, and the fixed ↔ time-varying limits.

use gearpair_core::modal::natural_modes;
use gearpair_core::{
    BacklashModel, Contact, InitialState, Outputs, Params, Simulator, StiffnessModel,
};
use rustfft::{FftPlanner, num_complex::Complex};
use std::f64::consts::PI;

fn rpm(n: f64) -> f64 {
    n * PI / 30.0
}

/// Constant stiffness, no transmission error: the linear-between-impacts configuration.
fn linear_params() -> Params {
    Params {
        design: gearpair_core::params::Design {
            stiffness_model: StiffnessModel::Constant,
            mesh_stiffness_mean: 1.8e8,
            transmission_error_amplitude: 0.0,
            ..Params::default().design
        },
        ..Params::default()
    }
}

/// A configuration that loses contact every mesh period (found by a speed scan).
fn impacting_params(model: BacklashModel) -> Params {
    Params {
        design: gearpair_core::params::Design {
            stiffness_model: StiffnessModel::Constant,
            mesh_stiffness_mean: 1.8e8,
            backlash_model: model,
            transmission_error_amplitude: 20e-6,
            ..Params::default().design
        },
        operating_point: gearpair_core::params::OperatingPoint {
            drive_torque: 5.0,
            pinion_speed: gearpair_core::units::rpm_to_rad_s(4000.0),
            ..Params::default().operating_point
        },
        ..Params::default()
    }
}

#[test]
fn static_equilibrium_from_rest() {
    for model in [BacklashModel::Fixed, BacklashModel::TimeVarying] {
        let mut p = linear_params();
        p.design.backlash_model = model;
        p.initial.initial_state = InitialState::Rest;
        let mut sim = Simulator::new(p.clone()).unwrap();
        // Bearing modes decay with ζ = 0.02 at ≈ 1.8 kHz: τ ≈ 4.4 ms; 0.4 s is 90 τ.
        sim.advance_to(0.4).unwrap();
        let o = sim.outputs();
        let g = &sim.model().geom;
        let force = p.operating_point.drive_torque / g.r_bp;
        assert_eq!(o.contact, Contact::Drive);
        assert!(
            ((o.mesh_force - force) / force).abs() < 1e-6,
            "{model:?}: F = {} vs T/r_bp = {force}",
            o.mesh_force
        );
        let k = p.design.mesh_stiffness_mean;
        let expected_dte = o.backlash + force / k;
        assert!(
            (o.dte - expected_dte).abs() < 1e-6 * force / k,
            "{model:?}: δ = {} vs b + F/k = {expected_dte}",
            o.dte
        );
        // Bearing deflections: the force components along ψ over the bearing stiffness.
        let (s, c) = o.line_of_action_angle.sin_cos();
        let kb = p.design.bearing_stiffness_pinion_x;
        for (value, expected, name) in [
            (o.x_p, -force * s / kb, "x_p"),
            (o.y_p, -force * c / kb, "y_p"),
            (o.x_g, force * s / kb, "x_g"),
            (o.y_g, force * c / kb, "y_g"),
        ] {
            assert!(
                ((value - expected) / expected).abs() < 1e-6,
                "{model:?}: {name} = {value} vs {expected}"
            );
        }
        if model == BacklashModel::TimeVarying {
            // The bearings push the centres apart by ≈ 2 F sin α / k_b: the backlash grows
            // by sin α Δa (to first order).
            let da = o.center_distance - g.a0;
            assert!(da > 0.0);
            let db = o.backlash - p.design.backlash_nominal;
            assert!(
                ((db - o.pressure_angle.sin() * da) / db).abs() < 1e-3,
                "Δb {db} Δa {da}"
            );
        }
    }
}

/// Peak frequency of a sampled signal: Hann window, FFT, parabolic interpolation of the
/// log magnitude around the largest bin.
fn peak_frequency(signal: &[f64], dt: f64) -> f64 {
    let n = signal.len();
    let mean = signal.iter().sum::<f64>() / n as f64;
    let mut buf: Vec<Complex<f64>> = signal
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let w = 0.5 - 0.5 * (2.0 * PI * i as f64 / (n - 1) as f64).cos();
            Complex::new((v - mean) * w, 0.0)
        })
        .collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let mag: Vec<f64> = buf[..n / 2]
        .iter()
        .map(|c| c.norm().max(1e-300).ln())
        .collect();
    let k = (1..n / 2 - 1)
        .max_by(|&a, &b| mag[a].total_cmp(&mag[b]))
        .unwrap();
    let (a, b, c) = (mag[k - 1], mag[k], mag[k + 1]);
    let shift = 0.5 * (a - c) / (a - 2.0 * b + c);
    (k as f64 + shift) / (n as f64 * dt)
}

#[test]
fn free_vibration_frequencies_match_the_eigen_analysis() {
    // For each backlash model its own linearisation: the paper's time-varying form gives
    // 1899.9 / 2200.8 / 2849.6 / 3352.0 / 8966.3 Hz at the defaults, against 1930 / 2201 /
    // 2871 / 3352 / 8759 Hz for fixed backlash (modes 1, 3 and 5 differ by 0.8–2.4 %, far
    // beyond the tolerance below).
    for model in [
        BacklashModel::Fixed,
        BacklashModel::TimeVarying,
        BacklashModel::TimeVaryingConsistent,
    ] {
        // Tight tolerances: the test is about the model's frequencies, and the perturbation
        // is small (contact must be kept), so integration noise must stay far below it.
        let mut p = linear_params();
        p.design.backlash_model = model;
        p.design.mesh_damping_ratio = 0.0;
        p.design.bearing_damping_ratio = 0.0;
        p.solver.rel_tol = 1e-10;
        p.solver.abs_tol = 1e-16;
        let base = Simulator::new(p).unwrap();
        let modes = natural_modes(base.model());
        assert_eq!(modes.len(), 5, "6 DOF minus the rigid-body rotation");
        for mode in &modes {
            let mut sim = base.clone();
            // Perturb along the mode shape by 0.05 µm of mesh deflection: contact is kept.
            let g = &sim.model().geom;
            let s = mode.shape;
            let (sa, ca) = g.alpha0.sin_cos();
            let mesh_part = (s[0] - s[3]) * sa + (s[1] - s[4]) * ca + g.r_bp * s[2] - g.r_bg * s[5];
            let bearing_part = s[0].abs().max(s[1].abs()).max(s[3].abs()).max(s[4].abs());
            let scale = 5e-8 / mesh_part.abs().max(bearing_part);
            let mut q = [0.0; 12];
            q[..6].copy_from_slice(&sim.state()[..6]);
            for i in 0..6 {
                q[i] += scale * s[i];
            }
            sim.set_state(&q).unwrap();
            let dt = 1.0 / 50_000.0;
            let n = 16_384;
            let eq = sim.state();
            // Modal coordinate: projection of the displacement on the mode shape.
            let signal: Vec<f64> = (1..=n)
                .map(|i| {
                    sim.advance_to(i as f64 * dt).unwrap();
                    let y = sim.state();
                    (0..6).map(|j| (y[j] - eq[j]) * s[j]).sum::<f64>()
                })
                .collect();
            assert_eq!(sim.outputs().contact_losses, 0);
            let f = peak_frequency(&signal, dt);
            let rel = (f - mode.frequency_hz).abs() / mode.frequency_hz;
            assert!(
                rel < 0.002,
                "{model:?}: FFT {f:.2} Hz vs eigen {:.2} Hz",
                mode.frequency_hz
            );
        }
    }
}

#[test]
fn the_linearisation_is_the_jacobian_of_the_equations_of_motion() {
    // Central differences of the right-hand side the integrator uses, at the static
    // equilibrium the linearisation is taken about, against −M⁻¹K and −M⁻¹C.
    for (model, locked) in [
        (BacklashModel::Fixed, false),
        (BacklashModel::TimeVarying, false),
        (BacklashModel::TimeVaryingConsistent, false),
        (BacklashModel::TimeVarying, true),
    ] {
        let mut p = linear_params();
        p.design.backlash_model = model;
        p.design.bearings_locked = locked;
        let sim = Simulator::new(p.clone()).unwrap();
        let m = sim.model();
        let lin = gearpair_core::modal::linearise(m);
        let seg = gearpair_core::model::Segment {
            t0: 0.0,
            phase0: 0.0,
            zone_end: 1.0,
            zone_start: 0.0,
            angle0: 0.0,
            mesh_freq: 0.0,
            speed: 0.0,
            drive_torque: p.operating_point.drive_torque,
            load_torque: m.default_load_torque(),
        };
        let mut y = [0.0; gearpair_core::model::N_STATE];
        y[..6].copy_from_slice(&lin.equilibrium);
        let at_rest = m.rhs(0.0, &y, &seg, lin.contact);
        let force = p.operating_point.drive_torque / m.geom.r_bp;
        // A static equilibrium: the forces balance (to their rounding).
        for (i, a) in at_rest.iter().enumerate().take(12).skip(6) {
            let residual = a * lin.mass[(i - 6, i - 6)];
            assert!(
                residual.abs() < 1e-9 * force,
                "{model:?}: {residual} N at {i}"
            );
        }
        let lever = [1.0, 1.0, m.geom.r_bp, 1.0, 1.0, m.geom.r_bg];
        let dofs: Vec<usize> = if locked { vec![2, 5] } else { (0..6).collect() };
        for (block, matrix) in [(0, &lin.stiffness), (6, &lin.damping)] {
            for &j in &dofs {
                // 1 nm (or 1 nm at the base circle) and 1 nm/s.
                let h = 1e-9 / lever[j];
                let (mut plus, mut minus) = (y, y);
                plus[block + j] += h;
                minus[block + j] -= h;
                let (ap, am) = (
                    m.rhs(0.0, &plus, &seg, lin.contact),
                    m.rhs(0.0, &minus, &seg, lin.contact),
                );
                for &i in &dofs {
                    let fd = (ap[6 + i] - am[6 + i]) / (2.0 * h);
                    let linear = -matrix[(i, j)] / lin.mass[(i, i)];
                    let row_scale = dofs
                        .iter()
                        .map(|&c| (matrix[(i, c)] / lin.mass[(i, i)]).abs())
                        .fold(0.0, f64::max);
                    assert!(
                        (fd - linear).abs() <= 1e-6 * row_scale,
                        "{model:?} locked {locked}: d a_{i} / d y_{} = {fd} (differences) vs {linear} (linearisation)",
                        block + j
                    );
                }
            }
        }
        // The paper's form acts along the fixed projection ψ while its force grows with
        // ∂(δ − b_t)/∂q: its stiffness is not symmetric; the other two derive from an energy.
        // (Over the degrees of freedom that move: with locked bearings the torsional block.)
        let k = &lin.stiffness;
        let pairs = || dofs.iter().flat_map(|&r| dofs.iter().map(move |&c| (r, c)));
        let asymmetry = pairs()
            .map(|(r, c)| (k[(r, c)] - k[(c, r)]).abs())
            .fold(0.0, f64::max);
        let scale = pairs().map(|(r, c)| k[(r, c)].abs()).fold(0.0, f64::max);
        if model == BacklashModel::TimeVarying && !locked {
            assert!(asymmetry > 0.1 * scale, "{model:?}: {asymmetry} of {scale}");
        } else {
            assert!(
                asymmetry < 1e-9 * scale,
                "{model:?}: {asymmetry} of {scale}"
            );
        }
    }
}

/// Work of the torques minus dissipated energy, against the change of kinetic plus elastic
/// energy, at tolerance `rel_tol` (abs_tol scaled with it), for backlash model `model` and
/// mesh damping ratio `mesh_damping`.
fn energy_imbalance(model: BacklashModel, mesh_damping: f64, rel_tol: f64) -> (f64, f64, u64) {
    // Starting at rest in the middle of the backlash, the torques close the gap and the
    // teeth impact and rebound many times.
    let mut p = linear_params();
    p.design.backlash_model = model;
    p.design.mesh_damping_ratio = mesh_damping;
    p.initial.initial_state = InitialState::Rest;
    p.operating_point.drive_torque = 20.0;
    p.solver.rel_tol = rel_tol;
    p.solver.abs_tol = rel_tol * 1e-6;
    let mut sim = Simulator::new(p).unwrap();
    let e0 = sim.outputs().energy_kinetic + sim.outputs().energy_elastic;
    sim.advance_to(0.05).unwrap();
    let o = sim.outputs();
    let e1 = o.energy_kinetic + o.energy_elastic;
    let balance = (e1 - e0) - (o.work_torques - o.energy_dissipated);
    let scale = o.work_torques.abs().max(o.energy_dissipated);
    (balance, scale, o.contact_losses)
}

#[test]
fn energy_balance_over_a_run_with_impacts() {
    // Fixed backlash (light mesh damping), and the consistent variant, whose radial force
    // derives from the same elastic energy ½ k_m (|δ| − b_t(a))² (docs/model.md §6). Its
    // radial part takes |F_m|, so the run is without mesh damping, which could reverse F_m
    // inside contact (bearing damping stays); 50 elastic rebounds.
    for (model, mesh_damping) in [
        (BacklashModel::Fixed, 0.02),
        (BacklashModel::TimeVaryingConsistent, 0.0),
    ] {
        let (coarse, scale, losses) = energy_imbalance(model, mesh_damping, 1e-9);
        assert!(losses >= 5, "{model:?}: expected rebounds, got {losses}");
        assert!(
            coarse.abs() < 1e-6 * scale,
            "{model:?}: imbalance {coarse} J of {scale} J"
        );
        // The imbalance is integration error: it shrinks with the tolerance.
        let (fine, _, _) = energy_imbalance(model, mesh_damping, 1e-11);
        assert!(
            fine.abs() < coarse.abs() / 20.0,
            "{model:?}: {fine} vs {coarse}"
        );
    }
}

#[test]
fn the_paper_form_force_law_is_not_conservative() {
    // The same run in the paper's time-varying form, without mesh damping: the mesh force
    // grows with ∂(δ − b_t)/∂q but acts along the fixed projection ψ, so it does work that
    // no elastic energy accounts for, with constant stiffness and no transmission error
    // (measured: 10 % of the torques' work). The imbalance is a property of the model: it
    // stays as the tolerance tightens, far above the integration error of the consistent
    // variant in the same run.
    let (coarse, scale, losses) = energy_imbalance(BacklashModel::TimeVarying, 0.0, 1e-9);
    let (fine, _, _) = energy_imbalance(BacklashModel::TimeVarying, 0.0, 1e-11);
    let (consistent, _, _) = energy_imbalance(BacklashModel::TimeVaryingConsistent, 0.0, 1e-9);
    assert!(losses >= 5, "expected rebounds, got {losses}");
    assert!(
        fine.abs() > 1e-2 * scale && fine.abs() > 1e4 * consistent.abs(),
        "imbalance {fine} J of {scale} J (consistent variant: {consistent} J)"
    );
    assert!(
        (fine - coarse).abs() < 1e-3 * fine.abs(),
        "converged, not integration error: {coarse} J vs {fine} J"
    );
}

fn dte_at(p: &Params, t: f64) -> f64 {
    let mut sim = Simulator::new(p.clone()).unwrap();
    sim.advance_to(t).unwrap();
    sim.outputs().dte
}

#[test]
fn fixed_step_convergence_is_fifth_order() {
    // Free vibration of all five modes in permanent contact (smooth): the global error of
    // the Dormand–Prince 5(4) solution must fall as h⁵.
    let mut p = linear_params();
    p.design.mesh_damping_ratio = 0.0;
    p.design.bearing_damping_ratio = 0.0;
    let run = |h: f64| {
        let mut sim = Simulator::new(Params {
            solver: gearpair_core::params::SolverSettings {
                fixed_step: h,
                ..p.clone().solver
            },
            ..p.clone()
        })
        .unwrap();
        let mut q = [0.0; 12];
        q[..6].copy_from_slice(&sim.state()[..6]);
        (q[6], q[8], q[10]) = (1e-3, 0.01, -1e-3);
        sim.set_state(&q).unwrap();
        sim.advance_to(0.004).unwrap();
        assert_eq!(sim.outputs().contact_losses, 0);
        sim.outputs().dte
    };
    let reference = run(1.25e-7);
    let hs = [4e-6, 2e-6, 1e-6];
    let errors: Vec<f64> = hs.iter().map(|&h| (run(h) - reference).abs()).collect();
    for w in errors.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!(
            (4.5..5.5).contains(&order),
            "observed order {order}, errors {errors:?}"
        );
    }
}

#[test]
fn tightening_the_tolerance_converges() {
    // A short horizon (≈ 7 mesh periods with impacts): over long runs an impacting
    // trajectory is sensitive to its initial errors and the comparison measures that instead.
    let p = impacting_params(BacklashModel::TimeVarying);
    let t_end = 0.005;
    let with_tol = |r: f64| Params {
        solver: gearpair_core::params::SolverSettings {
            rel_tol: r,
            abs_tol: r * 1e-4,
            ..p.clone().solver
        },
        ..p.clone()
    };
    let reference = dte_at(&with_tol(1e-12), t_end);
    let tols = [1e-5, 1e-7, 1e-9];
    let errors: Vec<f64> = tols
        .iter()
        .map(|&r| (dte_at(&with_tol(r), t_end) - reference).abs())
        .collect();
    // Error per unit tolerance should not grow, and each 100× tightening should gain at
    // least 30× (an error-per-step controller of a 5th-order method gives about 100×).
    for w in errors.windows(2) {
        assert!(w[0] / w[1].max(1e-16) > 30.0, "errors {errors:?}");
    }
    assert!(
        errors[0] < 1e-3 * p.design.backlash_nominal,
        "default-ish tolerance error {}",
        errors[0]
    );
}

#[test]
fn chunking_does_not_change_the_trajectory() {
    let p = impacting_params(BacklashModel::TimeVarying);
    let t_end = 0.02;
    let mut one = Simulator::new(p.clone()).unwrap();
    one.advance_to(t_end).unwrap();
    let mut many = Simulator::new(p).unwrap();
    let n = 10_000;
    let mut losses_inside = 0;
    for i in 1..=n {
        let before = many.outputs().contact_losses;
        many.advance_to(t_end * i as f64 / n as f64).unwrap();
        losses_inside += (many.outputs().contact_losses > before) as u32;
    }
    assert!(
        losses_inside > 10,
        "the run must lose contact inside chunks"
    );
    let (a, b) = (one.outputs(), many.outputs());
    assert_eq!(a.contact_losses, b.contact_losses);
    let ya = one.state();
    let yb = many.state();
    for i in 0..12 {
        let scale = ya[i].abs().max(1e-12);
        assert!(
            ((ya[i] - yb[i]) / scale).abs() < 1e-9,
            "component {i}: {} vs {}",
            ya[i],
            yb[i]
        );
    }
}

#[test]
fn located_switches_agree_with_bisection_on_a_fine_run() {
    let mut p = impacting_params(BacklashModel::Fixed);
    p.solver.rel_tol = 1e-8;
    p.solver.abs_tol = 1e-12;
    let mut sim = Simulator::new(p.clone()).unwrap();
    sim.record_switches(true);
    sim.advance_to(0.01).unwrap();
    let switches = sim.take_switches();
    assert!(switches.len() > 20, "{} switches", switches.len());
    // Reference: a 1000× tighter run; find each switch by bisection on the sign of
    // δ − b in its outputs, starting from a bracket of ±2 µs around the located time.
    let mut fine = p.clone();
    fine.solver.rel_tol = p.solver.rel_tol * 1e-3;
    fine.solver.abs_tol = p.solver.abs_tol * 1e-3;
    let mut reference = Simulator::new(fine).unwrap();
    for ev in switches.iter().take(20) {
        let g = |sim: &Simulator, t: f64| {
            let mut s = sim.clone();
            s.advance_to(t).unwrap();
            let o = s.outputs();
            match (ev.from, ev.to) {
                (_, Contact::Back) | (Contact::Back, _) => o.dte + o.backlash,
                _ => o.dte - o.backlash,
            }
        };
        let (mut lo, mut hi) = (ev.time - 2e-6, ev.time + 2e-6);
        reference.advance_to(lo).unwrap();
        let g_lo = g(&reference, lo);
        assert!(
            g_lo * g(&reference, hi) < 0.0,
            "no sign change around {}",
            ev.time
        );
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if g(&reference, mid) * g_lo > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        // Agreement to 1e-9 s (1e-6 of a mesh period): the located run's own trajectory
        // error, not the event locator (which resolves 1e-12 s), sets this.
        assert!(
            (ev.time - 0.5 * (lo + hi)).abs() < 1e-9,
            "located {} vs bisection {}",
            ev.time,
            0.5 * (lo + hi)
        );
    }
}

#[test]
fn fixed_and_time_varying_agree_when_the_centre_distance_cannot_change() {
    let run = |model: BacklashModel, locked: bool| {
        let mut p = impacting_params(model);
        p.design.bearings_locked = locked;
        let mut sim = Simulator::new(p).unwrap();
        let mut dte = Vec::new();
        for i in 1..=400 {
            sim.advance_to(i as f64 * 5e-5).unwrap();
            dte.push(sim.outputs().dte);
        }
        (dte, sim.outputs())
    };
    let (fixed, of) = run(BacklashModel::Fixed, true);
    let (tv, ot) = run(BacklashModel::TimeVarying, true);
    assert!(of.contact_losses > 0);
    assert!(
        (ot.backlash - of.backlash).abs() < 1e-15,
        "{} vs {}",
        ot.backlash,
        of.backlash
    );
    for (a, b) in fixed.iter().zip(&tv) {
        // Equal up to rounding (ψ comes from different formulas), which the impacts amplify
        // over the run: far below the > 1e-8 m separation with free bearings below.
        assert!((a - b).abs() < 1e-7 * a.abs(), "{a} vs {b}");
    }
    // Free bearings: the centre distance moves and the two models part.
    let (fixed, _) = run(BacklashModel::Fixed, false);
    let (tv, ot) = run(BacklashModel::TimeVarying, false);
    let max_diff = fixed
        .iter()
        .zip(&tv)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(max_diff > 1e-8, "max |Δδ| = {max_diff}");
    assert!((ot.backlash - 1e-4).abs() > 1e-8, "b_t = {}", ot.backlash);
}

#[test]
fn state_serialisation_round_trips_and_rejects_bad_buffers() {
    let p = impacting_params(BacklashModel::TimeVarying);
    let mut sim = Simulator::new(p.clone()).unwrap();
    sim.advance_to(0.003).unwrap();
    let saved = sim.serialize_state();
    sim.advance_to(0.006).unwrap();
    let first = sim.outputs();
    sim.restore_state(&saved).unwrap();
    assert_eq!(sim.time(), 0.003);
    sim.advance_to(0.006).unwrap();
    assert_eq!(
        sim.outputs(),
        first,
        "restore → advance must repeat bit for bit"
    );

    let mut other = Simulator::new(p.clone()).unwrap();
    other.restore_state(&saved).unwrap();
    other.advance_to(0.006).unwrap();
    assert_eq!(other.outputs(), first);

    let before = sim.outputs();
    assert!(sim.restore_state(&saved[..saved.len() - 1]).is_err());
    let mut flipped = saved.clone();
    flipped[100] ^= 0x10;
    assert!(sim.restore_state(&flipped).is_err());
    let mut wrong_version = saved.clone();
    wrong_version[4] = 99;
    assert!(sim.restore_state(&wrong_version).is_err());
    let mut different = Simulator::new(Params {
        design: gearpair_core::params::Design {
            backlash_nominal: 5e-5,
            ..p.design
        },
        ..p
    })
    .unwrap();
    assert_eq!(
        different.restore_state(&saved),
        Err(gearpair_core::StateError::OtherParameters)
    );
    assert_eq!(
        sim.outputs(),
        before,
        "a rejected buffer leaves the state unchanged"
    );
}

#[test]
fn inputs_are_validated_and_speed_changes_keep_the_phase_continuous() {
    let mut sim = Simulator::new(Params::default()).unwrap();
    assert!(sim.set_inputs(f64::NAN, 10.0, 15.0).is_err());
    assert!(sim.set_inputs(-1.0, 10.0, 15.0).is_err());
    assert!(sim.set_inputs(100.0, f64::INFINITY, 15.0).is_err());
    assert!(sim.advance_to(f64::NAN).is_err());
    sim.advance_to(0.001).unwrap();
    assert!(sim.advance_to(0.0005).is_err());
    let phase = sim.outputs().mesh_phase;
    let inputs = sim.inputs();
    sim.set_inputs(rpm(3000.0), inputs.drive_torque, inputs.load_torque)
        .unwrap();
    assert_eq!(sim.outputs().mesh_phase, phase);
    let dt = 1e-5;
    sim.advance_to(0.001 + dt).unwrap();
    let expected = (phase + 27.0 * rpm(3000.0) / (2.0 * PI) * dt).fract();
    assert!((sim.outputs().mesh_phase - expected).abs() < 1e-9);
}

#[test]
fn inputs_changed_exactly_on_mesh_period_boundaries_do_not_stall_the_integrator() {
    // A restart a rounding error before a zone boundary leaves a zone a fraction of a
    // femtosecond long; it must be skipped, not end in a step underflow.
    let mut sim = Simulator::new(Params::default()).unwrap();
    let speeds = [rpm(1500.0), rpm(2500.0), rpm(1200.0)];
    let mut t = 0.0;
    for k in 0..300 {
        let speed = speeds[k % 3];
        let inputs = sim.inputs();
        sim.set_inputs(speed, inputs.drive_torque, inputs.load_torque)
            .unwrap();
        t += 2.0 * PI / (27.0 * speed); // exactly one mesh period at this speed
        sim.advance_to(t).unwrap();
    }
    assert!(sim.outputs().mesh_force.is_finite());
}

#[test]
fn contact_state_always_matches_the_transmission_error() {
    // Regression: a drive-flank loss located exactly on the boundary (δ − b = 0 to the
    // last bit) once hid the re-contact that followed, and the bodies drifted apart.
    // 4157.9 rpm with the defaults reproduced it (found by a bifurcation sweep).
    let mut p = Params::default();
    p.operating_point.pinion_speed = gearpair_core::units::rpm_to_rad_s(4157.894736842105);
    let mut sim = Simulator::new(p).unwrap();
    for i in 1..=40_000 {
        sim.advance_to(i as f64 * 1e-6).unwrap();
        let o = sim.outputs();
        let implied = Contact::classify(o.dte, o.backlash);
        assert!(
            implied == o.contact || (o.dte.abs() - o.backlash).abs() < 1e-12,
            "t = {}: contact {:?} but δ = {}, b = {}",
            o.time,
            o.contact,
            o.dte,
            o.backlash
        );
    }
    assert!(sim.outputs().contact_losses > 10);
}

#[test]
fn a_restart_within_rounding_of_a_zone_end_does_not_panic() {
    // Found by the FMU fuzz driver: a speed change whose restart phase lies within the
    // 1e-12 margin of a zone end once made the stiffness phase clamp panic (min > max).
    let mut sim = Simulator::new(Params {
        design: gearpair_core::params::Design {
            teeth_pinion: 10_000,
            ..Params::default().design
        },
        ..Params::default()
    })
    .unwrap();
    let inputs = sim.inputs();
    sim.set_inputs(inputs.speed, inputs.drive_torque, inputs.load_torque)
        .unwrap();
    sim.advance_to(0.00045599999999999997).unwrap();
    sim.set_inputs(235.61944901923448, 10.0, 15.185185185185185)
        .unwrap();
    sim.advance_to(0.0005).unwrap();
    assert!(sim.outputs().mesh_force.is_finite());
}

/// How far (m) the reported contact state is from what δ and b_t imply (≤ 0 when they
/// agree): a missed or late switch shows as a positive value.
fn contact_violation(o: &Outputs) -> f64 {
    match o.contact {
        Contact::Drive => o.backlash - o.dte,
        Contact::Back => o.dte + o.backlash,
        Contact::Separated => o.dte.abs() - o.backlash,
    }
}

#[test]
fn grazing_separations_between_the_switch_samples_are_found() {
    // At 4463.44 rpm with time-varying backlash the steady orbit grazes: once per mesh
    // period δ − b_t dips a few nm below zero for less than the spacing of the switch
    // samples. The signs of the samples alone missed two dips in three (0.33 losses per
    // period, and the contact state disagreed with δ by up to 3 nm at 67 of 10,000 output
    // points); a run 1000× tighter finds exactly one loss per period.
    let mut p = Params::default();
    p.operating_point.pinion_speed = gearpair_core::units::rpm_to_rad_s(4463.439065108514);
    p.design.backlash_model = BacklashModel::TimeVarying;
    let abs_tol = p.solver.abs_tol;
    let mesh_period = 2.0 * std::f64::consts::PI
        / (p.operating_point.pinion_speed * p.design.teeth_pinion as f64);
    let mut sim = Simulator::new(p).unwrap();
    sim.advance_to(300.0 * mesh_period).unwrap();
    let losses0 = sim.outputs().contact_losses;
    let t_rec = sim.time();
    let (periods, per_period) = (100, 100);
    let mut mismatches = 0;
    for i in 1..=periods * per_period {
        sim.advance_to(t_rec + i as f64 * mesh_period / per_period as f64)
            .unwrap();
        if contact_violation(&sim.outputs()) > abs_tol {
            mismatches += 1;
        }
    }
    let losses = (sim.outputs().contact_losses - losses0) as f64 / periods as f64;
    assert_eq!(mismatches, 0, "contact state disagrees with δ and b_t");
    assert!(
        (0.9..=1.25).contains(&losses),
        "{losses} contact losses per period (1 in a run 1000× tighter)"
    );
}

#[test]
fn loose_tolerances_resolve_the_transient_of_a_stiffness_jump() {
    // Each jump of the mesh stiffness rings the stiff, heavily damped mesh mode. At loose
    // tolerances the steps sit at the cap, where the embedded error estimate misjudges that
    // transient; the first step of a zone after a jump is kept short so the DTE stays well
    // within the tolerance. Default model (potential-energy stiffness, jumps at both zone
    // ends), time-varying backlash, 1500 rpm, teeth in contact throughout. The cap is pinned
    // at 0.35 of the shortest natural period (|hλ| ≈ 2.2 for the stiff mode), so that the
    // test measures the short first step alone.
    let mut base = Params::default();
    base.design.backlash_model = BacklashModel::TimeVarying;
    let f_high = natural_modes(Simulator::new(base.clone()).unwrap().model())
        .last()
        .unwrap()
        .frequency_hz;
    base.solver.max_step = 0.35 / f_high;
    let abs_tol = 1e-7;
    let sample = |rel_tol: f64, abs_tol: f64| {
        let mut sim = Simulator::new(Params {
            solver: gearpair_core::params::SolverSettings {
                rel_tol,
                abs_tol,
                ..base.clone().solver
            },
            ..base.clone()
        })
        .unwrap();
        (1..=400)
            .map(|i| {
                sim.advance_to(i as f64 * 1e-4).unwrap();
                sim.outputs().dte
            })
            .collect::<Vec<f64>>()
    };
    let loose = sample(1e3 * abs_tol, abs_tol);
    let tight = sample(1.0 * abs_tol, 1e-3 * abs_tol);
    let err = loose
        .iter()
        .zip(&tight)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    // Without the short first step (now where the post-jump ramp starts) the error was
    // 7.8e-8 m here (0.78 abs_tol).
    assert!(
        err < 0.5 * abs_tol,
        "max DTE error {err:e} m at abs_tol {abs_tol:e} m"
    );
}

#[test]
fn no_contact_switch_is_missed_across_impacting_speeds() {
    // One switch sample per step (its end) plus the Hermite dip check: at every output
    // point the contact state must agree with δ and b_t. Large transmission error and light
    // mesh damping, so that most speeds separate, many of them chaotically; 48 runs of 60
    // mesh periods, 50 output points per period. With the dip check switched off, 3 points
    // disagree (fixed 5781 rpm, time-varying 5103 rpm).
    let mut mismatches = Vec::new();
    for model in [BacklashModel::Fixed, BacklashModel::TimeVarying] {
        for k in 0..24 {
            let mut p = Params::default();
            p.operating_point.pinion_speed =
                gearpair_core::units::rpm_to_rad_s(807.3 + 5200.0 * k as f64 / 23.0);
            p.design.backlash_model = model;
            p.design.transmission_error_amplitude = 6e-5;
            p.design.mesh_damping_ratio = 0.05;
            let mesh_period = 2.0 * std::f64::consts::PI
                / (p.operating_point.pinion_speed * p.design.teeth_pinion as f64);
            let abs_tol = p.solver.abs_tol;
            let mut sim = Simulator::new(p).unwrap();
            sim.advance_to(50.0 * mesh_period).unwrap();
            let t0 = sim.time();
            for i in 1..=60 * 50 {
                sim.advance_to(t0 + i as f64 * mesh_period / 50.0).unwrap();
                let o = sim.outputs();
                let violation = contact_violation(&o);
                if violation > abs_tol {
                    mismatches.push((model, o.time, violation));
                }
            }
        }
    }
    assert!(
        mismatches.is_empty(),
        "contact state disagrees: {mismatches:?}"
    );
}

#[test]
fn the_automatic_step_cap_follows_the_damping_of_the_stiffest_mode() {
    // Per stiffness zone, the cap keeps Dormand–Prince stable (with margin) on every
    // linearised mode at the zone's largest mesh stiffness, is raised above 0.35 of the
    // zone's shortest period only for a damped mesh, and never beyond 0.45.
    let caps = |zeta: f64| {
        let sim = Simulator::new(Params {
            design: gearpair_core::params::Design {
                mesh_damping_ratio: zeta,
                ..Params::default().design
            },
            ..Params::default()
        })
        .unwrap();
        let model = sim.model();
        let opts = *sim.solver_options();
        let zones = model.stiffness.zones();
        assert_eq!(zones.len(), 2, "double- and single-contact zones");
        let per_zone: Vec<_> = zones
            .iter()
            .enumerate()
            .map(|(i, &zone)| {
                let k = model.stiffness.zone_max(zone);
                let f_high = gearpair_core::modal::natural_modes_at(model, k)
                    .last()
                    .unwrap()
                    .frequency_hz;
                let eigenvalues = gearpair_core::modal::damped_eigenvalues(model, k).unwrap();
                (
                    opts.zone_max_step[i],
                    opts.zone_max_step[i] * f_high,
                    eigenvalues,
                )
            })
            .collect();
        let largest = per_zone.iter().map(|z| z.0).fold(0.0, f64::max);
        assert_eq!(opts.max_step, largest);
        per_zone
    };
    let default = caps(0.25);
    for (h, periods, eigenvalues) in &default {
        assert!(*periods > 0.40 && *periods <= 0.45 + 1e-12, "{periods}");
        // Every mode stays inside the stability region at the cap, with the 10 % margin.
        assert!(gearpair_core::solver::stable_step(eigenvalues) >= h / 0.9 * (1.0 - 1e-12));
    }
    // The double-contact zone holds the stiffest mesh: its heavily damped mesh mode,
    // ζ ≈ 0.29 at k_max, is the fastest of all.
    let stiffest = default[0]
        .2
        .iter()
        .max_by(|a, b| a.norm().total_cmp(&b.norm()))
        .unwrap();
    let zeta = -stiffest.re / stiffest.norm();
    assert!((zeta - 0.29).abs() < 0.02, "ζ = {zeta}");
    // The single-contact zone's softer mesh allows ≈ 25 % longer steps.
    let ratio = default[1].0 / default[0].0;
    assert!(ratio > 1.15 && ratio < 1.4, "{ratio}");
    // A lightly damped mesh keeps the base cap; the error control handles the rest.
    for (_, periods, _) in caps(0.01) {
        assert!((periods - 0.35).abs() < 1e-12, "{periods}");
    }
    // A given max_step holds in every zone.
    let given = Simulator::new(Params {
        solver: gearpair_core::params::SolverSettings {
            max_step: 3e-5,
            ..Params::default().solver
        },
        ..Params::default()
    })
    .unwrap();
    let opts = given.solver_options();
    assert_eq!((opts.max_step, opts.zone_max_step), (3e-5, [3e-5; 2]));
}

mod retune;
mod torque_driven;
