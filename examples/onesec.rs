//! Times the core alone: `advance_to(duration)` from the initial state, median of N runs.
//! `cargo run --release --example onesec -- [--params FILE] [--duration S] [--repeat N]`
//! Prints the DTE at the end and, last, the median wall time in seconds (used by
//! `bench/scipy_baseline.py`).
use gearpair_core::{BacklashModel, Params, Simulator};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .map(|i| args[i + 1].clone())
    };
    let params = match value("--params") {
        Some(path) => Params::from_file(path.as_ref()).unwrap_or_else(|e| {
            eprintln!("error: {e}");
            std::process::exit(2)
        }),
        None => Params {
            design: gearpair_core::params::Design {
                backlash_model: BacklashModel::TimeVarying,
                ..Params::default().design
            },
            ..Params::default()
        },
    };
    let duration: f64 = value("--duration").map_or(1.0, |v| v.parse().unwrap());
    let repeat: usize = value("--repeat").map_or(5, |v| v.parse().unwrap());
    let mut fresh = Simulator::new(params).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    // One call of `--duration` simulated seconds, whatever its length: no work limit.
    fresh.set_max_steps_per_call(None);
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..repeat {
        let mut sim = fresh.clone();
        let t0 = Instant::now();
        sim.advance_to(duration).unwrap();
        times.push(t0.elapsed().as_secs_f64());
        last = Some(sim);
    }
    times.sort_by(f64::total_cmp);
    let sim = last.unwrap();
    let c = sim.counters();
    println!(
        "steps {} rejected {} rhs {} dte {:e}",
        c.steps,
        c.rejected,
        c.rhs_evals,
        sim.outputs().dte
    );
    println!("{}", times[times.len() / 2]);
}
