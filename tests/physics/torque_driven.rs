//! The torque-driven mode (`drive_mode = torque`): free shaft rotations whose mesh phase
//! follows the pinion angle, checked against the speed-driven model, energy, momentum and
//! the rigid-body motion.

use super::{impacting_params, linear_params, rpm};
use gearpair_core::{BacklashModel, DriveMode, InitialState, Params, Simulator};

fn torque_driven(mut p: Params) -> Params {
    p.design.drive_mode = DriveMode::Torque;
    p
}

/// DTE samples of a speed-driven run and of a torque-driven one whose pinion is held on the
/// nominal rotation θ_ref = θ(0) + Ω t by a stiff PID position controller updated every
/// `dt`, T_p = T_0 + K_a (θ_ref − θ_p) + K_d (Ω − ω_p) + K_i ∫ (θ_ref − θ_p) dt: it holds
/// the angle, so the mesh phase runs as in the speed-driven model.
fn held_and_driven(
    speed_rpm: f64,
    transmission_error: f64,
    duration: f64,
    dt: f64,
) -> (Vec<f64>, Vec<f64>, f64, u64) {
    let mut p = Params::default();
    p.operating_point.pinion_speed = rpm(speed_rpm);
    p.design.transmission_error_amplitude = transmission_error;
    let mut driven = Simulator::new(p.clone()).unwrap();
    let mut held = Simulator::new(torque_driven(p.clone())).unwrap();
    let omega = p.operating_point.pinion_speed;
    let t0 = p.operating_point.drive_torque;
    let load = held.inputs().load_torque;
    // Loop bandwidth 200 rad/s against the rigid-body inertia: over a decade below the
    // mesh frequency (4,240 rad/s at 1500 rpm), so the controller holds the rotation
    // without touching the mesh vibration.
    let m = held.model();
    let ratio = m.geom.r_bp / m.geom.r_bg;
    let rigid_inertia = m.inertia_p + m.inertia_g * ratio * ratio;
    let w_c: f64 = 200.0;
    let (k_a, k_d, k_i) = (
        rigid_inertia * w_c * w_c,
        1.4 * rigid_inertia * w_c,
        rigid_inertia * w_c * w_c * w_c / 5.0,
    );
    // The controller sees only the rigid-body rotation Θ = (I_p θ_p + I_g ρ θ_g) / (I_p +
    // I_g ρ²), ρ = r_bp / r_bg, to which the mesh vibration (zero torsional momentum)
    // contributes nothing: feeding the vibration back would change it.
    let (ip, ig) = (m.inertia_p, m.inertia_g);
    let rigid = move |o: &gearpair_core::Outputs| {
        (
            (ip * o.pinion_shaft_angle + ig * ratio * o.gear_shaft_angle) / rigid_inertia,
            (ip * o.pinion_shaft_speed + ig * ratio * o.gear_shaft_speed) / rigid_inertia,
        )
    };
    let angle0 = rigid(&held.outputs()).0;
    let mut integral = 0.0;
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let steps = (duration / dt).round() as usize;
    for i in 1..=steps {
        let o = held.outputs();
        let (angle, speed) = rigid(&o);
        let error = angle0 + omega * o.time - angle;
        integral += error * dt;
        let torque = t0 + k_a * error + k_d * (omega - speed) + k_i * integral;
        held.set_inputs(omega, torque, load).unwrap();
        let t = i as f64 * dt;
        held.advance_to(t).unwrap();
        driven.advance_to(t).unwrap();
        if t > 0.5 * duration {
            a.push(driven.outputs().dte);
            b.push(held.outputs().dte);
        }
    }
    let losses = held.outputs().contact_losses;
    assert_eq!(losses, driven.outputs().contact_losses, "{speed_rpm} rpm");
    (a, b, p.design.backlash_nominal, losses)
}

#[test]
fn a_held_speed_reproduces_the_speed_driven_model() {
    // (speed, transmission error, tolerance in b0, contact lost every period). Without
    // contact loss the two agree to 1e-3 b0. With it (4000 rpm, the default 10 µm) the
    // response amplifies what the speed-driven model leaves out: the transmission error's
    // reaction torque (e_a z_p / r_bp ≈ 0.9 % of the mesh torque) and the phase following
    // the pinion's twist; measured 8.0e-3 b0 (1.4e-3 b0 without the reaction torque).
    for (speed, ste, tolerance, impacting) in [
        (1500.0, 10e-6, 1e-3, false),
        (4000.0, 1e-6, 1e-3, false),
        (4000.0, 10e-6, 1.5e-2, true),
    ] {
        let (driven, held, b0, losses) = held_and_driven(speed, ste, 0.2, 1e-4);
        assert_eq!(
            losses > 100,
            impacting,
            "{speed} rpm, e_a {ste}: {losses} losses"
        );
        let worst = driven
            .iter()
            .zip(&held)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        let swing = driven.iter().copied().fold(f64::MIN, f64::max)
            - driven.iter().copied().fold(f64::MAX, f64::min);
        assert!(
            swing > 1e-7,
            "{speed} rpm: the DTE should vibrate ({swing} m)"
        );
        assert!(
            worst < tolerance * b0,
            "{speed} rpm, e_a {ste}: DTE differs by {:.2e} b0 (> {tolerance:e}); swing {swing:e} m",
            worst / b0
        );
    }
}

#[test]
fn work_of_the_torques_equals_the_change_of_energy_through_contact_losses() {
    // Constant stiffness, no damping, fixed backlash: conservative but for the torques. The
    // transmission error moves with the pinion angle, so it is part of the elastic energy,
    // and its 20 µm make the teeth lose contact.
    let energy = |rel_tol: f64| {
        let mut p = torque_driven(impacting_params(BacklashModel::Fixed));
        p.design.mesh_damping_ratio = 0.0;
        p.design.bearing_damping_ratio = 0.0;
        p.operating_point.load_torque = Some(0.0);
        p.solver.rel_tol = rel_tol;
        p.solver.abs_tol = rel_tol * 1e-6;
        let mut sim = Simulator::new(p).unwrap();
        let o = sim.outputs();
        let e0 = o.energy_kinetic + o.energy_elastic;
        sim.advance_to(0.05).unwrap();
        let o = sim.outputs();
        let change = o.energy_kinetic + o.energy_elastic - e0;
        assert_eq!(o.energy_dissipated, 0.0);
        (change - o.work_torques, o.work_torques, o.contact_losses)
    };
    let (coarse, work, losses) = energy(1e-9);
    assert!(losses >= 5, "expected contact losses, got {losses}");
    assert!(work > 1.0, "the drive torque should do work ({work} J)");
    assert!(
        coarse.abs() < 1e-8 * work,
        "imbalance {coarse:e} J of {work} J"
    );
    let (fine, _, _) = energy(1e-11);
    assert!(fine.abs() < coarse.abs() / 10.0, "{fine:e} vs {coarse:e}");
}

#[test]
fn a_free_wheeling_pair_keeps_its_angular_momentum() {
    // Loaded equilibrium, then both torques removed: the mesh springs back and the teeth
    // rattle through the backlash. Without transmission error the mesh's torques on the
    // shafts are F r_bp and F r_bg, so I_p ω_p / r_bp + I_g ω_g / r_bg cannot change.
    let mut p = torque_driven(linear_params());
    p.design.mesh_damping_ratio = 0.05;
    p.solver.rel_tol = 1e-10;
    p.solver.abs_tol = 1e-16;
    let mut sim = Simulator::new(p).unwrap();
    sim.set_inputs(sim.inputs().speed, 0.0, 0.0).unwrap();
    let m = sim.model().clone();
    let momentum = |sim: &Simulator| {
        let o = sim.outputs();
        m.inertia_p * o.pinion_shaft_speed / m.geom.r_bp
            + m.inertia_g * o.gear_shaft_speed / m.geom.r_bg
    };
    let l0 = momentum(&sim);
    let mut worst: f64 = 0.0;
    for i in 1..=200 {
        sim.advance_to(i as f64 * 1e-4).unwrap();
        worst = worst.max((momentum(&sim) - l0).abs());
    }
    let o = sim.outputs();
    assert!(o.contact_losses >= 1, "the teeth should separate");
    assert!(
        worst < 1e-11 * l0.abs(),
        "momentum drifts by {worst:e} of {l0}"
    );
}

#[test]
fn from_rest_the_pair_accelerates_as_a_rigid_body_and_the_phase_follows_the_pinion() {
    // Drive torque, no load: the mean acceleration is T_p / (I_p + I_g (r_bp / r_bg)²), the
    // vibration averaging out; the mesh phase is z_p θ_p / 2π (mod 1) all the way.
    let mut p = torque_driven(Params::default());
    p.operating_point.pinion_speed = 0.0;
    p.operating_point.load_torque = Some(0.0);
    p.initial.initial_state = InitialState::Equilibrium;
    let mut sim = Simulator::new(p.clone()).unwrap();
    let m = sim.model().clone();
    let ratio = m.geom.r_bp / m.geom.r_bg;
    let alpha = p.operating_point.drive_torque / (m.inertia_p + m.inertia_g * ratio * ratio);
    let phase0 = -(p.design.teeth_pinion as f64) * sim.outputs().pinion_shaft_angle
        / (2.0 * std::f64::consts::PI);
    let duration = 0.1;
    for i in 1..=100 {
        sim.advance_to(i as f64 * duration / 100.0).unwrap();
        let o = sim.outputs();
        let expected = phase0
            + (p.design.teeth_pinion as f64) * o.pinion_shaft_angle / (2.0 * std::f64::consts::PI);
        let diff = (o.mesh_phase - expected).rem_euclid(1.0);
        assert!(
            diff.min(1.0 - diff) < 1e-9,
            "t = {}: phase {} vs z_p θ_p / 2π = {expected}",
            o.time,
            o.mesh_phase
        );
    }
    let o = sim.outputs();
    let mean_alpha = o.pinion_shaft_speed / duration;
    assert!(
        (mean_alpha - alpha).abs() < 1e-2 * alpha,
        "mean acceleration {mean_alpha} vs rigid body {alpha} rad/s²"
    );
    // Through many mesh periods: ½ α t² z_p / 2π of them.
    assert!(
        o.pinion_shaft_angle * (p.design.teeth_pinion as f64) / (2.0 * std::f64::consts::PI) > 20.0
    );
}

#[test]
fn a_slow_run_up_jumps_where_the_continuation_sweep_does_and_shows_the_hysteresis() {
    // Lighter mesh damping (ξ_m = 0.1) than the default, where the jump into contact loss
    // has a hysteresis: the quasi-static continuation sweep (speed-driven, each speed from
    // the previous one's state) loses contact from a speed on the way up and keeps losing
    // it below that speed on the way down; the run-up must see the same.
    use gearpair_analysis::bifurcation::{SweepConfig, SweepMode, linspace, sweep};
    use gearpair_analysis::{RunUpPlan, run_up, variable};
    let mut p = Params::default();
    p.design.mesh_damping_ratio = 0.1;
    let mut cfg = SweepConfig::new(p.clone(), *variable("dte").unwrap());
    cfg.models = vec![BacklashModel::Fixed];
    cfg.speeds_rpm = linspace(3500.0, 4300.0, 81); // 10 rpm apart
    cfg.mode = SweepMode::Continuation;
    cfg.transient_periods = 150;
    cfg.record_periods = 50;
    let results = sweep(&cfg, &|| {}, &std::sync::atomic::AtomicBool::new(false)).unwrap();
    let onset = |up: bool| {
        let mut losing: Vec<f64> = results
            .iter()
            .filter(|r| {
                (r.direction == gearpair_analysis::bifurcation::Direction::Up) == up
                    && r.contact_losses_per_period > 0.5
            })
            .map(|r| r.pinion_speed_rpm)
            .collect();
        losing.sort_by(f64::total_cmp);
        losing[0]
    };
    let (sweep_up, sweep_down) = (onset(true), onset(false));
    assert!(
        sweep_down < sweep_up - 20.0,
        "the sweep should show a hysteresis: up {sweep_up}, down {sweep_down} rpm"
    );
    let plan = RunUpPlan {
        speed_low: rpm(3500.0),
        speed_high: rpm(4300.0),
        ramp_time: 1.5,
        dwell: 0.0,
        dt: 5e-5,
        droop: None,
    };
    let run = run_up(&p, &plan, |_| {}).unwrap();
    let up = gearpair_core::rad_s_to_rpm(run.first_loss_speed(1, 200, 5).expect("loses contact"));
    let down = gearpair_core::rad_s_to_rpm(run.last_loss_speed(-1).expect("loses contact"));
    assert!(
        (up - sweep_up).abs() < 0.05 * sweep_up,
        "run-up onset {up} rpm vs the sweep's {sweep_up} rpm"
    );
    assert!(
        down < up - 20.0,
        "the run-down should keep the contact loss below the run-up's onset: {down} vs {up} rpm"
    );
    assert!(
        (down - sweep_down).abs() < 0.05 * sweep_down,
        "run-down end {down} rpm vs the sweep's {sweep_down} rpm"
    );
}

#[test]
fn the_exponential_integrator_leaves_the_torque_driven_mode_to_dormand_prince() {
    // Its propagators assume a mesh phase that runs in time; torque-driven, the zone ends
    // are events of the state. A model it would take speed-driven is declined.
    let mut p = torque_driven(linear_params());
    p.solver.integrator = gearpair_core::IntegratorChoice::Exponential;
    let sim = Simulator::new(p.clone()).unwrap();
    assert_eq!(
        sim.integrator_in_use(),
        gearpair_core::IntegratorChoice::DormandPrince
    );
    p.design.drive_mode = DriveMode::Speed;
    let sim = Simulator::new(p).unwrap();
    assert_eq!(
        sim.integrator_in_use(),
        gearpair_core::IntegratorChoice::Exponential
    );
}

#[test]
fn the_shaft_accelerations_are_the_rates_of_the_shaft_speeds() {
    // Central differences of pinion_shaft_speed and gear_shaft_speed over ±0.1 µs against
    // the reported accelerations, in both modes (smooth within a contact mode and zone).
    // The difference quotient is off by h² a''/6: a few 0.01 rad/s² here, where the
    // acceleration swings by ~1000 rad/s² over a few µs.
    for mode in [DriveMode::Speed, DriveMode::Torque] {
        let mut p = Params::default();
        p.design.drive_mode = mode;
        p.solver.rel_tol = 1e-12;
        p.solver.abs_tol = 1e-18;
        let mut sim = Simulator::new(p).unwrap();
        let (t, h) = (3.1e-3, 1e-7);
        sim.advance_to(t - h).unwrap();
        let before = sim.outputs();
        sim.advance_to(t).unwrap();
        let at = sim.outputs();
        sim.advance_to(t + h).unwrap();
        let after = sim.outputs();
        for (name, rate, reported) in [
            (
                "pinion",
                (after.pinion_shaft_speed - before.pinion_shaft_speed) / (2.0 * h),
                at.pinion_shaft_acceleration,
            ),
            (
                "gear",
                (after.gear_shaft_speed - before.gear_shaft_speed) / (2.0 * h),
                at.gear_shaft_acceleration,
            ),
        ] {
            assert!(
                (rate - reported).abs() < 0.1 + 1e-4 * reported.abs(),
                "{mode:?} {name}: d/dt {rate} vs {reported}"
            );
        }
    }
}
