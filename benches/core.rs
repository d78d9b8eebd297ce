//! Benchmarks of the dynamics core: one right-hand-side evaluation, one mesh period and one
//! simulated second at 1500 rpm, for fixed and time-varying backlash (default accuracy).
//! Run: `cargo bench --bench core`. Figures quoted in the README are medians.

use criterion::{Criterion, criterion_group, criterion_main};
use gearpair_core::model::{Contact, Segment};
use gearpair_core::{BacklashModel, Params, Simulator};
use std::hint::black_box;

fn params(model: BacklashModel) -> Params {
    Params {
        design: gearpair_core::params::Design {
            backlash_model: model,
            ..Params::default().design
        },
        ..Params::default()
    }
}

fn bench_core(c: &mut Criterion) {
    for model in [BacklashModel::Fixed, BacklashModel::TimeVarying] {
        let name = model.name();
        let sim = Simulator::new(params(model)).unwrap();
        let y = sim.state();
        let inputs = sim.inputs();
        let seg = Segment {
            t0: 0.0,
            phase0: 0.0,
            zone_end: 0.5,
            zone_start: 0.0,
            angle0: 0.0,
            mesh_freq: 675.0,
            speed: inputs.speed,
            drive_torque: inputs.drive_torque,
            load_torque: inputs.load_torque,
        };
        let m = sim.model();
        c.bench_function(&format!("rhs/{name}"), |b| {
            b.iter(|| m.rhs(black_box(1e-4), black_box(&y), &seg, Contact::Drive))
        });
        let period = sim.mesh_period();
        c.bench_function(&format!("mesh_period_1500rpm/{name}"), |b| {
            b.iter_batched(
                || sim.clone(),
                |mut s| {
                    s.advance_to(period).unwrap();
                    s
                },
                criterion::BatchSize::SmallInput,
            )
        });
        let mut group = c.benchmark_group("one_second_1500rpm");
        group.sample_size(10);
        group.bench_function(name, |b| {
            b.iter_batched(
                || sim.clone(),
                |mut s| {
                    s.advance_to(1.0).unwrap();
                    s
                },
                criterion::BatchSize::LargeInput,
            )
        });
        group.finish();
    }
}

criterion_group! {
    name = benches;
    // No plots: criterion's plotter needs system fonts, which these machines lack.
    config = Criterion::default().without_plots();
    targets = bench_core
}
criterion_main!(benches);
