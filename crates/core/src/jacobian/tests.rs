//! The analytic Jacobian against central finite differences of the right-hand side, for every
//! backlash model, contact mode and drive mode.

use super::*;
use crate::params::{DriveMode, Params, StiffnessModel};

/// Typical magnitudes of the states (m, rad, m/s, rad/s, J), of the phase and its rate, and
/// of the torques: the finite-difference steps are 1e-4 of these, and errors are measured on
/// columns scaled by them.
const STATE_SCALE: [f64; N_STATE] = [
    1e-6, 1e-6, 1e-5, 1e-6, 1e-6, 1e-5, 1e-3, 1e-3, 1e-2, 1e-3, 1e-3, 1e-2, 1.0, 1.0,
];
const PHASE_SCALE: f64 = 1e-3;
const RATE_SCALE: f64 = 1.0;
const TORQUE_SCALE: f64 = 1.0;
const STEP: f64 = 1e-4;

struct Case {
    model: Model,
    seg: Segment,
    t: f64,
    y: State,
}

fn case(
    backlash: BacklashModel,
    stiffness: StiffnessModel,
    drive: DriveMode,
    locked: bool,
) -> Case {
    let mut params = Params::default();
    params.design.backlash_model = backlash;
    params.design.stiffness_model = stiffness;
    params.design.drive_mode = drive;
    params.design.bearings_locked = locked;
    let model = Model::new(&params).unwrap();
    let speed = params.operating_point.pinion_speed;
    let seg = model.segment(
        0.01,
        0.3,
        2.0,
        speed,
        params.operating_point.drive_torque,
        model.default_load_torque(),
    );
    let mut y = model.equilibrium(&seg);
    // Off the equilibrium in every component, so that no term vanishes by symmetry.
    let kick = [
        0.3, -0.2, 0.5, -0.4, 0.25, -0.6, 0.7, -0.3, 0.4, -0.5, 0.2, 0.6, 0.0, 0.0,
    ];
    for i in 0..12 {
        if !(locked && matches!(i, 0 | 1 | 3 | 4 | 6 | 7 | 9 | 10)) {
            y[i] += kick[i] * STATE_SCALE[i];
        }
    }
    // Inside the zone, away from its ends: φ(t) = 0.3 + f_m 2e-5.
    Case {
        model,
        seg,
        t: 0.01 + 2e-5,
        y,
    }
}

fn rhs_vector(c: &Case, y: &State, seg: &Segment, contact: Contact) -> SVector<f64, N_STATE> {
    SVector::from(c.model.rhs(c.t, y, seg, contact))
}

/// Central difference of the right-hand side along one change of (state, segment).
fn central(
    c: &Case,
    contact: Contact,
    h: f64,
    shift: impl Fn(f64, &mut State, &mut Segment),
) -> SVector<f64, N_STATE> {
    let (mut yp, mut sp) = (c.y, c.seg);
    shift(h, &mut yp, &mut sp);
    let (mut ym, mut sm) = (c.y, c.seg);
    shift(-h, &mut ym, &mut sm);
    (rhs_vector(c, &yp, &sp, contact) - rhs_vector(c, &ym, &sm, contact)) / (2.0 * h)
}

/// The largest error of one row, relative to the row's largest scaled entry.
fn check(
    name: &str,
    analytic: &[SVector<f64, N_STATE>],
    numeric: &[SVector<f64, N_STATE>],
    scales: &[f64],
) {
    for r in 0..N_STATE {
        let size = (0..analytic.len())
            .map(|j| (numeric[j][r] * scales[j]).abs())
            .fold(0.0, f64::max);
        for j in 0..analytic.len() {
            let err = ((analytic[j][r] - numeric[j][r]) * scales[j]).abs();
            assert!(
                err <= 1e-6 * size + 1e-300,
                "{name}: row {r}, column {j}: analytic {:e}, finite differences {:e} \
                 (row size {size:e})",
                analytic[j][r],
                numeric[j][r]
            );
        }
    }
}

fn compare(c: &Case, contact: Contact, name: &str) {
    let jac = c.model.jacobian(c.t, &c.y, &c.seg, contact);
    let mut analytic = Vec::new();
    let mut numeric = Vec::new();
    let mut scales = Vec::new();
    for j in 0..N_STATE {
        let h = STEP * STATE_SCALE[j];
        analytic.push(jac.state.column(j).into_owned());
        numeric.push(central(c, contact, h, |d, y, _| y[j] += d));
        scales.push(STATE_SCALE[j]);
    }
    analytic.push(jac.phase);
    numeric.push(central(c, contact, STEP * PHASE_SCALE, |d, _, s| {
        s.phase0 += d
    }));
    scales.push(PHASE_SCALE);
    // The rate alone: the phase at t is kept by moving phase0 against it.
    let dt = c.t - c.seg.t0;
    analytic.push(jac.mesh_rate);
    numeric.push(central(c, contact, STEP * RATE_SCALE, |d, _, s| {
        s.mesh_freq += d;
        s.phase0 -= d * dt;
    }));
    scales.push(RATE_SCALE);
    analytic.push(jac.drive_torque);
    numeric.push(central(c, contact, STEP * TORQUE_SCALE, |d, _, s| {
        s.drive_torque += d
    }));
    scales.push(TORQUE_SCALE);
    analytic.push(jac.load_torque);
    numeric.push(central(c, contact, STEP * TORQUE_SCALE, |d, _, s| {
        s.load_torque += d
    }));
    scales.push(TORQUE_SCALE);
    check(name, &analytic, &numeric, &scales);
}

const BACKLASH: [BacklashModel; 3] = [
    BacklashModel::Fixed,
    BacklashModel::TimeVarying,
    BacklashModel::TimeVaryingConsistent,
];
const CONTACTS: [Contact; 3] = [Contact::Drive, Contact::Separated, Contact::Back];

#[test]
fn jacobian_equals_finite_differences_speed_driven() {
    for backlash in BACKLASH {
        for stiffness in [StiffnessModel::PotentialEnergy, StiffnessModel::Harmonic] {
            let c = case(backlash, stiffness, DriveMode::Speed, false);
            for contact in CONTACTS {
                compare(
                    &c,
                    contact,
                    &format!("{backlash:?} {stiffness:?} {contact:?}"),
                );
            }
        }
    }
}

#[test]
fn jacobian_equals_finite_differences_torque_driven() {
    for backlash in BACKLASH {
        let c = case(
            backlash,
            StiffnessModel::PotentialEnergy,
            DriveMode::Torque,
            false,
        );
        for contact in CONTACTS {
            compare(
                &c,
                contact,
                &format!("torque-driven {backlash:?} {contact:?}"),
            );
        }
    }
}

#[test]
fn jacobian_equals_finite_differences_with_locked_bearings() {
    for backlash in BACKLASH {
        let c = case(backlash, StiffnessModel::Harmonic, DriveMode::Speed, true);
        for contact in CONTACTS {
            compare(&c, contact, &format!("locked {backlash:?} {contact:?}"));
        }
    }
}

#[test]
fn jacobian_of_a_linear_mode_is_constant_and_exact() {
    // Fixed backlash, constant stiffness: the right-hand side is affine in the state, so
    // the Jacobian is the same everywhere and f(y + v) − f(y) = J v exactly (to rounding).
    let c = case(
        BacklashModel::Fixed,
        StiffnessModel::Constant,
        DriveMode::Speed,
        false,
    );
    let jac = c.model.jacobian(c.t, &c.y, &c.seg, Contact::Drive);
    let mut far = c.y;
    for (i, v) in far.iter_mut().enumerate().take(12) {
        *v += 37.0 * STATE_SCALE[i];
    }
    let jac_far = c.model.jacobian(c.t, &far, &c.seg, Contact::Drive);
    let lin = |a: &Jacobian, b: &Jacobian| {
        (a.state.fixed_view::<12, 12>(0, 0) - b.state.fixed_view::<12, 12>(0, 0)).amax()
    };
    assert_eq!(
        lin(&jac, &jac_far),
        0.0,
        "the linear part must not depend on the state"
    );
    let dy = SVector::<f64, N_STATE>::from(far) - SVector::from(c.y);
    let predicted = rhs_vector(&c, &c.y, &c.seg, Contact::Drive) + jac.state * dy;
    let actual = rhs_vector(&c, &far, &c.seg, Contact::Drive);
    for r in 6..12 {
        assert!(
            (predicted[r] - actual[r]).abs() <= 1e-9 * actual[r].abs().max(1.0),
            "row {r}: {} vs {}",
            predicted[r],
            actual[r]
        );
    }
}

#[test]
fn switch_gradients_equal_finite_differences() {
    for backlash in BACKLASH {
        for drive in [DriveMode::Speed, DriveMode::Torque] {
            let c = case(backlash, StiffnessModel::PotentialEnergy, drive, false);
            let sg = c.model.switch_gradients(c.t, &c.y, &c.seg);
            let kin = c.model.kinematics(c.t, &c.y, &c.seg);
            assert_eq!(
                (sg.delta, sg.delta_rate, sg.backlash, sg.backlash_rate),
                (kin.delta, kin.delta_rate, kin.backlash, kin.backlash_rate)
            );
            let fd = |shift: &dyn Fn(f64, &mut State, &mut Segment), h: f64| {
                let (mut yp, mut sp) = (c.y, c.seg);
                shift(h, &mut yp, &mut sp);
                let (mut ym, mut sm) = (c.y, c.seg);
                shift(-h, &mut ym, &mut sm);
                let kp = c.model.kinematics(c.t, &yp, &sp);
                let km = c.model.kinematics(c.t, &ym, &sm);
                (
                    (kp.delta - km.delta) / (2.0 * h),
                    (kp.backlash - km.backlash) / (2.0 * h),
                )
            };
            for j in 0..N_STATE {
                let h = STEP * STATE_SCALE[j];
                let (dd, db) = fd(&|d, y, _| y[j] += d, h);
                let tol = 1e-6 * (sg.delta_state.amax() * STATE_SCALE[j]).max(1e-30);
                assert!(
                    ((sg.delta_state[j] - dd) * STATE_SCALE[j]).abs() <= tol,
                    "{backlash:?} {drive:?}: dδ/dy[{j}] {} vs {dd}",
                    sg.delta_state[j]
                );
                assert!(
                    ((sg.backlash_state[j] - db) * STATE_SCALE[j]).abs() <= tol,
                    "{backlash:?} {drive:?}: db/dy[{j}] {} vs {db}",
                    sg.backlash_state[j]
                );
            }
            let (dd, _) = fd(&|d, _, s| s.phase0 += d, STEP * PHASE_SCALE);
            assert!((sg.delta_phase - dd).abs() <= 1e-6 * dd.abs().max(1e-12));
        }
    }
}
