//! Threads and many instances, through the real shared library: 8 instances stepped
//! concurrently on 8 threads give the same bits as the same runs one after another;
//! 10,000 instantiate / initialise / step / free cycles in one process without growth;
//! and the master errors the standard forbids (two calls on one instance at the same
//! time, freeing an instance while another thread steps it) do not crash.

use crate::fmu_common::{Api, cdylib_path};
use crate::fmu_harness::real_vrs;
use fmi_rs::fmi2::types::*;
use std::sync::{Barrier, OnceLock};

fn api() -> &'static Api {
    static API: OnceLock<Api> = OnceLock::new();
    API.get_or_init(|| Api::load(&cdylib_path()))
}

/// Run `k` of 8 distinct runs (other backlash models, torques, speed changes, a state
/// round trip on the way); returns the bits of every Real variable after every step.
fn run(k: usize, steps: usize, barrier: Option<&Barrier>) -> Vec<u64> {
    let fmu = api().instantiate(&format!("thread{k}"));
    assert_eq!(
        fmu.set_integer(&["backlash_model"], &[(k % 3) as i32]),
        fmi2Status::Ok
    );
    assert_eq!(
        fmu.set_real(
            &["drive_torque", "backlash_nominal"],
            &[5.0 + k as f64, 2e-5 * (1 + k) as f64]
        ),
        fmi2Status::Ok
    );
    fmu.initialize();
    let vrs = real_vrs();
    let mut bits = vec![];
    let mut t = 0.0;
    for j in 0..steps {
        if let Some(b) = barrier
            && j % 20 == 0
        {
            // Keep the threads in lock step so that they really run at the same time.
            b.wait();
        }
        if j == 25 {
            assert_eq!(
                fmu.set_real(&["pinion_speed"], &[120.0 + 10.0 * k as f64]),
                fmi2Status::Ok
            );
            let s = fmu.get_state();
            let bytes = fmu.serialize(s);
            fmu.free_state(s);
            let d = fmu.deserialize(&bytes).unwrap();
            assert_eq!(fmu.set_state(d), fmi2Status::Ok);
            fmu.free_state(d);
        }
        assert_eq!(fmu.do_step(t, 1e-4), fmi2Status::Ok, "{:?}", fmu.messages());
        t += 1e-4;
        bits.extend(fmu.get_real_vrs(&vrs).unwrap().iter().map(|x| x.to_bits()));
    }
    bits
}

#[test]
fn eight_threads_give_the_bits_of_eight_sequential_runs() {
    const STEPS: usize = 200;
    let sequential: Vec<Vec<u64>> = (0..8).map(|k| run(k, STEPS, None)).collect();
    // The runs differ from each other (else the comparison proves little).
    for k in 1..8 {
        assert_ne!(sequential[k], sequential[0], "run {k}");
    }
    let barrier = Barrier::new(8);
    let concurrent: Vec<Vec<u64>> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..8)
            .map(|k| {
                let b = &barrier;
                s.spawn(move || run(k, STEPS, Some(b)))
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for k in 0..8 {
        assert!(
            concurrent[k] == sequential[k],
            "run {k} differs on a thread"
        );
    }
    // Reversed order, one thread: still the same bits (no hidden shared state).
    for k in (0..8).rev() {
        assert!(run(k, 50, None)[..] == sequential[k][..50 * real_vrs().len()]);
    }
}

/// Resident set size of this process in bytes.
fn rss() -> u64 {
    let s = std::fs::read_to_string("/proc/self/statm").unwrap();
    let pages: u64 = s.split_whitespace().nth(1).unwrap().parse().unwrap();
    pages * 4096
}

#[test]
fn ten_thousand_cycles_in_one_process() {
    // Every 100th cycle runs the default model; the others the harmonic stiffness model,
    // whose simulator is ~15 times cheaper to build (the potential-energy curve costs
    // ~4 ms per fmi2ExitInitializationMode in a debug build): the FMU side of a cycle is
    // the same, and the test stays within seconds.
    const CYCLES: usize = 10_000;
    let vrs = real_vrs();
    let mut reference: [Option<Vec<u64>>; 2] = [None, None];
    let mut rss_after_warmup = 0;
    for i in 0..CYCLES {
        let fmu = api().instantiate("cycle");
        let default = i % 100 == 0;
        if !default {
            assert_eq!(fmu.set_integer(&["stiffness_model"], &[2]), fmi2Status::Ok);
            assert_eq!(
                fmu.set_real(&["mesh_stiffness_mean"], &[1.8e8]),
                fmi2Status::Ok
            );
        }
        fmu.initialize();
        assert_eq!(fmu.do_step(0.0, 1e-4), fmi2Status::Ok);
        assert_eq!(fmu.do_step(1e-4, 1e-4), fmi2Status::Ok);
        let out: Vec<u64> = fmu
            .get_real_vrs(&vrs)
            .unwrap()
            .iter()
            .map(|x| x.to_bits())
            .collect();
        match &reference[default as usize] {
            None => reference[default as usize] = Some(out),
            Some(r) => assert!(*r == out, "cycle {i} differs"),
        }
        if i % 3 == 0 {
            // A state the master does not free: fmi2FreeInstance must.
            let s = fmu.get_state();
            let _ = fmu.serialize(s);
        }
        drop(fmu); // fmi2FreeInstance
        if i == 500 {
            rss_after_warmup = rss();
        }
    }
    let growth = rss().saturating_sub(rss_after_warmup);
    eprintln!(
        "{CYCLES} cycles: resident set grew by {} kB after the first 500",
        growth / 1024
    );
    // A leaked instance holds its simulator and states (tens of kB): 9,500 leaks would
    // be hundreds of MB.
    assert!(growth < 16 << 20, "resident set grew by {growth} bytes");
}

#[test]
fn concurrent_calls_on_one_instance_are_refused_not_raced() {
    // FMI 2.0 forbids two calls on one instance at the same time; a master that does it
    // anyway gets fmi2Error for the second call, and the first completes correctly.
    let reference = {
        let f = api().instantiate("ref");
        f.initialize();
        f.run(0.0, 1e-4, 200);
        f.all_reals()
    };
    let fmu = api().instantiate("shared");
    fmu.initialize();
    let c = fmu.c as usize;
    let vrs = real_vrs();
    let (mut busy, mut ok) = (0, 0);
    let start = Barrier::new(2);
    std::thread::scope(|s| {
        let go = &start;
        let stepper = s.spawn(move || {
            go.wait();
            let mut t = 0.0;
            for _ in 0..200 {
                // SAFETY: a live instance (freed only after the scope).
                let st = unsafe { (api().fmi2DoStep)(c as fmi2Component, t, 1e-4, 0) };
                if st == fmi2Status::Ok {
                    t += 1e-4;
                }
            }
            t
        });
        start.wait();
        loop {
            let mut out = vec![0.0; vrs.len()];
            // SAFETY: as above; arrays of vrs.len() elements.
            let st = unsafe {
                (api().fmi2GetReal)(
                    c as fmi2Component,
                    vrs.as_ptr(),
                    vrs.len(),
                    out.as_mut_ptr(),
                )
            };
            match st {
                fmi2Status::Ok => {
                    assert!(out.iter().all(|x| x.is_finite()));
                    ok += 1;
                }
                _ => busy += 1,
            }
            if stepper.is_finished() {
                break;
            }
        }
        let t = stepper.join().unwrap();
        // Steps refused because the reader held the instance were not taken; take them now.
        let done = (t / 1e-4).round() as usize;
        fmu.run(t, 1e-4, 200 - done);
    });
    assert_eq!(fmu.all_reals(), reference, "the instance is intact");
    let msgs = fmu.messages();
    if busy > 0 {
        assert!(
            msgs.iter()
                .any(|m| m.contains("another call on this instance")),
            "{msgs:?}"
        );
    }
    eprintln!("concurrent misuse: {ok} reads OK, {busy} refused as busy");
}

#[test]
fn freeing_an_instance_while_another_thread_steps_it_does_not_crash() {
    for round in 0..20 {
        let fmu = api().instantiate("victim");
        fmu.initialize();
        let c = fmu.c as usize;
        std::thread::scope(|s| {
            let stepper = s.spawn(move || {
                let mut t = 0.0;
                let mut refused = 0;
                for _ in 0..200 {
                    // SAFETY: a handle; after the free it is unknown and refused.
                    match unsafe { (api().fmi2DoStep)(c as fmi2Component, t, 1e-4, 0) } {
                        fmi2Status::Ok => t += 1e-4,
                        _ => refused += 1,
                    }
                }
                refused
            });
            // Free it somewhere in the middle of the stepping.
            for _ in 0..(round * 50) {
                std::hint::spin_loop();
            }
            // SAFETY: the handle; freeing twice (here and in Drop) is ignored.
            unsafe { (api().fmi2FreeInstance)(c as fmi2Component) };
            stepper.join().unwrap();
        });
        // SAFETY: the handle is dead: every call is refused.
        assert_eq!(
            unsafe { (api().fmi2DoStep)(fmu.c, 0.0, 1e-4, 0) },
            fmi2Status::Error
        );
    }
}
