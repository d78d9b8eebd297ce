//! The packaged FMU in fmi-rs's FMI 2 importer and co-simulation driver (the FMPy
//! maintainers' Rust crate), and fmi-rs's printf-style logger proxy.
//!
//! By default the importer test packages the cdylib of this build. Set
//! `GEARPAIR_FMU=path.fmu` to test an FMU built by `cargo run --release -p fmu-build`
//! instead. The co-simulation driver runs the same files unzipped.

use crate::fmu_common::{cdylib_path, package_fmu, stage_fmu, vr};
use fmi_rs::fmi2::builder::FMU2Builder;
use fmi_rs::fmi2::log::Logger;
use fmi_rs::fmi2::types::*;
use fmi_rs::model_description::fmi2::ModelDescription;
use fmi_rs::sim::fmi2::recorder::Recorder;
use fmi_rs::sim::fmi2::{SimulationSettings, Trajectories, VariableValue};
use gearpair_core::Params;
use gearpair_fmu::xml;
use std::ffi::{CString, c_void};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

fn the_fmu(dir: &std::path::Path) -> PathBuf {
    match std::env::var_os("GEARPAIR_FMU") {
        Some(p) => PathBuf::from(p),
        None => package_fmu(dir),
    }
}

#[test]
fn importer_loads_validates_and_steps_the_fmu() {
    let dir = tempfile::tempdir().unwrap();
    let fmu_path = the_fmu(dir.path());
    let mut builder = FMU2Builder::new(&fmu_path).unwrap();
    let problems: Vec<String> = builder
        .model_description
        .validate()
        .into_iter()
        .map(|p| p.message)
        .collect();
    assert!(problems.is_empty(), "{problems:#?}");
    assert!(
        builder
            .unzipdir
            .path()
            .join("documentation/index.html")
            .exists()
    );
    let log_file = dir.path().join("fmu.log");
    builder.logFile = Some(log_file.clone());
    let fmu = builder.instantiate_cs("fmi-rs").unwrap();
    assert_eq!(fmu.getVersion(), "2.0");
    assert_eq!(fmu.setupExperiment(None, 0.0, Some(0.02)), fmi2Status::Ok);
    assert_eq!(fmu.enterInitializationMode(), fmi2Status::Ok);
    assert_eq!(fmu.exitInitializationMode(), fmi2Status::Ok);
    let h = 1e-4;
    let mut t = 0.0;
    for _ in 0..200 {
        assert_eq!(fmu.doStep(t, h, 0), fmi2Status::Ok);
        t += h;
    }
    let mut v = [0.0; 2];
    assert_eq!(
        fmu.getReal(&[vr("mesh_force"), vr("center_distance")], &mut v),
        fmi2Status::Ok
    );
    assert!(v[0] > 0.0, "drive-flank contact transmits a positive force");
    assert!((v[1] - 0.085).abs() < 1e-4, "centre distance {} m", v[1]);
    // The stop time is enforced, and the error reaches fmi-rs's logger.
    assert_eq!(fmu.doStep(t, h, 0), fmi2Status::Error);
    assert_eq!(
        fmu.setReal(&[vr("pinion_speed")], &[f64::NAN]),
        fmi2Status::Error
    );
    let mut state = std::ptr::null_mut();
    assert_eq!(fmu.getFMUstate(&mut state), fmi2Status::Ok);
    let mut size = 0;
    assert_eq!(fmu.serializedFMUstateSize(state, &mut size), fmi2Status::Ok);
    assert!(size > 40);
    assert_eq!(fmu.freeFMUstate(&mut state), fmi2Status::Ok);
    assert_eq!(fmu.terminate(), fmi2Status::Ok);
    drop(fmu);
    let log = std::fs::read_to_string(&log_file).unwrap();
    assert!(log.contains("stop time"), "{log}");
    assert!(log.contains("input `pinion_speed` = NaN"), "{log}");
}

#[test]
fn co_simulation_driver_runs_the_fmu() {
    let dir = tempfile::tempdir().unwrap();
    let unzipdir = match std::env::var_os("GEARPAIR_FMU") {
        Some(p) => {
            let d = dir.path().join("unzipped");
            fmi_rs::zip::extract_zip_archive(PathBuf::from(p), &d).unwrap();
            d
        }
        None => stage_fmu(dir.path()),
    };
    let md = Arc::new(ModelDescription::from_path(&unzipdir.join("modelDescription.xml")).unwrap());
    let index = |name: &str| md.variable_index_by_name(name).unwrap();
    let recorded = vec![
        index("mesh_force"),
        index("contact"),
        index("gear_shaft_speed"),
    ];
    // fmi-rs's `simulate` takes an `Arc<Recorder>` (a RefCell inside): single thread here.
    #[allow(clippy::arc_with_non_send_sync)]
    let recorder = Arc::new(Recorder::new(Trajectories::new(md.clone(), recorded)));
    let settings = SimulationSettings {
        unzipdir,
        model_description: md.clone(),
        start_time: 0.0,
        stop_time: 0.04,
        logging_on: false,
        set_stop_time: true,
        output_interval: 1e-4,
        log_time_scale: false,
        tolerance: 1e-9,
        set_tolerance: false,
        start_values: vec![
            ("drive_torque".into(), "20".into()),
            ("load_torque".into(), "0".into()),
        ],
        log_fmi_calls: false,
        input_file: None,
        early_return_allowed: false,
        event_mode_used: false,
        log_file: Some(dir.path().join("sim.log")),
        initial_fmu_state_file: None,
        final_fmu_state_file: None,
    };
    // Start values: twice the drive torque and no load. The unbalanced torque accelerates
    // the pair (gear_shaft_speed grows) while the mesh force stays near the value that shares the
    // drive torque between the two inertias.
    fmi_rs::sim::fmi2::cs::simulate(&settings, None, recorder.clone()).unwrap();
    let traj = recorder.trajectories.borrow();
    traj.validate().unwrap();
    assert_eq!(traj.step_count(), 401);
    let speed: Vec<f64> = traj
        .trajectory_by_index(2)
        .unwrap()
        .iter()
        .map(|v| v.to_f64().unwrap())
        .collect();
    assert!(
        speed.last().unwrap() > &(speed[0] + 1.0),
        "unbalanced drive torque accelerates the gear: {} → {} rad/s",
        speed[0],
        speed.last().unwrap()
    );
    let contact = traj.trajectory_by_index(1).unwrap();
    assert!(
        contact
            .iter()
            .all(|c| matches!(c, VariableValue::Integer(_)))
    );
    let force: Vec<f64> = traj
        .trajectory_by_index(0)
        .unwrap()
        .iter()
        .map(|v| v.to_f64().unwrap())
        .collect();
    // Rigid-body acceleration along the line of action a = (T_p/r_bp − T_g/r_bg) /
    // (I_p/r_bp² + I_g/r_bg²) with T_g = 0; the mesh force is what accelerates the gear,
    // F = I_g a / r_bg². Averaged over 0.02..0.04 s (13.5 mesh periods at 1500 rpm).
    let model = gearpair_core::Simulator::new(Params::default())
        .unwrap()
        .model()
        .clone();
    let (g, ip, ig) = (&model.geom, model.inertia_p, model.inertia_g);
    let a = (20.0 / g.r_bp) / (ip / (g.r_bp * g.r_bp) + ig / (g.r_bg * g.r_bg));
    let want = ig * a / (g.r_bg * g.r_bg);
    let mean = force[200..].iter().sum::<f64>() / force[200..].len() as f64;
    assert!(
        ((mean - want) / want).abs() < 0.02,
        "mean mesh force {mean} N, rigid-body value {want} N"
    );
}

/// A logger as fmi-rs builds it: `fmi2_logger_callback` behind fmi-rs's C-variadic proxy,
/// which formats the message with vsnprintf. A message with '%' must arrive verbatim.
#[test]
fn printf_style_logger_receives_messages_verbatim() {
    struct Collect(Mutex<Vec<String>>);
    impl Logger for Collect {
        fn log_call(&self, _: fmi2Status, _: &str) {}
        fn log_message(&self, _: fmi2Status, _: &str, message: &str) {
            self.0.lock().unwrap().push(message.to_owned());
        }
    }
    unsafe extern "C" {
        fn add_logger_proxy(functions: *mut fmi2CallbackFunctions);
    }
    let collect = Arc::new(Collect(Mutex::new(vec![])));
    let logger: Arc<dyn Logger> = collect.clone();
    let mut callbacks = fmi2CallbackFunctions {
        logger: fmi_rs::fmi2::fmi2_logger_callback,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: &logger as *const Arc<dyn Logger> as *mut c_void,
    };
    // SAFETY: fmi-rs's own C proxy, installed as fmi-rs does for every FMU it loads.
    unsafe { add_logger_proxy(&mut callbacks) };
    let api = crate::fmu_common::Api::load(&cdylib_path());
    let name = CString::new("printf").unwrap();
    let guid = CString::new(xml::guid()).unwrap();
    let category = CString::new("%s%s%s 100%").unwrap();
    // SAFETY: valid arguments; the callbacks outlive the instance.
    unsafe {
        let c = (api.fmi2Instantiate)(
            name.as_ptr(),
            fmi2Type::CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            &callbacks,
            0,
            0,
        );
        assert!(!c.is_null());
        let cats = [category.as_ptr()];
        assert_eq!(
            (api.fmi2SetDebugLogging)(c, 1, 1, cats.as_ptr()),
            fmi2Status::Error
        );
        (api.fmi2FreeInstance)(c);
    }
    let msgs = collect.0.lock().unwrap().clone();
    assert!(msgs.iter().any(|m| m.contains("`%s%s%s 100%`")), "{msgs:?}");
}
