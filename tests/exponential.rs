//! The exponential integrator (`integrator = exponential`, docs/model.md §8a) against what
//! does not depend on it: Dormand–Prince at a tight tolerance, closed forms (static
//! equilibrium, energy balance, eigen-frequencies), and the invariants of the simulator
//! (chunk independence, bit-identical state round trips, contact state consistent with δ).

use gearpair_core::modal::natural_modes;
use gearpair_core::units::rpm_to_rad_s;
use gearpair_core::{
    BacklashModel, Contact, InitialState, IntegratorChoice, Outputs, Params, Simulator,
    StiffnessModel, SwitchEvent,
};

/// The models the exponential integrator propagates exactly: fixed backlash with a stiffness
/// constant in each zone.
const LINEAR_STIFFNESS: [StiffnessModel; 2] =
    [StiffnessModel::Rectangular, StiffnessModel::Constant];

/// Fixed backlash with a stiffness that varies inside a zone: propagated by the Magnus
/// integrator to the tolerances (docs/model.md §8a).
const VARYING_STIFFNESS: [StiffnessModel; 2] =
    [StiffnessModel::PotentialEnergy, StiffnessModel::Harmonic];

/// Every stiffness model (fixed backlash).
const ALL_STIFFNESS: [StiffnessModel; 4] = [
    StiffnessModel::PotentialEnergy,
    StiffnessModel::Rectangular,
    StiffnessModel::Harmonic,
    StiffnessModel::Constant,
];

/// A constant stiffness (1.8e8 N/m) as the harmonic model with κ = 0, which takes the
/// time-varying propagation (its zone is the whole mesh period), or as the constant model:
/// for the closed forms of the physics tests.
fn constant_stiffness_variants() -> [Params; 2] {
    let mut constant = params(StiffnessModel::Constant, IntegratorChoice::Exponential);
    constant.design.mesh_stiffness_mean = 1.8e8;
    let mut harmonic = params(StiffnessModel::Harmonic, IntegratorChoice::Exponential);
    harmonic.design.mesh_stiffness_mean = 1.8e8;
    harmonic.design.mesh_stiffness_harmonic_ratio = 0.0;
    [constant, harmonic]
}

fn params(stiffness: StiffnessModel, integrator: IntegratorChoice) -> Params {
    let mut p = Params::default();
    p.design.stiffness_model = stiffness;
    p.solver.integrator = integrator;
    p
}

/// Loses contact about once per mesh period (constant or rectangular stiffness, 4000 rpm,
/// 20 µm transmission error, 5 N·m). The motion is chaotic: two runs that differ by 1e-12 s
/// in a switch time differ by 1e-8 s some 20 mesh periods later (measured against
/// Dormand–Prince at rel_tol 1e-12: 3e-11 s at 9 ms, 7e-9 s at 12 ms), so comparisons of
/// the trajectory stop at `CHAOS_WINDOW`.
const CHAOS_WINDOW: f64 = 0.008;

fn impacting(stiffness: StiffnessModel, integrator: IntegratorChoice) -> Params {
    let mut p = params(stiffness, integrator);
    p.design.transmission_error_amplitude = 20e-6;
    p.operating_point.drive_torque = 5.0;
    p.operating_point.pinion_speed = rpm_to_rad_s(4000.0);
    p
}

fn tight_dormand_prince(p: &Params) -> Params {
    let mut r = p.clone();
    r.solver.integrator = IntegratorChoice::DormandPrince;
    r.solver.rel_tol = 1e-12;
    r.solver.abs_tol = 1e-15;
    r
}

fn simulator(p: Params) -> Simulator {
    let mut sim = Simulator::new(p).unwrap();
    sim.set_max_steps_per_call(None);
    sim
}

/// Largest |DTE difference| of two runs sampled every `dt` up to `t_end`, and both runs'
/// contact losses.
fn dte_difference(a: Params, b: Params, t_end: f64, dt: f64) -> (f64, u64, u64) {
    let (mut a, mut b) = (simulator(a), simulator(b));
    let mut worst: f64 = 0.0;
    let n = (t_end / dt).round() as usize;
    for i in 1..=n {
        let t = i as f64 * dt;
        a.advance_to(t).unwrap();
        b.advance_to(t).unwrap();
        worst = worst.max((a.outputs().dte - b.outputs().dte).abs());
    }
    (
        worst,
        a.outputs().contact_losses,
        b.outputs().contact_losses,
    )
}

#[test]
fn the_exponential_integrator_is_selected_where_it_applies() {
    for k in ALL_STIFFNESS {
        let sim = Simulator::new(params(k, IntegratorChoice::Exponential)).unwrap();
        assert_eq!(
            sim.integrator_in_use(),
            IntegratorChoice::Exponential,
            "{k:?}"
        );
    }
    // Time-varying backlash with a stiffness constant in each zone: the semilinear
    // propagation.
    for b in TIME_VARYING_BACKLASH {
        for k in LINEAR_STIFFNESS {
            for choice in [IntegratorChoice::Exponential, IntegratorChoice::Auto] {
                let sim = Simulator::new(with_backlash(params(k, choice), b)).unwrap();
                assert_eq!(
                    sim.integrator_in_use(),
                    IntegratorChoice::Exponential,
                    "{b:?} {k:?} {choice:?}"
                );
            }
        }
    }
    // Time-varying backlash with a stiffness varying in a zone: Dormand–Prince, with the
    // same bits as asked directly.
    for (b, k) in [
        (BacklashModel::TimeVarying, StiffnessModel::PotentialEnergy),
        (
            BacklashModel::TimeVaryingConsistent,
            StiffnessModel::Harmonic,
        ),
    ] {
        let mut p = params(k, IntegratorChoice::Exponential);
        p.design.backlash_model = b;
        let mut sim = simulator(p.clone());
        assert_eq!(sim.integrator_in_use(), IntegratorChoice::DormandPrince);
        p.solver.integrator = IntegratorChoice::DormandPrince;
        let mut dp = simulator(p);
        sim.advance_to(0.01).unwrap();
        dp.advance_to(0.01).unwrap();
        assert_eq!(
            format!("{:?}", sim.outputs()),
            format!("{:?}", dp.outputs())
        );
    }
    // fixed_step (convergence studies) stays Dormand–Prince's.
    let mut p = params(StiffnessModel::Constant, IntegratorChoice::Exponential);
    p.solver.fixed_step = 1e-5;
    assert_eq!(
        Simulator::new(p).unwrap().integrator_in_use(),
        IntegratorChoice::DormandPrince
    );
}

#[test]
fn the_dte_agrees_with_tight_dormand_prince_with_and_without_contact_loss() {
    for k in LINEAR_STIFFNESS {
        // Teeth in contact throughout (1500 rpm, the default 10 µm transmission error): the
        // propagation is exact, so the difference is the reference's own error and
        // rounding, far inside the 1e-9 m that the default abs_tol promises.
        let p = params(k, IntegratorChoice::Exponential);
        let (err, losses, ref_losses) =
            dte_difference(p.clone(), tight_dormand_prince(&p), 0.05, 1e-5);
        assert_eq!((losses, ref_losses), (0, 0), "{k:?}");
        assert!(err < 1e-12, "{k:?}: max |ΔDTE| = {err:e} m");
        // Dormand–Prince at the defaults, for scale: 1e-9 m.
        let mut dp = p.clone();
        dp.solver.integrator = IntegratorChoice::DormandPrince;
        let (err_dp, _, _) = dte_difference(dp, tight_dormand_prince(&p), 0.05, 1e-5);
        assert!(
            err_dp > 100.0 * err,
            "{k:?}: DP {err_dp:e} vs exponential {err:e}"
        );

        // Contact loss and back-flank impacts every mesh period: the switch times are
        // located to event_tol on both sides.
        let p = impacting(k, IntegratorChoice::Exponential);
        let (err, losses, ref_losses) =
            dte_difference(p.clone(), tight_dormand_prince(&p), CHAOS_WINDOW, 1e-5);
        assert!(losses > 10, "{k:?}: {losses} contact losses");
        assert_eq!(losses, ref_losses, "{k:?}: max |ΔDTE| = {err:e} m");
        assert!(
            err < 1e-10,
            "{k:?}: max |ΔDTE| = {err:e} m with contact loss"
        );
    }
}

fn switches(p: Params, t_end: f64) -> Vec<SwitchEvent> {
    let mut sim = simulator(p);
    sim.record_switches(true);
    sim.advance_to(t_end).unwrap();
    // The log includes switches inside the integrator's current step, beyond t_end.
    let mut log = sim.take_switches();
    log.retain(|e| e.time <= t_end);
    log
}

#[test]
fn located_switch_times_agree_with_tight_dormand_prince_within_1e_9_s() {
    for k in LINEAR_STIFFNESS {
        let p = impacting(k, IntegratorChoice::Exponential);
        let ours = switches(p.clone(), CHAOS_WINDOW);
        let reference = switches(tight_dormand_prince(&p), CHAOS_WINDOW);
        assert!(ours.len() > 20, "{k:?}: {} switches", ours.len());
        assert_eq!(
            ours.len(),
            reference.len(),
            "{k:?}: {ours:?}\n{reference:?}"
        );
        let worst = ours
            .iter()
            .zip(&reference)
            .map(|(a, b)| {
                assert_eq!((a.from, a.to), (b.from, b.to), "{k:?} at {}", a.time);
                (a.time - b.time).abs()
            })
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-9,
            "{k:?}: switch times differ by up to {worst:e} s"
        );
    }
}

/// The outputs' and the state's bits.
fn bits(sim: &Simulator) -> (String, Vec<u64>) {
    (
        format!("{:?}", sim.outputs()),
        sim.state().iter().map(|v| v.to_bits()).collect(),
    )
}

#[test]
fn chunking_changes_no_bit() {
    for k in ALL_STIFFNESS {
        let p = impacting(k, IntegratorChoice::Exponential);
        let t_end = 0.02;
        let mut one = simulator(p.clone());
        one.advance_to(t_end).unwrap();
        for n in [7usize, 200, 10_000] {
            let mut many = simulator(p.clone());
            for i in 1..=n {
                many.advance_to(t_end * i as f64 / n as f64).unwrap();
            }
            // The last chunk ends at t_end up to rounding of the division: land exactly.
            many.advance_to(t_end).unwrap();
            assert_eq!(bits(&many), bits(&one), "{k:?}, {n} chunks");
        }
        assert!(
            one.outputs().contact_losses > 20,
            "{k:?}: {}",
            one.outputs().contact_losses
        );
    }
}

#[test]
fn a_serialised_state_restores_bit_for_bit() {
    for k in ALL_STIFFNESS {
        let p = impacting(k, IntegratorChoice::Exponential);
        let mut sim = simulator(p.clone());
        // Inside a step (the integrator is ahead of the output time).
        sim.advance_to(0.003_123_4).unwrap();
        let saved = sim.serialize_state();
        sim.advance_to(0.006).unwrap();
        let first = bits(&sim);
        sim.restore_state(&saved).unwrap();
        sim.advance_to(0.006).unwrap();
        assert_eq!(bits(&sim), first, "{k:?}: restore → advance");
        // Into a fresh simulator, whose propagator cache is empty.
        let mut other = simulator(p.clone());
        other.restore_state(&saved).unwrap();
        assert_eq!(other.serialize_state(), saved);
        other.advance_to(0.006).unwrap();
        assert_eq!(bits(&other), first, "{k:?}: restored in a fresh simulator");
        // Another integrator is another parameter set: its states are refused.
        let mut dp = p.clone();
        dp.solver.integrator = IntegratorChoice::DormandPrince;
        assert_eq!(
            simulator(dp).restore_state(&saved),
            Err(gearpair_core::StateError::OtherParameters)
        );
    }
}

#[test]
fn static_equilibrium_from_rest() {
    for p in constant_stiffness_variants() {
        static_equilibrium(p);
    }
}

fn static_equilibrium(mut p: Params) {
    p.design.transmission_error_amplitude = 0.0;
    p.initial.initial_state = InitialState::Rest;
    let mut sim = simulator(p.clone());
    sim.advance_to(0.4).unwrap();
    let o = sim.outputs();
    let force = p.operating_point.drive_torque / sim.model().geom.r_bp;
    assert_eq!(o.contact, Contact::Drive);
    assert!(
        ((o.mesh_force - force) / force).abs() < 1e-9,
        "{} vs {force}",
        o.mesh_force
    );
    let expected = p.design.backlash_nominal + force / p.design.mesh_stiffness_mean;
    assert!(
        (o.dte - expected).abs() < 1e-9 * force / 1.8e8,
        "{} vs {expected}",
        o.dte
    );
}

#[test]
fn energy_is_balanced_over_a_run_with_impacts() {
    // Fixed backlash, constant stiffness, no transmission error: KE + V − W_T + D is
    // conserved (docs/model.md §6). From rest in the middle of the backlash the torques close
    // the gap and the teeth impact and rebound; W_T is propagated exactly, D by Van Loan's
    // integral, so the balance holds to rounding. The same with the harmonic model at κ = 0
    // (the time-varying propagation; Dormand–Prince, whose D is not under error control,
    // takes the rest of a zone after each switch, and D at a switch inside a Magnus sub-step
    // is the quintic Hermite interpolant of D, Ḋ and D̈ at its ends) at rel_tol 1e-9: measured
    // 7.2e-7 of the work, Dormand–Prince
    // alone 9.9e-7 (at the default tolerances 3.7e-4 and 4.6e-4).
    for p in constant_stiffness_variants() {
        energy_balance(p);
    }
}

fn energy_balance(mut p: Params) {
    let exact = p.design.stiffness_model == StiffnessModel::Constant;
    if !exact {
        p.solver.rel_tol = 1e-9;
        p.solver.abs_tol = 1e-12;
    }
    p.design.transmission_error_amplitude = 0.0;
    p.design.mesh_damping_ratio = 0.02;
    p.initial.initial_state = InitialState::Rest;
    p.operating_point.drive_torque = 20.0;
    let mut sim = simulator(p);
    let energy = |o: &Outputs| o.energy_kinetic + o.energy_elastic;
    let e0 = energy(&sim.outputs());
    for t in [0.0123, 0.05] {
        sim.advance_to(t).unwrap();
        let o = sim.outputs();
        let imbalance = (energy(&o) - e0) - (o.work_torques - o.energy_dissipated);
        let scale = o.work_torques.abs().max(o.energy_dissipated);
        assert!(o.contact_losses >= 5, "{} rebounds", o.contact_losses);
        let bound = if exact { 1e-10 } else { 2e-6 };
        assert!(
            imbalance.abs() < bound * scale,
            "{:?} t = {t}: {imbalance:e} J of {scale:e} J",
            sim.params().design.stiffness_model
        );
    }
}

/// The frequency of the largest peak of a signal's spectrum (Hz), refined by a parabola
/// through the peak bin and its neighbours.
fn peak_frequency(signal: &[f64], dt: f64) -> f64 {
    use rustfft::{FftPlanner, num_complex::Complex};
    let n = signal.len();
    let mean = signal.iter().sum::<f64>() / n as f64;
    let mut buf: Vec<Complex<f64>> = signal
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let w = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos();
            Complex::new((v - mean) * w, 0.0)
        })
        .collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let mag: Vec<f64> = buf[..n / 2].iter().map(|c| c.norm()).collect();
    let k = (1..n / 2 - 1)
        .max_by(|&a, &b| mag[a].total_cmp(&mag[b]))
        .unwrap();
    let (a, b, c) = (mag[k - 1].ln(), mag[k].ln(), mag[k + 1].ln());
    let shift = 0.5 * (a - c) / (a - 2.0 * b + c);
    (k as f64 + shift) / (n as f64 * dt)
}

#[test]
fn free_vibration_frequencies_match_the_eigen_analysis() {
    for p in constant_stiffness_variants() {
        free_vibration(p);
    }
}

fn free_vibration(mut p: Params) {
    p.design.transmission_error_amplitude = 0.0;
    p.design.mesh_damping_ratio = 0.0;
    p.design.bearing_damping_ratio = 0.0;
    let base = simulator(p);
    let modes = natural_modes(base.model());
    assert_eq!(modes.len(), 5);
    for mode in &modes {
        let mut sim = base.clone();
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
        let eq = sim.state();
        let dt = 1.0 / 50_000.0;
        let signal: Vec<f64> = (1..=16_384)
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
            "FFT {f:.2} Hz vs eigen {:.2} Hz",
            mode.frequency_hz
        );
    }
}

#[test]
fn no_contact_switch_is_missed_across_impacting_speeds() {
    // As the Dormand–Prince test of tests/physics.rs: large transmission error, light mesh
    // damping, 24 speeds; at every output point the contact state agrees with δ and b_t.
    // Fixed backlash (exact) and both time-varying models (the semilinear steps, whose
    // switch functions are evaluated exactly at the half samples).
    let mut mismatches = Vec::new();
    for (b, k) in [BacklashModel::Fixed]
        .into_iter()
        .chain(TIME_VARYING_BACKLASH)
        .flat_map(|b| LINEAR_STIFFNESS.map(|k| (b, k)))
    {
        for i in 0..24 {
            let mut p = with_backlash(params(k, IntegratorChoice::Exponential), b);
            p.operating_point.pinion_speed = rpm_to_rad_s(807.3 + 5200.0 * i as f64 / 23.0);
            p.design.transmission_error_amplitude = 6e-5;
            p.design.mesh_damping_ratio = 0.05;
            let abs_tol = p.solver.abs_tol;
            let mut sim = simulator(p);
            let period = sim.mesh_period();
            sim.advance_to(50.0 * period).unwrap();
            let t0 = sim.time();
            for j in 1..=60 * 50 {
                sim.advance_to(t0 + j as f64 * period / 50.0).unwrap();
                let o = sim.outputs();
                let violation = match o.contact {
                    Contact::Drive => o.backlash - o.dte,
                    Contact::Back => o.dte + o.backlash,
                    Contact::Separated => o.dte.abs() - o.backlash,
                };
                if violation > abs_tol {
                    mismatches.push((b, k, o.time, violation));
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
fn auto_uses_dormand_prince_while_the_inputs_keep_changing() {
    let p = params(StiffnessModel::Rectangular, IntegratorChoice::Auto);
    let mut sim = simulator(p.clone());
    assert_eq!(sim.integrator_in_use(), IntegratorChoice::Exponential);
    // A speed ramp, one change per 1e-4 s communication step.
    let mut t = 0.0;
    for i in 0..100 {
        t += 1e-4;
        sim.set_inputs(
            p.operating_point.pinion_speed * (1.0 + 1e-3 * i as f64),
            10.0,
            15.18,
        )
        .unwrap();
        sim.advance_to(t).unwrap();
        if i > 0 {
            assert_eq!(
                sim.integrator_in_use(),
                IntegratorChoice::DormandPrince,
                "change {i}"
            );
        }
    }
    // Held for 30 mesh periods (< 40): still Dormand–Prince; for 42, back to the
    // exponential one at a zone start, without an input change.
    let period = sim.mesh_period();
    sim.advance_to(t + 30.0 * period).unwrap();
    assert_eq!(sim.integrator_in_use(), IntegratorChoice::DormandPrince);
    sim.advance_to(t + 42.0 * period).unwrap();
    assert_eq!(sim.integrator_in_use(), IntegratorChoice::Exponential);
    // The hand-back happens at the same zone start however the run is chunked.
    let mut chunked = simulator(p.clone());
    let mut one = simulator(p.clone());
    let mut tc = 0.0;
    for i in 0..100 {
        tc += 1e-4;
        for s in [&mut chunked, &mut one] {
            s.set_inputs(
                p.operating_point.pinion_speed * (1.0 + 1e-3 * i as f64),
                10.0,
                15.18,
            )
            .unwrap();
            s.advance_to(tc).unwrap();
        }
    }
    let t_hold = tc + 45.0 * period;
    one.advance_to(t_hold).unwrap();
    for j in 1..=450 {
        chunked.advance_to(tc + j as f64 * 0.1 * period).unwrap();
    }
    chunked.advance_to(t_hold).unwrap();
    assert_eq!(bits(&chunked), bits(&one));
    assert_eq!(one.integrator_in_use(), IntegratorChoice::Exponential);
    // A change after a long hold keeps the exponential one.
    t += 50.0 * period;
    sim.advance_to(t).unwrap();
    sim.set_inputs(p.operating_point.pinion_speed, 10.0, 15.18)
        .unwrap();
    assert_eq!(sim.integrator_in_use(), IntegratorChoice::Exponential);
    // And the choice is state: a restored simulator continues with the same one.
    sim.advance_to(t + 1e-3).unwrap();
    let saved = sim.serialize_state();
    let mut other = simulator(p);
    other.restore_state(&saved).unwrap();
    assert_eq!(other.integrator_in_use(), IntegratorChoice::Exponential);
    sim.advance_to(t + 2e-3).unwrap();
    other.advance_to(t + 2e-3).unwrap();
    assert_eq!(bits(&sim), bits(&other));
}

#[test]
fn a_zone_takes_one_to_two_steps_and_the_work_limit_counts_them() {
    // 1500 rpm, teeth in contact: 21 and 8 samples per zone, at most 16 per step, so three
    // steps per mesh period (one more at the start); Dormand–Prince takes ≈ 29.
    let p = params(StiffnessModel::Rectangular, IntegratorChoice::Exponential);
    let mut sim = Simulator::new(p).unwrap();
    let periods = 675.0;
    sim.advance_to(periods * sim.mesh_period()).unwrap();
    let steps = sim.counters().steps as f64;
    assert!(
        (3.0 * periods..=3.0 * periods + 5.0).contains(&steps),
        "{steps} steps in {periods} mesh periods"
    );
    // The a-priori bound of the work limit uses the exponential integrator's longest step
    // (16 samples of at most a cap), and the limit counts its steps.
    assert!(sim.largest_step() > 16.0 * 4e-5);
    sim.set_max_steps_per_call(Some(1_000_000));
    let t = sim.time();
    let before = sim.counters().steps;
    sim.advance_to(t + 0.05).unwrap();
    assert!(sim.counters().steps - before < 110);
}

#[test]
fn grazing_separations_in_the_contact_loss_band_are_found() {
    // Rectangular stiffness, 4040–4230 rpm: the orbit grazes the drive flank. With the
    // switch functions checked at whole samples only (up to the cap apart), the bifurcation
    // sweep found its contact state disagreeing with δ by more than abs_tol at 29 sampled
    // points of 12 speeds; checked every half sample, at none (as Dormand–Prince).
    for rpm in [4039.8998330550917, 4049.7495826377294, 4227.045075125208] {
        let mut p = params(StiffnessModel::Rectangular, IntegratorChoice::Exponential);
        p.operating_point.pinion_speed = rpm_to_rad_s(rpm);
        let abs_tol = p.solver.abs_tol;
        let mut sim = simulator(p);
        let period = sim.mesh_period();
        sim.advance_to(300.0 * period).unwrap();
        let t0 = sim.time();
        let mut worst: f64 = 0.0;
        for j in 1..=100 * 55 {
            sim.advance_to(t0 + j as f64 * period / 55.0).unwrap();
            let o = sim.outputs();
            let violation = match o.contact {
                Contact::Drive => o.backlash - o.dte,
                Contact::Back => o.dte + o.backlash,
                Contact::Separated => o.dte.abs() - o.backlash,
            };
            worst = worst.max(violation);
        }
        assert!(
            worst <= abs_tol,
            "{rpm} rpm: contact state off by {worst:e} m"
        );
        assert!(
            sim.outputs().contact_losses > 100,
            "{rpm} rpm: the band loses contact"
        );
    }
}

#[test]
fn time_varying_stiffness_the_dte_agrees_with_tight_dormand_prince() {
    for k in VARYING_STIFFNESS {
        // In contact throughout: the Magnus propagators are held to a tenth of the
        // tolerances per sample, a priori; measured 5.5e-13 m (potential energy) and
        // 3.6e-13 m (harmonic) against Dormand–Prince's own 1.8e-9 and 1.4e-9 m.
        let p = params(k, IntegratorChoice::Exponential);
        let (err, losses, ref_losses) =
            dte_difference(p.clone(), tight_dormand_prince(&p), 0.05, 1e-5);
        assert_eq!((losses, ref_losses), (0, 0), "{k:?}");
        assert!(err < 1e-11, "{k:?}: max |ΔDTE| = {err:e} m");
        let mut dp = p.clone();
        dp.solver.integrator = IntegratorChoice::DormandPrince;
        let (err_dp, _, _) = dte_difference(dp.clone(), tight_dormand_prince(&p), 0.05, 1e-5);
        assert!(
            err_dp > 100.0 * err,
            "{k:?}: DP {err_dp:e} vs exponential {err:e}"
        );
        // The propagation is in use (three steps per mesh period, not Dormand–Prince's ≈ 50).
        let (mut a, mut b) = (simulator(p.clone()), simulator(dp));
        a.advance_to(0.05).unwrap();
        b.advance_to(0.05).unwrap();
        assert!(
            10 * a.counters().steps < b.counters().steps,
            "{k:?}: {} steps against {}",
            a.counters().steps,
            b.counters().steps
        );

        // Contact loss every mesh period: after each switch Dormand–Prince takes the rest
        // of the zone, so the error is at most Dormand–Prince's (measured 7.5e-8 m against
        // 7.8e-7 m, 7.1e-7 m against 1.9e-6 m over the chaos window).
        let p = impacting(k, IntegratorChoice::Exponential);
        let (err, losses, ref_losses) =
            dte_difference(p.clone(), tight_dormand_prince(&p), CHAOS_WINDOW, 1e-5);
        let mut dp = p.clone();
        dp.solver.integrator = IntegratorChoice::DormandPrince;
        let (err_dp, _, _) = dte_difference(dp, tight_dormand_prince(&p), CHAOS_WINDOW, 1e-5);
        assert!(losses > 10, "{k:?}: {losses} contact losses");
        assert_eq!(losses, ref_losses, "{k:?}: max |ΔDTE| = {err:e} m");
        assert!(
            err < err_dp && err < 1e-6,
            "{k:?}: max |ΔDTE| = {err:e} m with contact loss (DP {err_dp:e} m)"
        );
    }
}

#[test]
fn time_varying_stiffness_switch_times_agree_with_tight_dormand_prince_within_1e_9_s() {
    for k in VARYING_STIFFNESS {
        // At rel_tol 1e-10 (abs_tol 1e-13 m): the propagators and Dormand–Prince's stretches
        // after the switches both follow the tolerances.
        let mut p = impacting(k, IntegratorChoice::Exponential);
        p.solver.rel_tol = 1e-10;
        p.solver.abs_tol = 1e-13;
        let ours = switches(p.clone(), CHAOS_WINDOW);
        let reference = switches(tight_dormand_prince(&p), CHAOS_WINDOW);
        assert!(ours.len() > 20, "{k:?}: {} switches", ours.len());
        assert_eq!(ours.len(), reference.len(), "{k:?}");
        let worst = ours
            .iter()
            .zip(&reference)
            .map(|(a, b)| {
                assert_eq!((a.from, a.to), (b.from, b.to), "{k:?} at {}", a.time);
                (a.time - b.time).abs()
            })
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-9,
            "{k:?}: switch times differ by up to {worst:e} s"
        );
    }
}

/// The time-varying backlash models with a stiffness constant in each zone: the semilinear
/// propagation (docs/model.md §8a, "Time-varying backlash").
const TIME_VARYING_BACKLASH: [BacklashModel; 2] = [
    BacklashModel::TimeVarying,
    BacklashModel::TimeVaryingConsistent,
];

fn with_backlash(mut p: Params, b: BacklashModel) -> Params {
    p.design.backlash_model = b;
    p
}

#[test]
fn time_varying_backlash_the_dte_agrees_with_tight_dormand_prince() {
    for b in TIME_VARYING_BACKLASH {
        for k in LINEAR_STIFFNESS {
            // In contact throughout: one ETD2 step per grid step, its defect held to the
            // tolerances; measured 1.1e-12 to 9.7e-12 m against Dormand–Prince's own
            // 1.4e-9 to 1.9e-9 m.
            let p = with_backlash(params(k, IntegratorChoice::Exponential), b);
            let (err, losses, ref_losses) =
                dte_difference(p.clone(), tight_dormand_prince(&p), 0.05, 1e-5);
            assert_eq!((losses, ref_losses), (0, 0), "{b:?} {k:?}");
            assert!(err < 1e-10, "{b:?} {k:?}: max |ΔDTE| = {err:e} m");
            let mut dp = p.clone();
            dp.solver.integrator = IntegratorChoice::DormandPrince;
            let (err_dp, _, _) = dte_difference(dp.clone(), tight_dormand_prince(&p), 0.05, 1e-5);
            assert!(
                err_dp > 100.0 * err,
                "{b:?} {k:?}: DP {err_dp:e} vs exponential {err:e}"
            );
            // The propagation is in use: three steps per mesh period (rectangular; two
            // with a constant stiffness), not Dormand–Prince's ≈ 50.
            let (mut a, mut c) = (simulator(p.clone()), simulator(dp));
            a.advance_to(0.05).unwrap();
            c.advance_to(0.05).unwrap();
            assert!(
                10 * a.counters().steps < c.counters().steps,
                "{b:?} {k:?}: {} steps against {}",
                a.counters().steps,
                c.counters().steps
            );

            // Contact loss every mesh period: Dormand–Prince takes the rest of a zone after
            // each switch, so the error is of its size (the motion is chaotic: both errors
            // grow over the window; measured 2.4e-7 to 1.0e-6 m against 2.2e-7 to 2.0e-6 m).
            let p = with_backlash(impacting(k, IntegratorChoice::Exponential), b);
            let (err, losses, ref_losses) =
                dte_difference(p.clone(), tight_dormand_prince(&p), CHAOS_WINDOW, 1e-5);
            let mut dp = p.clone();
            dp.solver.integrator = IntegratorChoice::DormandPrince;
            let (err_dp, _, _) = dte_difference(dp, tight_dormand_prince(&p), CHAOS_WINDOW, 1e-5);
            assert!(losses > 10, "{b:?} {k:?}: {losses} contact losses");
            assert_eq!(losses, ref_losses, "{b:?} {k:?}: max |ΔDTE| = {err:e} m");
            assert!(
                err < 3.0 * err_dp && err < 3e-6,
                "{b:?} {k:?}: max |ΔDTE| = {err:e} m with contact loss (DP {err_dp:e} m)"
            );
            // At rel_tol 1e-10 both parts follow the tolerance (measured 1.9e-11 to 1.0e-9 m).
            let mut fine = p.clone();
            fine.solver.rel_tol = 1e-10;
            fine.solver.abs_tol = 1e-13;
            let (err_fine, _, _) =
                dte_difference(fine, tight_dormand_prince(&p), CHAOS_WINDOW, 1e-5);
            assert!(
                err_fine < 3e-9,
                "{b:?} {k:?}: {err_fine:e} m at rel_tol 1e-10"
            );
        }
    }
}

#[test]
fn time_varying_backlash_switch_times_agree_with_tight_dormand_prince_within_1e_9_s() {
    for b in TIME_VARYING_BACKLASH {
        for k in LINEAR_STIFFNESS {
            // At rel_tol 1e-11 (abs_tol 1e-14 m): at 1e-10 the consistent variant with
            // rectangular stiffness is 1.4e-9 s off, Dormand–Prince alone 1.6e-9 s; at 1e-11
            // 9.9e-11 s (both parts follow the tolerance).
            let mut p = with_backlash(impacting(k, IntegratorChoice::Exponential), b);
            p.solver.rel_tol = 1e-11;
            p.solver.abs_tol = 1e-14;
            let ours = switches(p.clone(), CHAOS_WINDOW);
            let reference = switches(tight_dormand_prince(&p), CHAOS_WINDOW);
            assert!(ours.len() > 20, "{b:?} {k:?}: {} switches", ours.len());
            assert_eq!(ours.len(), reference.len(), "{b:?} {k:?}");
            let worst = ours
                .iter()
                .zip(&reference)
                .map(|(a, r)| {
                    assert_eq!((a.from, a.to), (r.from, r.to), "{b:?} {k:?} at {}", a.time);
                    (a.time - r.time).abs()
                })
                .fold(0.0, f64::max);
            assert!(
                worst < 1e-9,
                "{b:?} {k:?}: switch times differ by up to {worst:e} s"
            );
        }
    }
}

#[test]
fn time_varying_backlash_chunking_and_state_round_trips_change_no_bit() {
    for b in TIME_VARYING_BACKLASH {
        for k in LINEAR_STIFFNESS {
            // In contact (the exponential steps only) and with contact loss (Dormand–Prince
            // after each switch, the exponential steps from each zone start).
            for p in [
                with_backlash(params(k, IntegratorChoice::Exponential), b),
                with_backlash(impacting(k, IntegratorChoice::Exponential), b),
            ] {
                let t_end = 0.01;
                let mut one = simulator(p.clone());
                one.advance_to(t_end).unwrap();
                for n in [7usize, 1000] {
                    let mut many = simulator(p.clone());
                    for i in 1..=n {
                        many.advance_to(t_end * i as f64 / n as f64).unwrap();
                    }
                    many.advance_to(t_end).unwrap();
                    assert_eq!(bits(&many), bits(&one), "{b:?} {k:?}, {n} chunks");
                }
                let mut sim = simulator(p.clone());
                sim.advance_to(0.003_123_4).unwrap();
                let saved = sim.serialize_state();
                sim.advance_to(t_end).unwrap();
                let first = bits(&sim);
                sim.restore_state(&saved).unwrap();
                sim.advance_to(t_end).unwrap();
                assert_eq!(bits(&sim), first, "{b:?} {k:?}: restore → advance");
                let mut other = simulator(p.clone());
                other.restore_state(&saved).unwrap();
                assert_eq!(other.serialize_state(), saved);
                other.advance_to(t_end).unwrap();
                assert_eq!(bits(&other), first, "{b:?} {k:?}: in a fresh simulator");
                assert_eq!(bits(&one), first, "{b:?} {k:?}: against one call");
            }
        }
    }
}

#[test]
fn time_varying_backlash_static_equilibrium_from_rest() {
    // From rest with the gap open: the torques close it, the teeth rebound and settle on
    // the drive flank, where the mesh force carries the torque and δ − b_t = F / k_m (b_t
    // at the settled bearing deflections).
    for b in TIME_VARYING_BACKLASH {
        let mut p = with_backlash(
            params(StiffnessModel::Constant, IntegratorChoice::Exponential),
            b,
        );
        p.design.mesh_stiffness_mean = 1.8e8;
        p.design.transmission_error_amplitude = 0.0;
        p.initial.initial_state = InitialState::Rest;
        let mut sim = simulator(p.clone());
        sim.advance_to(0.4).unwrap();
        let o = sim.outputs();
        let force = p.operating_point.drive_torque / sim.model().geom.r_bp;
        assert_eq!(o.contact, Contact::Drive, "{b:?}");
        assert!(o.contact_losses > 0, "{b:?}: no rebound");
        assert!(
            ((o.mesh_force - force) / force).abs() < 1e-9,
            "{b:?}: {} vs {force}",
            o.mesh_force
        );
        let f = o.dte - o.backlash;
        let expected = force / 1.8e8;
        assert!(
            (f - expected).abs() < 1e-9 * expected,
            "{b:?}: {f} vs {expected}"
        );
    }
}

#[test]
fn time_varying_backlash_energy_balance_and_dissipation() {
    // The consistent variant conserves KE + V − W_T + D (docs/model.md §6): without mesh
    // damping (its radial part takes |F_m|), constant stiffness, no transmission error,
    // from rest through rebounds. The imbalance is integration error (Dormand–Prince's
    // stretches after the switches and the exponential steps' defect): it shrinks with the
    // tolerance.
    let run = |b: BacklashModel, mesh_damping: f64, rel_tol: f64, integrator| {
        let mut p = with_backlash(params(StiffnessModel::Constant, integrator), b);
        p.design.transmission_error_amplitude = 0.0;
        p.design.mesh_damping_ratio = mesh_damping;
        p.initial.initial_state = InitialState::Rest;
        p.operating_point.drive_torque = 20.0;
        p.solver.rel_tol = rel_tol;
        p.solver.abs_tol = rel_tol * 1e-6;
        let mut sim = simulator(p);
        let energy = |o: &Outputs| o.energy_kinetic + o.energy_elastic;
        let e0 = energy(&sim.outputs());
        sim.advance_to(0.05).unwrap();
        let o = sim.outputs();
        let imbalance = (energy(&o) - e0) - (o.work_torques - o.energy_dissipated);
        (
            imbalance,
            o.work_torques.abs().max(o.energy_dissipated),
            o.contact_losses,
        )
    };
    let exp = IntegratorChoice::Exponential;
    let consistent = BacklashModel::TimeVaryingConsistent;
    // Measured 2.3e-8 of the work at rel_tol 1e-9, 3.0e-9 at 1e-10 (Dormand–Prince alone
    // 3.8e-8 and 3.8e-9). (At 1e-11: 4.0e-9, against Dormand–Prince's 1.6e-10: the rest
    // comes from a Dormand–Prince step across a separation after one of the exponential
    // steps, whose stages see the kink of the radial force |F_m| there — the x velocities
    // jump by 1e-8 m/s within one step; not from the exponential steps.)
    let (coarse, scale, losses) = run(consistent, 0.0, 1e-9, exp);
    let (fine, _, _) = run(consistent, 0.0, 1e-10, exp);
    assert!(losses >= 5, "{losses} rebounds");
    assert!(coarse.abs() < 1e-6 * scale, "{coarse:e} J of {scale:e} J");
    assert!(fine.abs() < coarse.abs() / 5.0, "{fine:e} vs {coarse:e}");
    // The paper's form is not conservative (10 % of the work): a property of the model,
    // which the exponential integrator reproduces.
    let paper = BacklashModel::TimeVarying;
    let (ours, scale, _) = run(paper, 0.0, 1e-9, exp);
    let (reference, _, _) = run(paper, 0.0, 1e-11, IntegratorChoice::DormandPrince);
    assert!(
        reference.abs() > 1e-2 * scale,
        "{reference:e} J of {scale:e} J"
    );
    assert!(
        (ours - reference).abs() < 1e-4 * reference.abs(),
        "{ours:e} vs {reference:e}"
    );
    // The dissipated energy with mesh damping (Van Loan's part exact, the rest by the
    // trapezoidal rule on the half samples), in contact at 1500 rpm, against tight
    // Dormand–Prince: measured 2.8e-6 relative, where Dormand–Prince at the defaults (D is
    // not under its error control) is 4.7e-2 off.
    for b in TIME_VARYING_BACKLASH {
        let p = with_backlash(params(StiffnessModel::Rectangular, exp), b);
        let mut dp = p.clone();
        dp.solver.integrator = IntegratorChoice::DormandPrince;
        let (mut a, mut c) = (simulator(p.clone()), simulator(dp));
        let mut r = simulator(tight_dormand_prince(&p));
        for sim in [&mut a, &mut c, &mut r] {
            sim.advance_to(0.05).unwrap();
        }
        let d_ref = r.outputs().energy_dissipated;
        let rel = |sim: &Simulator| (sim.outputs().energy_dissipated - d_ref) / d_ref;
        assert!(
            rel(&a).abs() < 1e-5 && rel(&a).abs() < 1e-3 * rel(&c).abs(),
            "{b:?}: D off by {:e} (Dormand–Prince {:e})",
            rel(&a),
            rel(&c)
        );
    }
}

#[test]
fn time_varying_backlash_free_vibration_frequencies_match_the_eigen_analysis() {
    for b in TIME_VARYING_BACKLASH {
        let mut p = with_backlash(
            params(StiffnessModel::Constant, IntegratorChoice::Exponential),
            b,
        );
        p.design.mesh_stiffness_mean = 1.8e8;
        free_vibration(p);
    }
}
