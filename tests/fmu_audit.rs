//! Regression tests for the defects of the outside audit of the FMU, each through the real
//! library (the cdylib of this build, loaded with libloading): a logger that calls back
//! into the FMU, handles across unloads and across two loads, a tiny step within the
//! tolerance of the communication point, fork() while another thread is inside the FMU,
//! the work limit of one step, compact numbers in messages and a resource location that
//! is not UTF-8.

mod fmu_common;
mod fmu_harness;

use fmi_rs::fmi2::types::*;
use fmu_common::{Api, Fmu, cdylib_path, collect_log, vr};
use fmu_harness::{St, phase_of};
use gearpair_fmu::xml;
use std::ffi::{CStr, CString, c_void};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

fn api() -> &'static Api {
    static API: OnceLock<Api> = OnceLock::new();
    API.get_or_init(|| Api::load(&cdylib_path()))
}

fn contains(msgs: &[String], needle: &str) -> bool {
    msgs.iter().any(|m| m.contains(needle))
}

// ---------------------------------------------------------------------------------------
// 1. A logger that calls back into the instance it is logging for
// ---------------------------------------------------------------------------------------

/// What the re-entrant logger sees; its `componentEnvironment`.
struct Reentrant {
    get_real: fmi2GetRealTYPE,
    component: AtomicPtr<c_void>,
    depth: AtomicUsize,
    max_depth: AtomicUsize,
    calls: AtomicUsize,
    /// Statuses of the logger's own fmi2GetReal calls.
    inner: Mutex<Vec<fmi2Status>>,
    messages: Mutex<Vec<String>>,
}

/// Beyond this nesting the test logger stops calling back, so that an FMU that recurses
/// fails the test's assertions instead of overflowing the stack.
const GIVE_UP_DEPTH: usize = 50;

unsafe extern "C" fn reentrant_logger(
    env: fmi2ComponentEnvironment,
    _name: fmi2String,
    _status: fmi2Status,
    _category: fmi2String,
    message: fmi2String,
) {
    // SAFETY: env is the `Reentrant` the test passed; message is a C string.
    let r = unsafe { &*(env as *const Reentrant) };
    let msg = unsafe { CStr::from_ptr(message) }
        .to_string_lossy()
        .into_owned();
    r.messages.lock().unwrap().push(msg);
    r.calls.fetch_add(1, Ordering::SeqCst);
    let depth = r.depth.fetch_add(1, Ordering::SeqCst) + 1;
    r.max_depth.fetch_max(depth, Ordering::SeqCst);
    let c = r.component.load(Ordering::SeqCst);
    if !c.is_null() && depth < GIVE_UP_DEPTH {
        let vrs = [vr("mesh_force")];
        let mut out = [0.0];
        // SAFETY: a live instance and arrays of one element.
        let s = unsafe { (r.get_real)(c, vrs.as_ptr(), 1, out.as_mut_ptr()) };
        r.inner.lock().unwrap().push(s);
    }
    r.depth.fetch_sub(1, Ordering::SeqCst);
}

#[test]
fn a_logger_that_calls_back_into_the_instance_is_refused_without_recursing() {
    let a = api();
    let r = Box::new(Reentrant {
        get_real: a.fmi2GetReal,
        component: AtomicPtr::new(std::ptr::null_mut()),
        depth: AtomicUsize::new(0),
        max_depth: AtomicUsize::new(0),
        calls: AtomicUsize::new(0),
        inner: Mutex::new(vec![]),
        messages: Mutex::new(vec![]),
    });
    let callbacks = fmi2CallbackFunctions {
        logger: reentrant_logger,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: &*r as *const Reentrant as *mut c_void,
    };
    let name = CString::new("reentrant").unwrap();
    let guid = CString::new(xml::guid()).unwrap();
    // SAFETY: valid strings; callbacks and `r` outlive the instance.
    let c = unsafe {
        (a.fmi2Instantiate)(
            name.as_ptr(),
            fmi2Type::CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            &callbacks,
            0,
            0,
        )
    };
    assert!(!c.is_null());
    // SAFETY: our instance.
    unsafe {
        assert_eq!(
            (a.fmi2SetupExperiment)(c, 0, 0.0, 0.0, 0, 0.0),
            fmi2Status::Ok
        );
        assert_eq!((a.fmi2EnterInitializationMode)(c), fmi2Status::Ok);
        assert_eq!((a.fmi2ExitInitializationMode)(c), fmi2Status::Ok);
    }
    r.component.store(c, Ordering::SeqCst);

    // An error makes the FMU log while it holds the instance; the logger's fmi2GetReal on
    // the same instance must be refused, and the refusal must not recurse through it.
    let vrs = [vr("pinion_speed")];
    // SAFETY: our instance, arrays of one element.
    let s = unsafe { (a.fmi2SetReal)(c, vrs.as_ptr(), 1, [f64::NAN].as_ptr()) };
    assert_eq!(s, fmi2Status::Error);
    let max_depth = r.max_depth.load(Ordering::SeqCst);
    let calls = r.calls.load(Ordering::SeqCst);
    let messages = r.messages.lock().unwrap().clone();
    assert!(
        max_depth <= 2 && calls <= 2,
        "the logger was entered {calls} times, nested {max_depth} deep: {:?}",
        &messages[..messages.len().min(4)]
    );
    let inner = r.inner.lock().unwrap().clone();
    assert!(!inner.is_empty());
    assert!(
        inner.iter().all(|&s| s == fmi2Status::Error),
        "re-entrant calls must be refused: {inner:?}"
    );
    assert!(contains(&messages, "pinion_speed"), "{messages:?}");
    assert!(
        contains(
            &messages,
            "called while another call on this instance is running"
        ),
        "the first refusal is reported: {messages:?}"
    );

    // The instance is unharmed: without the re-entrant logger it works as before.
    r.component.store(std::ptr::null_mut(), Ordering::SeqCst);
    let mut out = [0.0];
    let mf = [vr("mesh_force")];
    // SAFETY: our instance.
    unsafe {
        assert_eq!(
            (a.fmi2GetReal)(c, mf.as_ptr(), 1, out.as_mut_ptr()),
            fmi2Status::Ok
        );
        assert_eq!((a.fmi2DoStep)(c, 0.0, 1e-4, 0), fmi2Status::Ok);
        (a.fmi2FreeInstance)(c);
    }
    assert!(out[0].is_finite() && out[0] > 0.0);
}

// ---------------------------------------------------------------------------------------
// 2. Handles from another load of the library
// ---------------------------------------------------------------------------------------

/// A private copy of the cdylib under `name` in `dir`: a path no other test loads, so
/// that loading and unloading it is this test's alone (the dynamic loader keys loads by
/// file, so two copies are two independent loads with their own statics).
fn private_copy(dir: &Path, name: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::copy(cdylib_path(), &p).unwrap();
    p
}

fn is_mapped(path: &Path) -> bool {
    let maps = std::fs::read_to_string("/proc/self/maps").unwrap();
    let p = path.to_str().unwrap();
    maps.lines().any(|l| l.ends_with(p))
}

#[test]
fn two_loads_in_one_process_refuse_each_others_handles() {
    let dir = tempfile::tempdir().unwrap();
    let lib_a = Api::load(&private_copy(dir.path(), "libgearpair_a.so"));
    let lib_b = Api::load(&private_copy(dir.path(), "libgearpair_b.so"));
    let a = lib_a.instantiate("a");
    let b = lib_b.instantiate("b");
    // Same history in both loads: an instance, then an FMU state.
    let s_a = a.get_state();
    let s_b = b.get_state();
    // SAFETY: handles only; the functions look them up and never dereference them.
    unsafe {
        assert_eq!(
            (lib_b.fmi2SetupExperiment)(a.c, 0, 0.0, 0.0, 0, 0.0),
            fmi2Status::Error,
            "load B must not take load A's instance"
        );
        assert_eq!(
            (lib_a.fmi2SetupExperiment)(b.c, 0, 0.0, 0.0, 0, 0.0),
            fmi2Status::Error,
            "load A must not take load B's instance"
        );
        assert_eq!(
            (lib_b.fmi2SetFMUstate)(b.c, s_a),
            fmi2Status::Error,
            "B's instance must not take A's FMU state"
        );
        assert_eq!(
            (lib_a.fmi2SetFMUstate)(a.c, s_b),
            fmi2Status::Error,
            "A's instance must not take B's FMU state"
        );
        // Freeing the other load's handle frees nothing.
        (lib_b.fmi2FreeInstance)(a.c);
        (lib_a.fmi2FreeInstance)(b.c);
    }
    assert_eq!(a.setup(0.0, None), fmi2Status::Ok, "{:?}", a.messages());
    assert_eq!(b.setup(0.0, None), fmi2Status::Ok, "{:?}", b.messages());
    assert_eq!(a.set_state(s_a), fmi2Status::Ok);
    assert_eq!(b.set_state(s_b), fmi2Status::Ok);
    drop((a, b));
    drop((lib_a, lib_b));
}

#[test]
fn handles_from_before_an_unload_are_refused_after_the_next_load() {
    let dir = tempfile::tempdir().unwrap();
    let path = private_copy(dir.path(), "libgearpair_reload.so");
    let (stale_c, stale_state) = {
        let lib = Api::load(&path);
        let first = lib.instantiate("first");
        let s = first.get_state();
        (first.c, s)
        // `first` is freed (with its state), then the library is unloaded.
    };
    assert!(
        !is_mapped(&path),
        "the library stayed loaded after dlclose: the test cannot check a reload"
    );
    // The unloaded library's fork handlers must be gone with it: a fork now would call
    // them otherwise.
    let child = unsafe { sys::fork() };
    if child == 0 {
        // SAFETY: the child only exits.
        unsafe { sys::_exit(0) };
    }
    assert_eq!(wait_for(child, Duration::from_secs(20)), Some(0));

    let lib = Api::load(&path);
    let second = lib.instantiate("second");
    let own_state = second.get_state();
    // SAFETY: handles only.
    unsafe {
        assert_eq!(
            (lib.fmi2SetupExperiment)(stale_c, 0, 0.0, 0.0, 0, 0.0),
            fmi2Status::Error,
            "a handle from the earlier load must not drive the new load's instance"
        );
        assert_eq!(
            (lib.fmi2SetFMUstate)(second.c, stale_state),
            fmi2Status::Error,
            "an FMU state from the earlier load must be refused"
        );
        (lib.fmi2FreeInstance)(stale_c);
    }
    assert_eq!(
        second.setup(0.0, None),
        fmi2Status::Ok,
        "the stale handle freed the new instance: {:?}",
        second.messages()
    );
    assert_eq!(second.set_state(own_state), fmi2Status::Ok);
}

// ---------------------------------------------------------------------------------------
// 3. A tiny step within the tolerance of the communication point
// ---------------------------------------------------------------------------------------

fn started(a: &'static Api, t_end: f64) -> Fmu<'static> {
    let f = a.instantiate("tiny");
    f.initialize();
    f.run(0.0, 1e-3, (t_end / 1e-3).round() as usize);
    f
}

#[test]
fn a_tiny_step_within_the_tolerance_of_the_fmu_time_is_harmless() {
    let a = api();
    let now: f64 = 0.01;
    // A communication point 5e-12 s before the FMU's time (within its relative 1e-9) and
    // h = 1e-15 s: the step ends before the FMU's time. Then one normal step from the
    // master's time t + h.
    let t = now * (1.0 - 5e-10);
    let h = 1e-15;
    assert!(t + h < now && (t - now).abs() <= 1e-9 * now);
    let tiny = started(a, now);
    assert_eq!(tiny.do_step(t, h), fmi2Status::Ok, "{:?}", tiny.messages());
    assert_eq!(phase_of(&tiny), St::StepComplete as u32);
    assert_eq!(
        tiny.do_step(t + h, 1e-3),
        fmi2Status::Ok,
        "{:?}",
        tiny.messages()
    );
    // The same normal step without the tiny one before it.
    let plain = started(a, now);
    assert_eq!(plain.do_step(t + h, 1e-3), fmi2Status::Ok);
    assert_eq!(
        tiny.all_reals(),
        plain.all_reals(),
        "the tiny step must be a no-op"
    );

    // From exactly the FMU's time the tiny step ends after it: a valid step of 1e-15 s,
    // and as communication points do not change the trajectory, the same bits as one step.
    let tiny = started(a, now);
    assert_eq!(
        tiny.do_step(now, h),
        fmi2Status::Ok,
        "{:?}",
        tiny.messages()
    );
    assert_eq!(tiny.do_step(now + h, 1e-3), fmi2Status::Ok);
    let plain = started(a, now);
    assert_eq!(plain.do_step(now, (now + h + 1e-3) - now), fmi2Status::Ok);
    assert_eq!(tiny.all_reals(), plain.all_reals());
}

// ---------------------------------------------------------------------------------------
// 4. fork() while another thread is inside the FMU
// ---------------------------------------------------------------------------------------

mod sys {
    unsafe extern "C" {
        pub fn fork() -> i32;
        pub fn waitpid(pid: i32, status: *mut i32, options: i32) -> i32;
        pub fn kill(pid: i32, sig: i32) -> i32;
        pub fn _exit(status: i32) -> !;
    }
    pub const WNOHANG: i32 = 1;
    pub const SIGKILL: i32 = 9;
}

/// Waits for `pid` up to `timeout` by polling waitpid(WNOHANG); the exit code, or None if
/// it did not exit in time (it is killed then) or was killed by a signal.
fn wait_for(pid: i32, timeout: Duration) -> Option<i32> {
    assert!(pid > 0, "fork failed");
    let deadline = Instant::now() + timeout;
    loop {
        let mut status = 0;
        // SAFETY: our child.
        let r = unsafe { sys::waitpid(pid, &mut status, sys::WNOHANG) };
        if r == pid {
            // WIFEXITED / WEXITSTATUS.
            return (status & 0x7f == 0).then_some((status >> 8) & 0xff);
        }
        assert_eq!(r, 0, "waitpid failed");
        if Instant::now() > deadline {
            // SAFETY: our child.
            unsafe {
                sys::kill(pid, sys::SIGKILL);
                sys::waitpid(pid, &mut status, 0);
            }
            return None;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn fork_while_another_thread_steps_leaves_the_child_a_working_fmu() {
    let a = api();
    // Everything the child needs is made before forking: the child of a multi-threaded
    // process may only do what does not need locks another thread could have held.
    let name = CString::new("child").unwrap();
    let guid = CString::new(xml::guid()).unwrap();
    let callbacks = fmi2CallbackFunctions {
        logger: collect_log,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    let stop = AtomicBool::new(false);
    let steps = AtomicUsize::new(0);
    const FORKS: usize = 200;
    std::thread::scope(|scope| {
        scope.spawn(|| {
            let f = a.instantiate("stepper");
            f.initialize();
            let mut t = 0.0;
            while !stop.load(Ordering::Relaxed) {
                assert_eq!(f.do_step(t, 1e-5), fmi2Status::Ok);
                t += 1e-5;
                steps.fetch_add(1, Ordering::Relaxed);
            }
        });
        while steps.load(Ordering::Relaxed) == 0 {
            std::thread::yield_now();
        }
        let mut outcome = Ok(());
        for k in 0..FORKS {
            // SAFETY: the child calls only the FMU and _exit.
            let pid = unsafe { sys::fork() };
            if pid == 0 {
                // SAFETY: valid strings and callbacks (copied into the child).
                unsafe {
                    let c = (a.fmi2Instantiate)(
                        name.as_ptr(),
                        fmi2Type::CoSimulation,
                        guid.as_ptr(),
                        std::ptr::null(),
                        &callbacks,
                        0,
                        0,
                    );
                    let ok = !c.is_null()
                        && (a.fmi2SetupExperiment)(c, 0, 0.0, 0.0, 0, 0.0) == fmi2Status::Ok;
                    (a.fmi2FreeInstance)(c);
                    sys::_exit(if ok { 0 } else { 1 });
                }
            }
            match wait_for(pid, Duration::from_secs(20)) {
                Some(0) => {}
                other => {
                    outcome = Err(format!("fork {k}: the child ended with {other:?}"));
                    break;
                }
            }
        }
        stop.store(true, Ordering::Relaxed);
        if let Err(e) = outcome {
            panic!("{e} (None: it did not exit within 20 s, i.e. it deadlocked)");
        }
    });
    assert!(steps.load(Ordering::Relaxed) > 0);
}

// ---------------------------------------------------------------------------------------
// 7. The work limit of one step, its message, numbers in messages, the resource location
// ---------------------------------------------------------------------------------------

/// The number after `prefix` in `msg`.
fn number_after(msg: &str, prefix: &str) -> f64 {
    let rest = &msg[msg
        .find(prefix)
        .unwrap_or_else(|| panic!("no `{prefix}` in {msg}"))
        + prefix.len()..];
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || "+-.e".contains(c)))
        .unwrap_or(rest.len());
    rest[..end].parse().unwrap_or_else(|e| panic!("{e}: {msg}"))
}

#[test]
fn the_work_limit_is_where_the_documentation_says() {
    // docs/fmu.md: at the defaults (1500 rpm) communication steps up to ≈ 28 s pass; the
    // integrator's steps average ≈ 2.9e-5 s there, half its largest step.
    let a = api();
    let f = a.instantiate("limit");
    f.initialize();
    assert_eq!(f.do_step(0.0, 25.0), fmi2Status::Ok, "{:?}", f.messages());
    let before = f.all_reals();
    f.clear_log();
    let started = Instant::now();
    assert_eq!(f.do_step(25.0, 32.0), fmi2Status::Error);
    let refused_after = started.elapsed();
    let msg = f.last_message();
    // It says what happened (the steps it takes and what the step would need), not a
    // guess about stiff parameters, and the longest step that fits.
    assert!(!msg.contains("stiff"), "{msg}");
    let avg = number_after(&msg, "integrator steps of ");
    assert!((2.5e-5..3.3e-5).contains(&avg), "{msg}");
    assert!(number_after(&msg, "takes about ") > 1e6, "{msg}");
    let fits = number_after(&msg, "up to about ");
    assert!((25.0..32.0).contains(&fits), "{msg}");
    // Refused early (after the first chunk), and nothing changed.
    assert!(refused_after < Duration::from_secs(5), "{refused_after:?}");
    assert_eq!(f.time(), 25.0);
    assert_eq!(f.all_reals(), before);
    assert_eq!(f.do_step(25.0, 1e-3), fmi2Status::Ok);
    // Beyond the largest step's bound (≈ 56 s) it is refused before integrating at all.
    f.clear_log();
    assert_eq!(f.do_step(25.001, 100.0), fmi2Status::Error);
    assert!(
        f.last_message().contains("needs at least"),
        "{}",
        f.last_message()
    );
}

/// The longest run of decimal digits in `s`.
fn longest_digit_run(s: &str) -> usize {
    s.split(|c: char| !c.is_ascii_digit())
        .map(str::len)
        .max()
        .unwrap_or(0)
}

#[test]
fn numbers_in_messages_are_compact() {
    let a = api();
    let mut seen = vec![];
    let mut check = |f: &Fmu, needle: &str| {
        let msg = f.last_message();
        assert!(msg.contains(needle), "`{needle}` not in {msg}");
        assert!(longest_digit_run(&msg) < 25, "{msg}");
        seen.push(msg);
    };
    // A parameter the core rejects, through its validation.
    let f = a.instantiate("huge");
    assert_eq!(f.set_real(&["backlash_nominal"], &[1e308]), fmi2Status::Ok);
    assert_eq!(f.setup(0.0, None), fmi2Status::Ok);
    assert_eq!(f.enter_init(), fmi2Status::Ok);
    assert_eq!(f.exit_init(), fmi2Status::Error);
    check(&f, "`backlash_nominal` = 1e308 m");
    // Times of fmi2SetupExperiment.
    let f = a.instantiate("times");
    assert_eq!(f.setup(1.5e300, Some(-1e300)), fmi2Status::Error);
    check(
        &f,
        "stopTime = -1e300 must be finite and >= startTime = 1.5e300",
    );
    // Step arguments and an input the core rejects.
    let f = a.instantiate("steps");
    f.initialize();
    assert_eq!(f.do_step(1e300, 1e-3), fmi2Status::Error);
    check(&f, "currentCommunicationPoint = 1e300");
    assert_eq!(f.do_step(0.0, f64::MAX), fmi2Status::Error);
    check(&f, "communicationStepSize = 1.7976931348623157e308 s");
    assert_eq!(f.set_real(&["pinion_speed"], &[1e308]), fmi2Status::Error);
    check(&f, "input `pinion_speed` = 1e308 is invalid");
    assert_eq!(f.set_real(&["drive_torque"], &[-2.5e-300]), fmi2Status::Ok);
    assert_eq!(f.set_real(&["drive_torque"], &[3e7]), fmi2Status::Error);
    check(&f, "`drive_torque` = 3e7");
    assert_eq!(seen.len(), 6);
}

#[test]
fn a_resource_location_that_is_not_utf8_is_refused_naming_the_byte() {
    let a = api();
    let log: Box<fmu_common::Log> = Box::new(Mutex::new(vec![]));
    let callbacks = fmi2CallbackFunctions {
        logger: collect_log,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: &*log as *const fmu_common::Log as *mut c_void,
    };
    let name = CString::new("latin1").unwrap();
    let guid = CString::new(xml::guid()).unwrap();
    // "café" in Latin-1: not UTF-8, and a URI would spell the byte as %E9.
    let location = CString::new(b"file:///tmp/caf\xe9/resources".to_vec()).unwrap();
    // SAFETY: valid strings; callbacks and log outlive the instance.
    let c = unsafe {
        (a.fmi2Instantiate)(
            name.as_ptr(),
            fmi2Type::CoSimulation,
            guid.as_ptr(),
            location.as_ptr(),
            &callbacks,
            0,
            0,
        )
    };
    // The FMU needs no resources: the instance is made, the location refused with a
    // warning that names the problem (it was silently turned into another path).
    assert!(!c.is_null());
    let msgs: Vec<(fmi2Status, String)> = log
        .lock()
        .unwrap()
        .iter()
        .map(|(s, _, m)| (*s, m.clone()))
        .collect();
    assert!(
        msgs.iter().any(|(s, m)| *s == fmi2Status::Warning
            && m.contains("not valid UTF-8")
            && m.contains("0xE9 at offset 15")),
        "{msgs:?}"
    );
    // SAFETY: our instance.
    unsafe { (a.fmi2FreeInstance)(c) };
}
