//! Cost of one communication step of the drivetrain component FMUs (Motor, Load, and the
//! TorsionalShaft for reference), in process through their `fmi_layer::Model`
//! implementations: the model's own work per `fmi2DoStep`, without the layer's handle lookup
//! and locking (common to every model) or a master's call overhead (`bench/fmpy_dostep.py`
//! measures a whole fmpy-driven step). Each case runs 21 batches of 20,000 steps of 1e-4 s
//! with the input changed before every step, as a master does; it prints the median and
//! the spread of the per-step time.
//!
//! Run: `cargo bench --bench components`.

use fmi_layer::{Context, Model, Phase};
use std::hint::black_box;
use std::time::Instant;

const H: f64 = 1e-4;
const BATCH: usize = 20_000;
const BATCHES: usize = 21;

fn vr<M: Model>(name: &str) -> u32 {
    M::info()
        .variables
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .vr
}

fn cx(phase: Phase, time: f64) -> Context {
    Context {
        phase,
        time,
        start_time: 0.0,
        interface: fmi_layer::Interface::CoSimulation,
    }
}

/// An initialised model with the given Integer and Real start values.
fn model<M: Model>(integers: &[(&str, i32)], reals: &[(&str, f64)]) -> M {
    let mut m = M::new();
    let init = cx(Phase::InitializationMode, 0.0);
    let ints: Vec<(u32, i32)> = integers.iter().map(|&(n, x)| (vr::<M>(n), x)).collect();
    let rs: Vec<(u32, f64)> = reals.iter().map(|&(n, x)| (vr::<M>(n), x)).collect();
    m.set_integer(&ints, &init).unwrap();
    m.set_real(&rs, &init).unwrap();
    m.exit_initialization_mode(&init).unwrap();
    m
}

/// Median and range of the per-step time (ns) of `step(model, k)` over the batches.
fn measure<M: Model>(name: &str, mut m: M, input: &str, amplitude: f64, offset: f64) {
    let input = vr::<M>(input);
    let mut t = 0.0;
    let mut per_step = Vec::with_capacity(BATCHES);
    for _ in 0..BATCHES {
        let start = Instant::now();
        for k in 0..BATCH {
            // A slowly varying input, like a coupled shaft's torque.
            let u = offset + amplitude * (k as f64 * 1e-3).sin();
            let c = cx(Phase::StepComplete, t);
            m.set_real(&[(input, u)], &c).unwrap();
            m.do_step(t + H, &c).unwrap();
            t += H;
        }
        per_step.push(start.elapsed().as_secs_f64() * 1e9 / BATCH as f64);
        black_box(&m);
    }
    per_step.sort_by(f64::total_cmp);
    println!(
        "{name:<44} median {:>8.1} ns per step (batches {:.1}–{:.1})",
        per_step[BATCHES / 2],
        per_step[0],
        per_step[BATCHES - 1]
    );
}

fn main() {
    // The motor near its operating point, loaded by a varying shaft torque.
    measure(
        "Motor droop (linear band)",
        model::<motor_fmu::Motor>(
            &[("torque_law", 0)],
            &[("speed_setpoint", 157.0), ("initial_speed", 147.0)],
        ),
        "shaft_torque",
        2.0,
        -10.0,
    );
    measure(
        "Motor droop (at the torque limit)",
        model::<motor_fmu::Motor>(
            &[("torque_law", 0)],
            &[("speed_setpoint", 1e9), ("torque_limit", 20.0)],
        ),
        "shaft_torque",
        2.0,
        -10.0,
    );
    measure(
        "Motor dc_motor, inductance 5 mH (exp of 4x4)",
        model::<motor_fmu::Motor>(
            &[("torque_law", 1)],
            &[("initial_speed", 150.0), ("initial_current", 20.0)],
        ),
        "shaft_torque",
        2.0,
        -10.0,
    );
    measure(
        "Motor dc_motor, no inductance",
        model::<motor_fmu::Motor>(
            &[("torque_law", 1)],
            &[("inductance", 0.0), ("initial_speed", 150.0)],
        ),
        "shaft_torque",
        2.0,
        -10.0,
    );
    measure(
        "Load quadratic (fan), spinning",
        model::<load_fmu::Load>(&[("load_law", 2)], &[("initial_speed", 100.0)]),
        "shaft_torque",
        2.0,
        15.0,
    );
    measure(
        "Load combined, spinning",
        model::<load_fmu::Load>(&[("load_law", 3)], &[("initial_speed", 100.0)]),
        "shaft_torque",
        2.0,
        15.0,
    );
    measure(
        "TorsionalShaft (algebraic, for reference)",
        model::<torsional_shaft_fmu::TorsionalShaft>(&[], &[]),
        "speed_a",
        1.0,
        100.0,
    );
}
