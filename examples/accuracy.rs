//! Accuracy and cost of one simulated second at 1500 rpm (time-varying backlash) versus
//! tolerance: max |DTE − reference| against a run 1000× tighter.
use gearpair_core::{BacklashModel, Params, Simulator};
use std::time::Instant;

fn run(p: &Params, n: usize) -> (Vec<f64>, f64, u64) {
    let mut sim = Simulator::new(p.clone()).unwrap();
    let t0 = Instant::now();
    let mut out = Vec::with_capacity(n);
    for i in 1..=n {
        sim.advance_to(i as f64 / n as f64).unwrap();
        out.push(sim.outputs().dte);
    }
    (out, t0.elapsed().as_secs_f64(), sim.counters().steps)
}

fn main() {
    let mut base = Params::default();
    base.design.backlash_model = BacklashModel::TimeVarying;
    let n = 2000;
    let max_step: f64 = std::env::var("MAX_STEP").map_or(0.0, |v| v.parse().unwrap());
    for (rt, at) in [(1e-6, 1e-10), (1e-6, 1e-9), (1e-5, 1e-8), (1e-4, 1e-7)] {
        let mut p = base.clone();
        p.solver.rel_tol = rt;
        p.solver.abs_tol = at;
        p.solver.max_step = max_step;
        let (d, secs, steps) = run(&p, n);
        let (r, _, _) = run(
            &Params {
                solver: gearpair_core::params::SolverSettings {
                    rel_tol: rt * 1e-3,
                    abs_tol: at * 1e-3,
                    ..base.clone().solver
                },
                ..base.clone()
            },
            n,
        );
        let err = d
            .iter()
            .zip(&r)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        println!(
            "rtol {rt:e} atol {at:e}: {:.1} ms, {steps} steps, max DTE err {err:.3e} m = {:.2e} b0",
            secs * 1e3,
            err / 1e-4
        );
    }
}
