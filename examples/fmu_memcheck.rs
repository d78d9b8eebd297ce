//! Driver for valgrind memcheck (scripts/valgrind_check.sh): loads the FMU's shared
//! library with dlopen, as a master does, and runs N cycles of instantiate / initialise /
//! step / get and set / FMU state get, serialise, deserialise, restore / free, including
//! the abuse the FMU must survive (double free and use after free of states and
//! instances, a state left for fmi2FreeInstance, truncated buffers, NaN inputs).
//!
//! ```text
//! fmu_memcheck [--cycles N] [--lib PATH] [--cheap]
//! ```
//! `--cheap`: the harmonic stiffness model in 99 of 100 cycles (a debug build spends most
//! of a cycle evaluating the potential-energy stiffness curve).

use fmi_rs::fmi2::types::*;
use std::ffi::{CStr, CString, c_void};
use std::path::PathBuf;
use std::sync::Mutex;

macro_rules! api {
    ($($name:ident: $ty:ident),* $(,)?) => {
        #[allow(non_snake_case)]
        struct Api { $($name: $ty,)* }
        impl Api {
            /// # Safety
            /// `lib` is this FMU's binary.
            unsafe fn load(lib: &libloading::Library) -> Api {
                // SAFETY: the FMI 2.0 signatures.
                unsafe {
                    Api {$($name: *lib
                        .get::<$ty>(concat!(stringify!($name), "\0").as_bytes())
                        .unwrap(),)*}
                }
            }
        }
    };
}

api! {
    fmi2Instantiate: fmi2InstantiateTYPE,
    fmi2FreeInstance: fmi2FreeInstanceTYPE,
    fmi2SetupExperiment: fmi2SetupExperimentTYPE,
    fmi2EnterInitializationMode: fmi2EnterInitializationModeTYPE,
    fmi2ExitInitializationMode: fmi2ExitInitializationModeTYPE,
    fmi2Reset: fmi2ResetTYPE,
    fmi2GetReal: fmi2GetRealTYPE,
    fmi2SetReal: fmi2SetRealTYPE,
    fmi2SetInteger: fmi2SetIntegerTYPE,
    fmi2DoStep: fmi2DoStepTYPE,
    fmi2GetFMUstate: fmi2GetFMUstateTYPE,
    fmi2SetFMUstate: fmi2SetFMUstateTYPE,
    fmi2FreeFMUstate: fmi2FreeFMUstateTYPE,
    fmi2SerializedFMUstateSize: fmi2SerializedFMUstateSizeTYPE,
    fmi2SerializeFMUstate: fmi2SerializeFMUstateTYPE,
    fmi2DeSerializeFMUstate: fmi2DeSerializeFMUstateTYPE,
}

type Log = Mutex<Vec<String>>;

unsafe extern "C" fn logger(
    env: fmi2ComponentEnvironment,
    _name: fmi2String,
    _status: fmi2Status,
    _category: fmi2String,
    message: fmi2String,
) {
    // SAFETY: env is the Log below; message is NUL-terminated.
    let (log, m) = unsafe { (&*(env as *const Log), CStr::from_ptr(message)) };
    let mut v = log.lock().unwrap();
    // Keep the last messages only: the driver checks that errors are logged.
    if v.len() > 16 {
        v.clear();
    }
    v.push(m.to_string_lossy().into_owned());
}

fn check(s: fmi2Status, want: fmi2Status, what: &str) {
    assert_eq!(s, want, "{what}");
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let cycles: usize = arg("--cycles").map_or(1000, |s| s.parse().expect("--cycles N"));
    let cheap = args.iter().any(|a| a == "--cheap");
    let lib_path = arg("--lib").map(PathBuf::from).unwrap_or_else(|| {
        // target/<profile>/examples/fmu_memcheck -> target/<profile>/deps/libspur_gear_pair_cdylib.so
        let exe = std::env::current_exe().unwrap();
        exe.parent()
            .unwrap()
            .parent()
            .unwrap()
            .join("deps")
            .join(format!(
                "libspur_gear_pair_cdylib{}",
                std::env::consts::DLL_SUFFIX
            ))
    });
    // SAFETY: our own FMU binary.
    let lib = unsafe { libloading::Library::new(&lib_path) }
        .unwrap_or_else(|e| panic!("{}: {e}", lib_path.display()));
    // SAFETY: as above.
    let a = unsafe { Api::load(&lib) };
    let guid = CString::new(gearpair_fmu::xml::guid()).unwrap();
    let vr = |n: &str| gearpair_fmu::variables::by_name(n).unwrap().vr;
    let reals: Vec<u32> = gearpair_fmu::variables::VARIABLES
        .iter()
        .filter(|v| v.var_type() == gearpair_fmu::variables::VarType::Real)
        .map(|v| v.vr)
        .collect();
    let log: Box<Log> = Box::new(Mutex::new(vec![]));
    let cb = fmi2CallbackFunctions {
        logger,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: &*log as *const Log as *mut c_void,
    };
    let mut out = vec![0.0; reals.len()];
    let mut state_bytes = 0usize;
    let ok = fmi2Status::Ok;
    let err = fmi2Status::Error;
    for i in 0..cycles {
        let name = CString::new(format!("memcheck-{i}-%s")).unwrap();
        // SAFETY: valid arguments throughout, except where a bad one is the point (the
        // FMU refuses those: freed handles, truncated buffers).
        unsafe {
            let c = (a.fmi2Instantiate)(
                name.as_ptr(),
                fmi2Type::CoSimulation,
                guid.as_ptr(),
                c"file:///tmp/memcheck%20dir/".as_ptr(),
                &cb,
                0,
                (i % 2) as i32,
            );
            assert!(!c.is_null());
            if cheap && i % 100 != 0 {
                check(
                    (a.fmi2SetInteger)(c, [vr("stiffness_model")].as_ptr(), 1, [2].as_ptr()),
                    ok,
                    "model",
                );
                check(
                    (a.fmi2SetReal)(c, [vr("mesh_stiffness_mean")].as_ptr(), 1, [1.8e8].as_ptr()),
                    ok,
                    "k",
                );
            }
            // A refused value: the error path allocates its message.
            check(
                (a.fmi2SetReal)(c, [vr("drive_torque")].as_ptr(), 1, [f64::NAN].as_ptr()),
                err,
                "NaN",
            );
            for round in 0..1 + (i % 5 == 0) as usize {
                if round == 1 {
                    check((a.fmi2Reset)(c), ok, "reset");
                }
                check((a.fmi2SetupExperiment)(c, 0, 0.0, 0.0, 0, 0.0), ok, "setup");
                check((a.fmi2EnterInitializationMode)(c), ok, "enter");
                check((a.fmi2ExitInitializationMode)(c), ok, "exit");
            }
            let mut t = 0.0;
            for _ in 0..10 {
                check((a.fmi2DoStep)(c, t, 1e-4, 0), ok, "step");
                t += 1e-4;
                check(
                    (a.fmi2GetReal)(c, reals.as_ptr(), reals.len(), out.as_mut_ptr()),
                    ok,
                    "get",
                );
            }
            // FMU state: get, serialise, deserialise, restore, step on.
            let mut s: fmi2FMUstate = std::ptr::null_mut();
            check((a.fmi2GetFMUstate)(c, &mut s), ok, "getstate");
            check((a.fmi2GetFMUstate)(c, &mut s), ok, "getstate in place");
            let mut n = 0usize;
            check((a.fmi2SerializedFMUstateSize)(c, s, &mut n), ok, "size");
            let mut buf = vec![0u8; n];
            check(
                (a.fmi2SerializeFMUstate)(c, s, buf.as_mut_ptr(), n),
                ok,
                "serialise",
            );
            state_bytes = n;
            let mut d: fmi2FMUstate = std::ptr::null_mut();
            check(
                (a.fmi2DeSerializeFMUstate)(c, buf.as_ptr(), n, &mut d),
                ok,
                "deserialise",
            );
            check(
                (a.fmi2DeSerializeFMUstate)(c, buf.as_ptr(), n / 2, &mut d),
                err,
                "truncated",
            );
            check((a.fmi2DoStep)(c, t, 1e-4, 0), ok, "step");
            check((a.fmi2SetFMUstate)(c, d), ok, "setstate");
            check((a.fmi2DoStep)(c, t, 1e-4, 0), ok, "step after restore");
            // Free the deserialised state, then abuse the stale copy of its handle.
            let stale = d;
            check((a.fmi2FreeFMUstate)(c, &mut d), ok, "free state");
            let mut again = stale;
            check((a.fmi2FreeFMUstate)(c, &mut again), err, "double free");
            check((a.fmi2SetFMUstate)(c, stale), err, "use after free");
            if i % 3 != 0 {
                check((a.fmi2FreeFMUstate)(c, &mut s), ok, "free state");
            } // else: left for fmi2FreeInstance
            (a.fmi2FreeInstance)(c);
            // Use after free and double free of the instance.
            check((a.fmi2DoStep)(c, t, 1e-4, 0), err, "step after free");
            (a.fmi2FreeInstance)(c);
        }
    }
    assert!(
        log.lock()
            .unwrap()
            .iter()
            .any(|m| m.contains("not an FMU state")),
        "errors were logged"
    );
    drop(lib);
    println!("fmu_memcheck: {cycles} cycles done (serialised state {state_bytes} bytes)");
}
