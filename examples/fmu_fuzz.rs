//! A long randomised run of FMI call sequences on the stable toolchain (the libFuzzer
//! target in `fuzz/` needs nightly and cargo-fuzz). Same interpreter and invariants as
//! `tests/fmu/random_sequences.rs`, but in-process and for as long as asked:
//!
//! ```text
//! cargo run --release --example fmu_fuzz -- --seconds 600            # 10 minutes
//! cargo run --release --example fmu_fuzz -- --sequences 100000 --seed 7
//! cargo run --release --example fmu_fuzz -- --replay <hex>          # one failing input
//! ```
//!
//! Inputs are random byte strings, half of them fresh and half mutations (bit flips,
//! byte changes, splices, truncations) of inputs that reached stepping, so that long
//! runs go deeper than independent random strings. An invariant violation stops the run
//! with the input; a panic inside the FMU (which it catches at its C boundary, so a master
//! sees fmi2Error) is recorded as a finding with its first input and the run goes on; the
//! exit status is 1 if there were findings.

#[path = "../tests/fmu_harness/sequence.rs"]
mod sequence;

use sequence::{Fns, Model, Runner, Stats};
use std::cell::RefCell;
use std::time::{Duration, Instant};

/// splitmix64: small, fast, reproducible from the seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }
}

fn mutate(rng: &mut Rng, base: &[u8], pool: &[Vec<u8>]) -> Vec<u8> {
    let mut v = base.to_vec();
    for _ in 0..1 + rng.below(4) {
        match rng.below(5) {
            0 if !v.is_empty() => {
                let i = rng.below(v.len());
                v[i] ^= 1 << rng.below(8);
            }
            1 if !v.is_empty() => {
                let i = rng.below(v.len());
                v[i] = rng.next() as u8;
            }
            2 => {
                let i = rng.below(v.len() + 1);
                let len = 1 + rng.below(16);
                let extra = rng.bytes(len);
                v.splice(i..i, extra);
            }
            3 if !pool.is_empty() => {
                // Splice: the head of this input, the tail of another.
                let other = &pool[rng.below(pool.len())];
                let i = rng.below(v.len() + 1);
                let j = rng.below(other.len() + 1);
                v.truncate(i);
                v.extend_from_slice(&other[j..]);
            }
            _ => {
                let n = rng.below(v.len() + 1);
                v.truncate(n);
            }
        }
    }
    v.truncate(600);
    v
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len() / 2)
        .map(|i| u8::from_str_radix(&s[2 * i..2 * i + 2], 16).expect("hex input"))
        .collect()
}

/// Panics inside the FMU by the first project frame: (count, message, first input).
static FINDINGS: std::sync::Mutex<std::collections::BTreeMap<String, (u64, String, String)>> =
    std::sync::Mutex::new(std::collections::BTreeMap::new());

thread_local! {
    static CURRENT: RefCell<Vec<u8>> = const { RefCell::new(Vec::new()) };
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let fns = Fns::in_process();
    let model = Model::new();
    if let Some(h) = arg("--replay") {
        // No abort here: a panic the FMU catches shows as fmi2Error in the trace.
        let mut r = Runner::new(&fns, &model);
        r.run(&unhex(&h));
        for line in r.trace() {
            println!("{line}");
        }
        println!("replay: no invariant violated");
        return;
    }
    let seconds: Option<f64> = arg("--seconds").map(|s| s.parse().expect("--seconds N"));
    let limit: u64 = arg("--sequences")
        .map(|s| s.parse().expect("--sequences N"))
        .unwrap_or(if seconds.is_some() { u64::MAX } else { 20_000 });
    let seed: u64 = arg("--seed")
        .map(|s| s.parse().expect("--seed N"))
        .unwrap_or(1);
    let deadline = seconds.map(|s| Instant::now() + Duration::from_secs_f64(s));

    // An invariant of the interpreter breaks: print the input and stop. A panic inside
    // the FMU (which it catches at its C boundary and reports as fmi2Error): record it as
    // a finding, once per source location, and go on.
    std::panic::set_hook(Box::new(|info| {
        let input = CURRENT.with(|c| hex(&c.borrow()));
        let msg = info.to_string();
        if msg.contains("invariant violated") {
            eprintln!("{msg}\ninput: {input}\nreplay with: --replay {input}");
            std::process::abort();
        }
        let bt = std::backtrace::Backtrace::force_capture().to_string();
        // The first frame in this project's code names the bug better than the std
        // location of the panic.
        let site = bt
            .lines()
            .find(|l| l.contains("gearpair_core::") && !l.contains("fmi2::exports"))
            .unwrap_or("?")
            .trim()
            .to_owned();
        let mut f = FINDINGS.lock().unwrap_or_else(|e| e.into_inner());
        let e = f.entry(site).or_insert_with(|| (0, msg, input));
        e.0 += 1;
    }));

    let mut rng = Rng(seed);
    let mut pool: Vec<Vec<u8>> = vec![];
    let mut total = Stats::default();
    let started = Instant::now();
    let mut last_report = Instant::now();
    let mut n = 0u64;
    while n < limit && deadline.is_none_or(|d| Instant::now() < d) {
        let input = if pool.is_empty() || rng.below(2) == 0 {
            let len = rng.below(600);
            rng.bytes(len)
        } else {
            let base = pool[rng.below(pool.len())].clone();
            mutate(&mut rng, &base, &pool)
        };
        CURRENT.with(|c| c.borrow_mut().clone_from(&input));
        let mut r = Runner::new(&fns, &model);
        r.run(&input);
        let stats = r.stats;
        drop(r);
        if stats.steps_ok > 3 && pool.len() < 4096 {
            pool.push(input);
        }
        total.add(&stats);
        n += 1;
        if last_report.elapsed() > Duration::from_secs(30) {
            eprintln!(
                "{n} sequences, {:.0} s: {total:?}",
                started.elapsed().as_secs_f64()
            );
            last_report = Instant::now();
        }
    }
    println!(
        "fmu_fuzz: {n} sequences in {:.1} s, seed {seed}, no invariant violated: {total:?}",
        started.elapsed().as_secs_f64()
    );
    let f = FINDINGS.lock().unwrap_or_else(|e| e.into_inner());
    for (site, (count, msg, input)) in f.iter() {
        println!(
            "finding: {count} panics caught inside the FMU at {site}\n  {msg}\n  replay with: --replay {input}"
        );
    }
    if !f.is_empty() {
        std::process::exit(1);
    }
}
