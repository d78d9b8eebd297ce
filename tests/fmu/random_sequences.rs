//! Random FMI call sequences through the real shared library (proptest), with the
//! invariants of `crate::fmu_harness::sequence`: no crash, no escaping panic, no NaN after an
//! fmi2OK step, every error logged, illegal calls refused without a state change.
//!
//! The default is 2,000 sequences of up to 64 calls (≈ 10 s in a debug build); set
//! `PROPTEST_CASES` for more. The long run is `examples/fmu_fuzz.rs` or the libFuzzer
//! target in `fuzz/` (docs/fmu.md, "Robustness").

use crate::fmu_common::cdylib_path;
use crate::fmu_harness::sequence::{Fns, Model, Runner, Stats};
use proptest::prelude::*;
use std::sync::{Mutex, OnceLock};

fn fns() -> &'static Fns {
    static LIB: OnceLock<(libloading::Library, Fns)> = OnceLock::new();
    &LIB.get_or_init(|| {
        // SAFETY: our own FMU binary.
        let lib = unsafe { libloading::Library::new(cdylib_path()) }.unwrap();
        // SAFETY: the symbols are the FMI 2.0 functions.
        let fns = unsafe {
            Fns::resolve(|name| {
                lib.get::<*const std::ffi::c_void>(name)
                    .map(|s| *s)
                    .unwrap_or(std::ptr::null())
            })
        };
        (lib, fns)
    })
    .1
}

fn model() -> &'static Model {
    static M: OnceLock<Model> = OnceLock::new();
    M.get_or_init(Model::new)
}

#[test]
fn random_call_sequences_keep_the_invariants() {
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);
    // A fixed seed: the suite runs the same sequences every time (a failure reproduces,
    // CI is not flaky); GEARPAIR_PROPTEST_SEED explores others.
    let seed: u64 = std::env::var("GEARPAIR_PROPTEST_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x5350_4752);
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    let config = Config {
        cases,
        // The interpreter panics with the whole call trace; shrinking makes it short.
        max_shrink_iters: 2000,
        failure_persistence: None,
        ..Config::default()
    };
    let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &key);
    let mut runner = TestRunner::new_with_rng(config, rng);
    let total = Mutex::new(Stats::default());
    let result = runner.run(&prop::collection::vec(any::<u8>(), 0..400), |data| {
        let mut r = Runner::new(fns(), model());
        r.run(&data);
        total.lock().unwrap().add(&r.stats);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let t = *total.lock().unwrap();
    eprintln!("random sequences (seed {seed}): {t:?}");
    // The sequences exercise what they should: stepping, errors, illegal calls.
    assert!(t.sequences >= cases as u64);
    assert!(t.steps_ok > t.sequences / 4, "{t:?}");
    assert!(t.illegal > t.sequences, "{t:?}");
}

#[test]
fn a_lifecycle_sequence_runs() {
    // A hand-written byte sequence that must reach stepping: checks that the decoder
    // produces meaningful sequences at all (instantiate, setup, enter, exit, steps).
    // Instantiate (name, loggingOn), then per call: slot, code, arguments.
    let mut data = vec![0u8, 0];
    data.extend_from_slice(&[0, 2, 0, 0, 0]); // fmi2SetupExperiment(start 0, no stop)
    data.extend_from_slice(&[0, 4]); // fmi2EnterInitializationMode
    data.extend_from_slice(&[0, 6]); // fmi2ExitInitializationMode
    for _ in 0..5 {
        data.extend_from_slice(&[0, 9, 0, 0, 0]); // fmi2DoStep(now, 1e-4)
    }
    let mut r = Runner::new(fns(), model());
    r.run(&data);
    assert!(r.stats.steps_ok >= 5, "{:?}", r.stats);
}
