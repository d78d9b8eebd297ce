//! Tunable parameters changed during a run (`Simulator::retune`): what carries over, what is
//! refused, and the energy balance across the change.

use super::*;
use gearpair_core::ParamError;

fn bytes_and_outputs(sim: &Simulator) -> (Vec<u8>, String) {
    (sim.serialize_state(), format!("{:?}", sim.outputs()))
}

#[test]
fn fixed_parameters_and_invalid_values_are_refused_and_change_nothing() {
    let mut sim = Simulator::new(Params::default()).unwrap();
    sim.advance_to(2e-3).unwrap();
    let before = bytes_and_outputs(&sim);
    let mut p = sim.params().clone();
    p.design.teeth_pinion += 1;
    p.design.mesh_damping_ratio = 0.1; // a tunable change in the same call: also not taken
    match sim.retune(p) {
        Err(ParamError::Fixed { field }) => assert_eq!(field, "teeth_pinion"),
        other => panic!("expected ParamError::Fixed, got {other:?}"),
    }
    let message = ParamError::Fixed {
        field: "teeth_pinion",
    }
    .to_string();
    assert!(message.contains("`teeth_pinion` is fixed") && message.contains("mesh_damping_ratio"));
    assert_eq!(bytes_and_outputs(&sim), before);

    let mut p = sim.params().clone();
    p.design.mesh_damping_ratio = -0.5;
    let e = sim.retune(p).unwrap_err().to_string();
    assert!(e.contains("mesh_damping_ratio"), "{e}");
    assert_eq!(bytes_and_outputs(&sim), before);
}

#[test]
fn the_state_carries_over_and_the_force_changes_by_the_new_damping_alone() {
    let mut sim = Simulator::new(Params::default()).unwrap();
    sim.advance_to(3e-3).unwrap();
    let before = sim.outputs();
    let counters = sim.counters();
    let c_old = gearpair_core::derived::derived_values(sim.params()).unwrap();
    let mut p = sim.params().clone();
    p.design.mesh_damping_ratio = 0.05;
    sim.retune(p).unwrap();
    let after = sim.outputs();
    assert_eq!(sim.time(), 3e-3);
    assert_eq!(sim.counters().steps, counters.steps);
    assert_eq!(sim.counters().contact_losses, counters.contact_losses);
    for (name, a, b) in [
        ("dte", before.dte, after.dte),
        ("x_p", before.x_p, after.x_p),
        ("theta_g", before.theta_g, after.theta_g),
        (
            "energy_dissipated",
            before.energy_dissipated,
            after.energy_dissipated,
        ),
        ("work_torques", before.work_torques, after.work_torques),
    ] {
        assert_eq!(a.to_bits(), b.to_bits(), "{name} must carry over");
    }
    // F = k f + c_m f₁ with the state unchanged: the force changes by Δc_m f₁ alone, and
    // with fixed backlash f₁ = δ̇.
    let index = gearpair_core::derived::DERIVED
        .iter()
        .position(|d| d.name == "mesh_damping")
        .unwrap();
    let c_new = gearpair_core::derived::derived_values(sim.params()).unwrap()[index];
    let change = (c_new - c_old[index]) * before.dte_rate;
    assert!(
        change.abs() > 1e-3,
        "the state must move to tell the damping: {change} N"
    );
    assert!(
        (after.mesh_force - before.mesh_force - change).abs() <= 1e-9 * before.mesh_force.abs(),
        "force {} → {}, expected a change of {change} N",
        before.mesh_force,
        after.mesh_force
    );
    // The run goes on with the new value, and chunking still changes nothing.
    let mut chunked = sim.clone();
    sim.advance_to(6e-3).unwrap();
    for k in 1..=30 {
        chunked.advance_to(3e-3 + k as f64 * 1e-4).unwrap();
    }
    assert_eq!(sim.serialize_state(), chunked.serialize_state());
}

#[test]
fn a_larger_backlash_opens_the_mesh_at_once() {
    let mut sim = Simulator::new(Params::default()).unwrap();
    sim.advance_to(2e-3).unwrap();
    let o = sim.outputs();
    assert_eq!(o.contact, Contact::Drive);
    let losses = o.contact_losses;
    let mut p = sim.params().clone();
    p.design.backlash_nominal = o.dte + 5e-6; // beyond the present transmission error
    sim.retune(p).unwrap();
    let o = sim.outputs();
    assert_eq!(o.contact, Contact::Separated);
    assert_eq!(o.mesh_force, 0.0);
    assert_eq!(
        o.contact_losses, losses,
        "a retune is not a contact loss of the dynamics"
    );
    // The teeth drift into contact again under the torque.
    sim.advance_to(8e-3).unwrap();
    assert_eq!(sim.outputs().contact, Contact::Drive);
}

#[test]
fn energy_balances_across_a_change_of_the_damping() {
    // Constant stiffness, no transmission error (the energy test's configuration): work of
    // the torques minus dissipation equals the change of kinetic plus elastic energy, also
    // when the damping ratios change during the run.
    let mut p = linear_params();
    p.initial.initial_state = InitialState::Rest;
    p.operating_point.drive_torque = 20.0;
    p.design.mesh_damping_ratio = 0.02;
    p.solver.rel_tol = 1e-10;
    p.solver.abs_tol = 1e-16;
    let mut sim = Simulator::new(p).unwrap();
    let e0 = sim.outputs().energy_kinetic + sim.outputs().energy_elastic;
    sim.advance_to(0.025).unwrap();
    let mut p = sim.params().clone();
    p.design.mesh_damping_ratio = 0.05;
    p.design.bearing_damping_ratio = 0.1;
    sim.retune(p).unwrap();
    sim.advance_to(0.05).unwrap();
    let o = sim.outputs();
    assert!(
        o.contact_losses >= 5,
        "expected rebounds, got {}",
        o.contact_losses
    );
    let balance =
        (o.energy_kinetic + o.energy_elastic - e0) - (o.work_torques - o.energy_dissipated);
    let scale = o.work_torques.abs().max(o.energy_dissipated);
    assert!(
        balance.abs() < 1e-7 * scale,
        "energy imbalance {balance:e} J of {scale:e} J"
    );
}

#[test]
fn calculated_quantities_marked_tunable_are_those_that_follow_a_tunable_parameter() {
    use gearpair_core::derived::{DERIVED, derived_values};
    for backlash in [
        BacklashModel::Fixed,
        BacklashModel::TimeVarying,
        BacklashModel::TimeVaryingConsistent,
    ] {
        let mut base = Params::default();
        base.design.backlash_model = backlash;
        let reference = derived_values(&base).unwrap();
        let mut follows = vec![false; DERIVED.len()];
        for p in gearpair_core::PARAMETERS.iter().filter(|p| p.tunable) {
            let mut changed = base.clone();
            let gearpair_core::Value::Real(x) = (p.get)(&base) else {
                panic!("tunable `{}` is not real", p.name)
            };
            (p.set)(&mut changed, gearpair_core::Value::Real(x * 1.5 + 1e-6)).unwrap();
            for (i, v) in derived_values(&changed).unwrap().iter().enumerate() {
                follows[i] |= v.to_bits() != reference[i].to_bits();
            }
        }
        for (d, f) in DERIVED.iter().zip(follows) {
            assert_eq!(
                d.tunable, f,
                "{backlash:?}: `{}` is marked tunable = {} but follows a tunable parameter: {f}",
                d.name, d.tunable
            );
        }
    }
}
