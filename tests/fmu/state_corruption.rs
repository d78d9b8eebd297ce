//! FMU states under abuse, through the C ABI: serialised buffers that are truncated,
//! bit-flipped, re-sealed after a change (so that the checksum does not catch it), from
//! another layout version or build, or from an instance with other parameters; and state
//! handles freed twice, used after free, used with another instance or after their
//! instance was freed.
//!
//! What the FMU guarantees (docs/fmu.md, "Robustness"): a buffer is accepted only if it
//! decodes completely into a state that a call sequence of this build could have made;
//! a handle that is not a live state of the instance is an error, never dereferenced.

use crate::fmu_common::{Api, Fmu, cdylib_path};
use crate::fmu_harness::*;
use fmi_rs::fmi2::types::*;
use std::sync::OnceLock;

fn api() -> &'static Api {
    static API: OnceLock<Api> = OnceLock::new();
    API.get_or_init(|| Api::load(&cdylib_path()))
}

/// An instance after 20 steps with the time-varying backlash model, and its serialised
/// state.
fn running() -> (Fmu<'static>, Vec<u8>) {
    let fmu = api().instantiate("state");
    assert_eq!(fmu.set_integer(&["backlash_model"], &[1]), fmi2Status::Ok);
    fmu.initialize();
    fmu.run(0.0, 1e-4, 20);
    let s = fmu.get_state();
    let b = fmu.serialize(s);
    fmu.free_state(s);
    (fmu, b)
}

fn deserialize_err(fmu: &Fmu, b: &[u8]) -> Vec<String> {
    fmu.clear_log();
    match fmu.deserialize(b) {
        Ok(s) => {
            fmu.free_state(s);
            panic!("accepted a bad buffer of {} bytes", b.len());
        }
        Err(st) => assert_eq!(st, fmi2Status::Error),
    }
    let msgs = fmu.messages();
    assert!(!msgs.is_empty(), "every error is logged");
    msgs
}

#[test]
fn every_truncation_and_every_bit_flip_is_refused() {
    let (fmu, b) = running();
    let n = b.len();
    let reference = fmu.all_reals();
    for len in 0..n {
        let msgs = deserialize_err(&fmu, &b[..len]);
        assert!(
            contains(&msgs, "truncated") || contains(&msgs, "empty") || contains(&msgs, "shorter"),
            "{len}: {msgs:?}"
        );
    }
    let mut flips = 0;
    for byte in 0..n {
        // Every bit of the header, one bit per byte of the body, plus a full-byte
        // inversion everywhere.
        let bits: Vec<u8> = if byte < HEADER_LEN {
            (0..8).map(|k| 1 << k).collect()
        } else {
            vec![1 << (byte % 8), 0xff]
        };
        for mask in bits {
            let mut bad = b.clone();
            bad[byte] ^= mask;
            deserialize_err(&fmu, &bad);
            flips += 1;
        }
    }
    // Nothing of that touched the instance.
    assert_eq!(fmu.all_reals(), reference);
    assert_eq!(phase_of(&fmu), St::StepComplete as u32);
    eprintln!("state buffer of {n} bytes: {n} truncations, {flips} flips refused");
    // A larger buffer is fine: the header gives the length.
    let mut longer = b.clone();
    longer.extend_from_slice(&[0x5a; 100]);
    let s = fmu
        .deserialize(&longer)
        .expect("trailing bytes are ignored");
    fmu.free_state(s);
}

#[test]
fn resealed_changes_are_refused_or_give_a_working_state() {
    // With the checksum recomputed, the decoder and the consistency checks are what
    // stand between a changed byte and the instance. A change may be accepted only if it
    // is a state a call sequence could have produced (e.g. another input value); then the
    // instance must keep working.
    let (fmu, b) = running();
    let (mut refused, mut accepted) = (0, 0);
    for byte in HEADER_LEN..b.len() {
        for mask in [0x01u8, 0x80, 0xff] {
            let mut bad = b.clone();
            bad[byte] ^= mask;
            reseal(&mut bad);
            fmu.clear_log();
            match fmu.deserialize(&bad) {
                Err(st) => {
                    assert_eq!(st, fmi2Status::Error);
                    assert!(!fmu.messages().is_empty());
                    refused += 1;
                }
                Ok(s) => {
                    accepted += 1;
                    // Restore into the original instance and step: no crash, finite
                    // outputs after fmi2OK, or a logged error.
                    assert_eq!(fmu.set_state(s), fmi2Status::Ok);
                    fmu.free_state(s);
                    // Where stepping is illegal (the state may be from before
                    // initialisation) the step is refused with a message.
                    let t = fmu.time();
                    {
                        fmu.clear_log();
                        match fmu.do_step(t, 1e-4) {
                            fmi2Status::Ok => {
                                let r = fmu.get_real_vrs(&real_vrs()).unwrap_or_else(|e| {
                                    panic!("byte {byte} mask {mask:#x}: {e:?} {:?}", fmu.messages())
                                });
                                assert!(r.iter().all(|x| x.is_finite()), "byte {byte}: {r:?}");
                            }
                            _ => assert!(!fmu.messages().is_empty()),
                        }
                    }
                    // Back to the original for the next case.
                    let d = fmu.deserialize(&b).unwrap_or_else(|e| {
                        panic!("byte {byte} mask {mask:#x}: {e:?} {:?}", fmu.messages())
                    });
                    assert_eq!(fmu.set_state(d), fmi2Status::Ok);
                    fmu.free_state(d);
                }
            }
        }
    }
    eprintln!("re-sealed single-byte changes: {refused} refused, {accepted} accepted and run");
    assert!(refused > 10 * accepted, "{refused} vs {accepted}");
}

#[test]
fn semantic_changes_are_refused_with_a_reason() {
    let (fmu, b) = running();
    let patch = |off: usize, bytes: &[u8]| {
        let mut x = b.clone();
        x[off..off + bytes.len()].copy_from_slice(bytes);
        reseal(&mut x);
        x
    };
    let f64_at = |off: usize| f64::from_le_bytes(b[off..off + 8].try_into().unwrap());
    // Body: phase u32, time f64, start f64, has_stop u8, stop f64, 3 inputs f64, stale u8.
    let off_time = OFF_PHASE + 4;
    let off_start = off_time + 8;
    let off_has_stop = off_start + 8;
    let off_stop = off_has_stop + 1;
    let off_inputs = off_stop + 8;
    assert!(
        (f64_at(off_time) - 2e-3).abs() < 1e-15,
        "layout as documented"
    );
    assert_eq!(f64_at(off_start), 0.0);
    for (what, bad, needle) in [
        (
            "phase 0",
            patch(OFF_PHASE, &0u32.to_le_bytes()),
            "invalid phase",
        ),
        (
            "phase 3",
            patch(OFF_PHASE, &3u32.to_le_bytes()),
            "invalid phase",
        ),
        (
            "StepInProgress",
            patch(OFF_PHASE, &8u32.to_le_bytes()),
            "never enters",
        ),
        (
            "StepCanceled",
            patch(OFF_PHASE, &32u32.to_le_bytes()),
            "never enters",
        ),
        (
            "Fatal",
            patch(OFF_PHASE, &256u32.to_le_bytes()),
            "never enters",
        ),
        (
            "EventMode (Model Exchange) into Co-Simulation",
            patch(OFF_PHASE, &512u32.to_le_bytes()),
            "other interface",
        ),
        (
            "ContinuousTimeMode (Model Exchange) into Co-Simulation",
            patch(OFF_PHASE, &1024u32.to_le_bytes()),
            "other interface",
        ),
        (
            "time NaN",
            patch(off_time, &f64::NAN.to_le_bytes()),
            "non-finite",
        ),
        (
            "time shifted",
            patch(off_time, &1.0f64.to_le_bytes()),
            "simulator time",
        ),
        (
            "start after time",
            patch(off_start, &1.0f64.to_le_bytes()),
            "before its start",
        ),
        (
            "stop before start",
            patch(off_has_stop, &[1, 0, 0, 0, 0, 0, 0, 0xf0, 0xbf]),
            "stop time",
        ),
        ("bool 2", patch(off_has_stop, &[2]), "boolean"),
        (
            "input inf",
            patch(off_inputs, &f64::INFINITY.to_le_bytes()),
            "non-finite",
        ),
        (
            "input changed",
            patch(off_inputs + 8, &11.0f64.to_le_bytes()),
            "inputs differ",
        ),
        ("flags", patch(OFF_FLAGS, &1u32.to_le_bytes()), "flags"),
        (
            "version 1",
            patch(OFF_VERSION, &1u32.to_le_bytes()),
            "layout version 1",
        ),
        (
            "version 2",
            patch(OFF_VERSION, &2u32.to_le_bytes()),
            "layout version 2",
        ),
        (
            "version 3",
            patch(OFF_VERSION, &3u32.to_le_bytes()),
            "layout version 3",
        ),
        (
            "version 4",
            patch(OFF_VERSION, &4u32.to_le_bytes()),
            "layout version 4",
        ),
        (
            "version 5",
            patch(OFF_VERSION, &5u32.to_le_bytes()),
            "layout version 5",
        ),
        (
            "version 7",
            patch(OFF_VERSION, &7u32.to_le_bytes()),
            "layout version 7",
        ),
        (
            "version max",
            patch(OFF_VERSION, &u32::MAX.to_le_bytes()),
            "layout version",
        ),
        (
            "other build",
            patch(OFF_INTERFACE, &0x1234u64.to_le_bytes()),
            "another build",
        ),
        (
            "params fingerprint",
            patch(OFF_PARAMS_FP, &7u64.to_le_bytes()),
            "fingerprint",
        ),
        (
            "total short",
            patch(OFF_TOTAL, &((b.len() - 9) as u64).to_le_bytes()),
            "truncated",
        ),
        (
            "total huge",
            patch(OFF_TOTAL, &u64::MAX.to_le_bytes()),
            "truncated",
        ),
        ("magic", patch(0, b"SGPFMU3S"), "magic"),
    ] {
        let msgs = deserialize_err(&fmu, &bad);
        assert!(contains(&msgs, needle), "{what}: {msgs:?}");
    }
    // The body's parameter block: a changed parameter with a recomputed fingerprint is
    // another parameter set (refused: this instance is initialised); an invalid enum code
    // is refused by the decoder.
    let params_len = u64_at(&b, off_inputs + 24 + 1) as usize;
    let params_off = off_inputs + 24 + 1 + 8;
    assert!(params_len > 100 && params_off + params_len < b.len());
    let mut other = b.clone();
    // The first field is teeth_pinion (u32).
    other[params_off..params_off + 4].copy_from_slice(&29u32.to_le_bytes());
    let fp = fnv1a_64(&other[params_off..params_off + params_len]);
    other[OFF_PARAMS_FP..OFF_PARAMS_FP + 8].copy_from_slice(&fp.to_le_bytes());
    reseal(&mut other);
    let msgs = deserialize_err(&fmu, &other);
    // Refused by the consistency check (the simulator's parameters no longer match) or
    // by the fixed-parameter rule, whichever sees it first.
    assert!(contains(&msgs, "parameters"), "{msgs:?}");
}

#[test]
fn a_state_from_an_instance_with_other_parameters() {
    let a = api();
    let other = a.instantiate("other");
    assert_eq!(other.set_real(&["module"], &[3e-3]), fmi2Status::Ok);
    other.initialize();
    other.run(0.0, 1e-4, 10);
    let s = other.get_state();
    let bytes = other.serialize(s);
    other.free_state(s);

    // An initialised instance with the default parameters refuses it, naming the
    // parameter, and stays as it was.
    let fmu = a.instantiate("mine");
    fmu.initialize();
    fmu.run(0.0, 1e-4, 3);
    let before = fmu.all_reals();
    let msgs = deserialize_err(&fmu, &bytes);
    assert!(
        contains(&msgs, "other parameters") && contains(&msgs, "`module`"),
        "{msgs:?}"
    );
    assert_eq!(fmu.all_reals(), before);
    // Terminated and Error instances have fixed parameters too.
    // SAFETY: a live instance.
    assert_eq!(unsafe { (a.fmi2Terminate)(fmu.c) }, fmi2Status::Ok);
    deserialize_err(&fmu, &bytes);

    // Before initialisation a state brings its parameters (how a state file starts a fresh
    // instance), and the run continues bit for bit.
    let fresh = a.instantiate("fresh");
    let d = fresh
        .deserialize(&bytes)
        .expect("accepted before initialisation");
    assert_eq!(fresh.set_state(d), fmi2Status::Ok);
    fresh.free_state(d);
    assert_eq!(fresh.get_real("module"), 3e-3);
    let t = fresh.time();
    assert_eq!(t, other.time());
    other.run(t, 1e-4, 5);
    fresh.run(t, 1e-4, 5);
    assert_eq!(fresh.all_reals(), other.all_reals());
}

#[test]
fn freed_foreign_and_stale_state_handles_are_errors() {
    let a = api();
    let fmu = a.instantiate("handles");
    fmu.initialize();
    let s = fmu.get_state();
    let copy = s;
    fmu.free_state(s);
    // SAFETY: handles only; the FMU looks them up.
    unsafe {
        let mut c2 = copy;
        fmu.clear_log();
        assert_eq!(
            (a.fmi2FreeFMUstate)(fmu.c, &mut c2),
            fmi2Status::Error,
            "double free"
        );
        assert!(contains(
            &fmu.messages(),
            "not an FMU state of this instance"
        ));
        assert_eq!(c2, copy, "a refused free leaves the slot alone");
        assert_eq!(
            (a.fmi2SetFMUstate)(fmu.c, copy),
            fmi2Status::Error,
            "use after free"
        );
        let mut n = 0;
        assert_eq!(
            (a.fmi2SerializedFMUstateSize)(fmu.c, copy, &mut n),
            fmi2Status::Error
        );
        let mut buf = [0u8; 16];
        assert_eq!(
            (a.fmi2SerializeFMUstate)(fmu.c, copy, buf.as_mut_ptr(), 16),
            fmi2Status::Error
        );
        // A freed handle in the slot of fmi2GetFMUstate is not silently replaced.
        let mut slot = copy;
        assert_eq!((a.fmi2GetFMUstate)(fmu.c, &mut slot), fmi2Status::Error);
        assert_eq!(slot, copy);
        let mut slot = copy;
        let b = {
            let s = fmu.get_state();
            let b = fmu.serialize(s);
            fmu.free_state(s);
            b
        };
        assert_eq!(
            (a.fmi2DeSerializeFMUstate)(fmu.c, b.as_ptr(), b.len(), &mut slot),
            fmi2Status::Error
        );

        // Another instance's state.
        let other = a.instantiate("other");
        other.initialize();
        let theirs = other.get_state();
        assert_eq!((a.fmi2SetFMUstate)(fmu.c, theirs), fmi2Status::Error);
        let mut t2 = theirs;
        assert_eq!((a.fmi2FreeFMUstate)(fmu.c, &mut t2), fmi2Status::Error);
        // A state its instance did not free is freed with the instance; the handle is
        // dead afterwards everywhere.
        drop(other);
        assert_eq!((a.fmi2SetFMUstate)(fmu.c, theirs), fmi2Status::Error);
        // Made-up handles.
        for h in [1usize, 0xdead_beef, usize::MAX, &b as *const _ as usize] {
            assert_eq!(
                (a.fmi2SetFMUstate)(fmu.c, h as fmi2FMUstate),
                fmi2Status::Error
            );
            let mut x = h as fmi2FMUstate;
            assert_eq!((a.fmi2FreeFMUstate)(fmu.c, &mut x), fmi2Status::Error);
        }
        // Freeing NULL is fine (like free(NULL)).
        let mut null: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!((a.fmi2FreeFMUstate)(fmu.c, &mut null), fmi2Status::Ok);
    }
    // The instance works on.
    assert_eq!(fmu.do_step(0.0, 1e-4), fmi2Status::Ok);
}

#[test]
fn many_states_and_overwriting_in_place() {
    let fmu = api().instantiate("many");
    fmu.initialize();
    let mut states = vec![];
    let mut outputs = vec![];
    let mut t = 0.0;
    for _ in 0..50 {
        states.push(fmu.get_state());
        outputs.push(fmu.all_reals());
        t = fmu.run(t, 1e-4, 1);
    }
    // Restore in reverse order: each gives exactly what it held.
    for (s, o) in states.iter().zip(&outputs).rev() {
        assert_eq!(fmu.set_state(*s), fmi2Status::Ok);
        assert_eq!(&fmu.all_reals(), o);
    }
    // Overwrite the first state with the current one, in place.
    fmu.run(fmu.time(), 1e-4, 3);
    let now = fmu.all_reals();
    let mut first = states[0];
    // SAFETY: a live instance and one of its states.
    assert_eq!(
        unsafe { (api().fmi2GetFMUstate)(fmu.c, &mut first) },
        fmi2Status::Ok
    );
    assert_eq!(first, states[0], "same handle");
    assert_eq!(fmu.set_state(states[1]), fmi2Status::Ok);
    assert_eq!(fmu.set_state(first), fmi2Status::Ok);
    assert_eq!(fmu.all_reals(), now);
    // Half are freed by the master, the rest by fmi2FreeInstance (drop).
    for s in states.into_iter().step_by(2) {
        fmu.free_state(s);
    }
}
