//! Writing the `simulate` time series: the former CSV writer against the current CSV and
//! `.npy` writers, in one process on the same rows (`cargo bench --bench output`).
//!
//! Each benchmark writes 2000 real rows (39 columns, 0.02 s at 1500 rpm) into memory, so
//! the figures are the formatting cost alone, without the disk. The former writer is the
//! baseline (`output_former.rs`). Criterion runs the three one after the other, so load
//! from other processes can shift their ratio; `benches/output_paired.rs` alternates them
//! and reports the median of paired ratios.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use gearpair_analysis::output::timeseries::{CsvTimeSeries, NpyTimeSeries};
use gearpair_core::{Outputs, Params, Simulator};
use std::hint::black_box;
use std::io::{Cursor, Write};

pub fn rows() -> Vec<Outputs> {
    let mut sim = Simulator::new(Params::default()).unwrap();
    let mut v = vec![sim.outputs()];
    for k in 1..2000 {
        sim.advance_to(k as f64 * 1e-5).unwrap();
        v.push(sim.outputs());
    }
    v
}

#[path = "output_former.rs"]
mod former;

fn bench_writers(c: &mut Criterion) {
    let rows = rows();
    let values = rows.len() as u64 * 39;
    let mut g = c.benchmark_group("simulate_output_2000_rows");
    g.throughput(Throughput::Elements(values));
    let mut buf: Vec<u8> = Vec::with_capacity(16 << 20);
    g.bench_function("csv_former", |b| {
        let mut line = String::with_capacity(1024);
        b.iter(|| {
            buf.clear();
            for o in &rows {
                former::write_row(&mut buf, &mut line, o).unwrap();
            }
            black_box(buf.len())
        })
    });
    g.bench_function("csv", |b| {
        b.iter(|| {
            buf.clear();
            let mut w = CsvTimeSeries::new(&mut buf, &rows[0]).unwrap();
            for o in &rows {
                w.write(o).unwrap();
            }
            w.finish().unwrap().flush().unwrap();
            black_box(buf.len())
        })
    });
    g.bench_function("npy", |b| {
        b.iter(|| {
            buf.clear();
            let mut w = NpyTimeSeries::new(Cursor::new(&mut buf), &rows[0]).unwrap();
            for o in &rows {
                w.write(o).unwrap();
            }
            w.finish().unwrap();
            black_box(buf.len())
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    // No plots: criterion's plotting needs system fonts, which this machine lacks.
    config = Criterion::default().without_plots();
    targets = bench_writers
}
criterion_main!(benches);
