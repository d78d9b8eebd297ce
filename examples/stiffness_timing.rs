//! Quick timing of `MeshStiffness::at` (no criterion): ns per call for each model.
//! Run optimised, e.g. `cargo run --release --example stiffness_timing`.

use gearpair_core::geometry::Geometry;
use gearpair_core::stiffness::MeshStiffness;
use gearpair_core::{Params, StiffnessModel};
use std::hint::black_box;
use std::time::Instant;

fn main() {
    let n: usize = 20_000_000;
    for model in StiffnessModel::ALL.iter().copied() {
        let mut p = Params::default();
        p.design.stiffness_model = model;
        let g = Geometry::new(&p).expect("default geometry");
        let t0 = Instant::now();
        let k = MeshStiffness::new(&p, &g).expect("default stiffness");
        let build = t0.elapsed();
        // An irrational phase increment visits every table interval in a scattered order,
        // like a simulation at an arbitrary speed would.
        let step = 0.618_033_988_749_894_9;
        let mut phase = 0.0f64;
        let mut acc = 0.0;
        let t1 = Instant::now();
        for _ in 0..n {
            phase += step;
            if phase >= 1.0 {
                phase -= 1.0;
            }
            acc += k.at(black_box(phase));
        }
        let dt = t1.elapsed();
        black_box(acc);
        println!(
            "{:>16}: {:6.2} ns per at() call (build {:.2} ms, mean {:.4e} N/m)",
            model.name(),
            dt.as_secs_f64() * 1e9 / n as f64,
            build.as_secs_f64() * 1e3,
            acc / n as f64
        );
    }
}
