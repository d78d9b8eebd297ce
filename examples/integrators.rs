//! A/B benchmark of the integrators (`integrator = dormand_prince` / `exponential`), medians
//! in one process, alternating the two in every round (this machine is shared: figures
//! measured at different moments are not comparable).
//!
//! `cargo run --release --example integrators -- [--rounds N] [--accuracy]`
//!
//! First the cost of building the propagators: one zone and mode of the rectangular
//! stiffness (exact), and all of one run at 1500 rpm for the potential-energy and harmonic
//! stiffness (Magnus, `exponential/varying.rs`), with the cost of 10 simulated seconds, over
//! which the build is amortised; the same, with the steps per simulated second, for the
//! time-varying backlash models with rectangular and constant stiffness (the semilinear
//! ETD2 propagation, `exponential/semilinear.rs`).
//!
//! For each backlash and stiffness model at 1500 rpm, default tolerances: one simulated
//! second in one `advance_to`, and the same second advanced in chunks of h = 1e-4 s and
//! 1e-3 s with the outputs read after each (what `fmi2DoStep` does). Prints the median wall
//! times and the ratio DP / exponential; a model the exponential integrator does not handle
//! runs Dormand–Prince under both settings (ratio ≈ 1). With `--accuracy`, also the largest
//! DTE difference of each against Dormand–Prince at rel_tol 1e-12, abs_tol 1e-15 m over the
//! first 0.1 s, sampled every 1e-5 s.
use gearpair_core::{BacklashModel, IntegratorChoice, Params, Simulator, StiffnessModel};
use std::time::Instant;

fn params(b: BacklashModel, k: StiffnessModel, integ: IntegratorChoice) -> Params {
    let mut p = Params::default();
    p.design.backlash_model = b;
    p.design.stiffness_model = k;
    p.solver.integrator = integ;
    p
}

/// Wall time of advancing a fresh simulator over one second in chunks of `h` (None: one call).
fn run(fresh: &Simulator, h: Option<f64>) -> f64 {
    let mut sim = fresh.clone();
    let t0 = Instant::now();
    match h {
        None => sim.advance_to(1.0).unwrap(),
        Some(h) => {
            let n = (1.0 / h).round() as usize;
            let mut sink = 0.0;
            for i in 1..=n {
                sim.advance_to(i as f64 * h).unwrap();
                sink += sim.outputs().dte;
            }
            std::hint::black_box(sink);
        }
    }
    t0.elapsed().as_secs_f64()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn dte_error(p: &Params) -> f64 {
    let mut reference = p.clone();
    reference.solver.integrator = IntegratorChoice::DormandPrince;
    reference.solver.rel_tol = 1e-12;
    reference.solver.abs_tol = 1e-15;
    let mut a = Simulator::new(p.clone()).unwrap();
    let mut b = Simulator::new(reference).unwrap();
    a.set_max_steps_per_call(None);
    b.set_max_steps_per_call(None);
    let mut worst: f64 = 0.0;
    for i in 1..=10_000 {
        let t = i as f64 * 1e-5;
        a.advance_to(t).unwrap();
        b.advance_to(t).unwrap();
        worst = worst.max((a.outputs().dte - b.outputs().dte).abs());
    }
    worst
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let rounds: usize = args
        .iter()
        .position(|a| a == "--rounds")
        .map_or(5, |i| args[i + 1].parse().unwrap());
    let accuracy = args.iter().any(|a| a == "--accuracy");
    // The cost of the propagators of one zone and mode: advancing a fresh simulator by
    // 1 µs builds exactly one (rectangular stiffness, fixed backlash).
    let fresh = Simulator::new(params(
        BacklashModel::Fixed,
        StiffnessModel::Rectangular,
        IntegratorChoice::Exponential,
    ))
    .unwrap();
    let build: Vec<f64> = (0..rounds.max(5))
        .map(|_| {
            let mut s = fresh.clone();
            let t0 = Instant::now();
            s.advance_to(1e-6).unwrap();
            t0.elapsed().as_secs_f64()
        })
        .collect();
    println!(
        "one propagator (zone, mode, inputs) built: {:.1} µs (median)",
        median(build) * 1e6
    );
    for k in [StiffnessModel::PotentialEnergy, StiffnessModel::Harmonic] {
        let mut fresh = [
            IntegratorChoice::DormandPrince,
            IntegratorChoice::Exponential,
        ]
        .map(|i| Simulator::new(params(BacklashModel::Fixed, k, i)).unwrap());
        for s in fresh.iter_mut() {
            s.set_max_steps_per_call(None);
        }
        // The propagators of the drive-flank mode, one per zone: built by the end of the
        // first mesh period (≈ 1.5 ms at 1500 rpm).
        let (mut build, mut ten_dp, mut ten_ex, mut steps_ex) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for _ in 0..rounds.max(3) {
            let mut s = fresh[1].clone();
            let t0 = Instant::now();
            s.advance_to(1.5e-3).unwrap();
            build.push(t0.elapsed().as_secs_f64());
            let mut d = fresh[0].clone();
            let t0 = Instant::now();
            d.advance_to(10.0).unwrap();
            ten_dp.push(t0.elapsed().as_secs_f64());
            let mut e = fresh[1].clone();
            let t0 = Instant::now();
            e.advance_to(10.0).unwrap();
            ten_ex.push(t0.elapsed().as_secs_f64());
            steps_ex.push(e.counters().steps as f64);
        }
        let (ten_dp, ten_ex) = (median(ten_dp), median(ten_ex));
        println!(
            "fixed, {}: first mesh period (propagators built) {:.2} ms; 10 s: DP {:.1} ms, exponential {:.1} ms ({:.2}x, {:.0} steps)",
            k.name(),
            median(build) * 1e3,
            ten_dp * 1e3,
            ten_ex * 1e3,
            ten_dp / ten_ex,
            median(steps_ex)
        );
    }
    // The time-varying backlash models with a stiffness constant in a zone (the semilinear
    // ETD2 propagation, `exponential/semilinear.rs`): the first mesh period (the drive
    // mode's propagators built), one fresh second and 10 s in one call, and the steps per
    // simulated second, against Dormand–Prince, alternating.
    for b in [
        BacklashModel::TimeVarying,
        BacklashModel::TimeVaryingConsistent,
    ] {
        for k in [StiffnessModel::Rectangular, StiffnessModel::Constant] {
            let mut fresh = [
                IntegratorChoice::DormandPrince,
                IntegratorChoice::Exponential,
            ]
            .map(|i| Simulator::new(params(b, k, i)).unwrap());
            for s in fresh.iter_mut() {
                s.set_max_steps_per_call(None);
            }
            let (mut build, mut one, mut ten, mut steps) = (
                Vec::new(),
                [Vec::new(), Vec::new()],
                [Vec::new(), Vec::new()],
                [Vec::new(), Vec::new()],
            );
            for _ in 0..rounds.max(3) {
                let mut s = fresh[1].clone();
                let t0 = Instant::now();
                s.advance_to(1.5e-3).unwrap();
                build.push(t0.elapsed().as_secs_f64());
                for i in 0..2 {
                    let mut s = fresh[i].clone();
                    let t0 = Instant::now();
                    s.advance_to(1.0).unwrap();
                    one[i].push(t0.elapsed().as_secs_f64());
                    let mut s = fresh[i].clone();
                    let t0 = Instant::now();
                    s.advance_to(10.0).unwrap();
                    ten[i].push(t0.elapsed().as_secs_f64());
                    steps[i].push(s.counters().steps as f64 / 10.0);
                }
            }
            let [one_dp, one_ex] = one.map(median);
            let [ten_dp, ten_ex] = ten.map(median);
            let [steps_dp, steps_ex] = steps.map(median);
            println!(
                "{}, {}: first mesh period {:.2} ms; 1 s: DP {:.1} / exp {:.1} ms ({:.2}x); 10 s: DP {:.1} / exp {:.1} ms ({:.2}x); steps per s: DP {:.0}, exp {:.0}",
                b.name(),
                k.name(),
                median(build) * 1e3,
                one_dp * 1e3,
                one_ex * 1e3,
                one_dp / one_ex,
                ten_dp * 1e3,
                ten_ex * 1e3,
                ten_dp / ten_ex,
                steps_dp,
                steps_ex
            );
        }
    }
    println!(
        "median of {rounds} rounds, DP and exponential alternating; 1 s at 1500 rpm, default tolerances"
    );
    println!(
        "{:<24} {:<18} {:>26} {:>26} {:>26}",
        "backlash",
        "stiffness",
        "one call: DP / exp (ratio)",
        "h=1e-4: DP / exp (ratio)",
        "h=1e-3: DP / exp (ratio)"
    );
    for b in [
        BacklashModel::Fixed,
        BacklashModel::TimeVarying,
        BacklashModel::TimeVaryingConsistent,
    ] {
        for k in [
            StiffnessModel::PotentialEnergy,
            StiffnessModel::Rectangular,
            StiffnessModel::Harmonic,
            StiffnessModel::Constant,
        ] {
            let mut sims = Vec::new();
            for integ in [
                IntegratorChoice::DormandPrince,
                IntegratorChoice::Exponential,
            ] {
                let mut s = Simulator::new(params(b, k, integ)).unwrap();
                s.set_max_steps_per_call(None);
                sims.push(s);
            }
            let mut cells = Vec::new();
            for h in [None, Some(1e-4), Some(1e-3)] {
                let (mut dp, mut ex) = (Vec::new(), Vec::new());
                for _ in 0..rounds {
                    dp.push(run(&sims[0], h));
                    ex.push(run(&sims[1], h));
                }
                let (dp, ex) = (median(dp), median(ex));
                cells.push(format!(
                    "{:.2} / {:.2} ms ({:.2}x)",
                    dp * 1e3,
                    ex * 1e3,
                    dp / ex
                ));
            }
            println!(
                "{:<24} {:<18} {:>26} {:>26} {:>26}",
                b.name(),
                k.name(),
                cells[0],
                cells[1],
                cells[2]
            );
            if accuracy {
                println!(
                    "    max |DTE - tight DP| over 0.1 s: DP {:.2e} m, exponential {:.2e} m",
                    dte_error(&params(b, k, IntegratorChoice::DormandPrince)),
                    dte_error(&params(b, k, IntegratorChoice::Exponential))
                );
            }
        }
    }
}
