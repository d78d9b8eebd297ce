//! The former CSV writer against the current CSV and `.npy` writers, alternated round by
//! round in one process, so that load from other processes hits all three alike
//! (`cargo bench --bench output_paired`). Prints the median time of each, per value, and
//! the median and range of the per-round ratios former / current.

use gearpair_analysis::output::timeseries::{CsvTimeSeries, NpyTimeSeries};
use gearpair_core::{Outputs, Params, Simulator};
use std::hint::black_box;
use std::io::{Cursor, Write};
use std::time::Instant;

#[path = "output_former.rs"]
mod former;

const ROUNDS: usize = 41;
/// Writes of the 2000 rows per timed sample (about 10 ms of work for the former writer).
const REPEAT: usize = 2;

fn rows() -> Vec<Outputs> {
    let mut sim = Simulator::new(Params::default()).unwrap();
    let mut v = vec![sim.outputs()];
    for k in 1..2000 {
        sim.advance_to(k as f64 * 1e-5).unwrap();
        v.push(sim.outputs());
    }
    v
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    // `cargo bench` passes `--bench`; any other argument (a criterion filter) is ignored.
    let rows = rows();
    let values = (rows.len() * 39 * REPEAT) as f64;
    let mut buf: Vec<u8> = Vec::with_capacity(16 << 20);
    let mut line = String::with_capacity(1024);
    let mut time = |f: &mut dyn FnMut(&mut Vec<u8>)| {
        let t = Instant::now();
        for _ in 0..REPEAT {
            buf.clear();
            f(&mut buf);
            black_box(buf.len());
        }
        t.elapsed().as_secs_f64() / values * 1e9
    };
    let (mut old, mut csv, mut npy) = (vec![], vec![], vec![]);
    for round in 0..=ROUNDS {
        let o = time(&mut |b| {
            for r in &rows {
                former::write_row(b, &mut line, r).unwrap();
            }
        });
        let c = time(&mut |b| {
            let mut w = CsvTimeSeries::new(&mut *b, &rows[0]).unwrap();
            for r in &rows {
                w.write(r).unwrap();
            }
            w.finish().unwrap().flush().unwrap();
        });
        let n = time(&mut |b| {
            let mut w = NpyTimeSeries::new(Cursor::new(&mut *b), &rows[0]).unwrap();
            for r in &rows {
                w.write(r).unwrap();
            }
            w.finish().unwrap();
        });
        // Round 0 warms the caches and the allocator.
        if round > 0 {
            old.push(o);
            csv.push(c);
            npy.push(n);
        }
    }
    let mut csv_ratio: Vec<f64> = old.iter().zip(&csv).map(|(o, c)| o / c).collect();
    let mut npy_ratio: Vec<f64> = old.iter().zip(&npy).map(|(o, n)| o / n).collect();
    let range = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        format!("{lo:.2}..{hi:.2}")
    };
    println!(
        "{ROUNDS} rounds of {} rows x 39 columns x {REPEAT}, ns per value (median):",
        rows.len()
    );
    println!("  former CSV  {:7.1}", median(&mut old));
    println!(
        "  CSV         {:7.1}   former / CSV: median {:.2}x (range {})",
        median(&mut csv),
        median(&mut csv_ratio.clone()),
        range(&csv_ratio)
    );
    csv_ratio.clear();
    println!(
        "  .npy        {:7.1}   former / .npy: median {:.2}x (range {})",
        median(&mut npy),
        median(&mut npy_ratio.clone()),
        range(&npy_ratio)
    );
    npy_ratio.clear();
}
