//! The checked-in model description and docs table are up to date, and the model
//! description passes fmi-rs's FMI 2.0 validation.
//!
//! To regenerate after changing the variable table:
//! `cargo run -p fmu-build -- --write-model-description`
//! (or `GEARPAIR_WRITE_GENERATED=1 cargo test --test fmu`).

use fmi_rs::model_description::fmi2::{Causality, ModelDescription, VariableType};
use gearpair_fmu::{self as fmi2, docs, variables, xml};
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

const HOW: &str = "regenerate with `cargo run -p fmu-build -- --write-model-description` \
                   (or GEARPAIR_WRITE_GENERATED=1 cargo test --test fmu)";

#[test]
fn checked_in_files_are_current() {
    if std::env::var_os("GEARPAIR_WRITE_GENERATED").is_some() {
        let changed = fmi2::write_generated_files(root()).unwrap();
        eprintln!("rewrote {changed:?}");
    }
    let on_disk = std::fs::read_to_string(root().join(fmi2::MODEL_DESCRIPTION_PATH))
        .unwrap_or_else(|e| panic!("{}: {e}; {HOW}", fmi2::MODEL_DESCRIPTION_PATH));
    assert!(
        on_disk == xml::model_description(),
        "{} is stale; {HOW}",
        fmi2::MODEL_DESCRIPTION_PATH
    );
    let doc = std::fs::read_to_string(root().join(fmi2::DOCS_PATH)).unwrap();
    let current = docs::with_current_table(&doc)
        .unwrap_or_else(|| panic!("{} lacks the table markers", fmi2::DOCS_PATH));
    assert!(
        current == doc,
        "the table in {} is stale; {HOW}",
        fmi2::DOCS_PATH
    );
}

/// The FMI 3.0 model description (`SpurGearPair-fmi3.fmu`) is generated from the same table
/// and checked in too.
#[test]
fn checked_in_fmi3_model_description_is_current() {
    if std::env::var_os("GEARPAIR_WRITE_GENERATED").is_some() {
        let changed = fmi2::write_generated_files3(root()).unwrap();
        eprintln!("rewrote {changed:?}");
    }
    let on_disk = std::fs::read_to_string(root().join(fmi2::MODEL_DESCRIPTION3_PATH))
        .unwrap_or_else(|e| panic!("{}: {e}; {HOW}", fmi2::MODEL_DESCRIPTION3_PATH));
    assert!(
        on_disk == xml::model_description3(),
        "{} is stale; {HOW}",
        fmi2::MODEL_DESCRIPTION3_PATH
    );
    // Every FMI 2.0 variable is there with its value reference, plus `time`.
    for v in variables::VARIABLES.iter() {
        assert!(
            on_disk.contains(&format!("name=\"{}\" valueReference=\"{}\"", v.name, v.vr)),
            "{}",
            v.name
        );
    }
    assert!(on_disk.contains(r#"name="time" valueReference="0" causality="independent""#));
    let doc = std::fs::read_to_string(root().join(fmi2::DOCS3_PATH)).unwrap();
    let current =
        fmi_layer::fmi3::docs::with_current_table(gearpair_fmu::model3::fmi3_info(), &doc)
            .unwrap_or_else(|| panic!("{} lacks the table markers", fmi2::DOCS3_PATH));
    assert!(
        current == doc,
        "the table in {} is stale; {HOW}",
        fmi2::DOCS3_PATH
    );
}

#[test]
fn fmi_rs_validation_finds_nothing() {
    let md = ModelDescription::from_string(&xml::model_description()).unwrap();
    let problems: Vec<String> = md.validate().into_iter().map(|p| p.message).collect();
    assert!(problems.is_empty(), "{problems:#?}");
}

#[test]
fn parsed_description_matches_the_table() {
    let md = ModelDescription::from_string(&xml::model_description()).unwrap();
    assert_eq!(md.guid, xml::guid());
    let cs = md.coSimulation.as_ref().unwrap();
    assert_eq!(cs.modelIdentifier, "SpurGearPair");
    assert!(cs.canHandleVariableCommunicationStepSize);
    assert!(cs.canGetAndSetFMUstate && cs.canSerializeFMUstate);
    let me = md.modelExchange.as_ref().unwrap();
    assert_eq!(me.modelIdentifier, "SpurGearPair");
    assert!(me.providesDirectionalDerivative && cs.providesDirectionalDerivative);
    let de = md.defaultExperiment.as_ref().unwrap();
    assert_eq!(de.stopTime.as_deref(), Some("0.1"));
    assert_eq!(de.stepSize.as_deref(), Some("0.0001"));

    assert_eq!(md.modelVariables.len(), variables::VARIABLES.len());
    for (sv, v) in md.modelVariables.iter().zip(variables::VARIABLES.iter()) {
        assert_eq!(sv.name, v.name);
        assert_eq!(sv.valueReference, v.vr);
        assert_eq!(
            sv.variableType.name(),
            v.var_type().xml_name(),
            "{}",
            v.name
        );
        // Start values in the XML parse back to the table's values exactly.
        match (v.start(), sv.variableType.start()) {
            (None, None) => {}
            (Some(variables::Start::Real(x)), Some(s)) => {
                assert_eq!(
                    s.parse::<f64>().unwrap().to_bits(),
                    x.to_bits(),
                    "{}",
                    v.name
                )
            }
            (Some(variables::Start::Integer(i)), Some(s)) => assert_eq!(s, &i.to_string()),
            (Some(variables::Start::Boolean(b)), Some(s)) => assert_eq!(s, &b.to_string()),
            other => panic!("{}: start {other:?}", v.name),
        }
        if let VariableType::Real { unit, .. } = &sv.variableType {
            assert_eq!(unit.as_deref(), v.info().unit, "{}", v.name);
        }
    }
    let n_outputs = md
        .modelVariables
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .count();
    assert_eq!(md.outputs.len(), n_outputs);
    for name in [
        "pinion_speed",
        "drive_torque",
        "load_torque",
        "mesh_force",
        "dte",
        "dte_rate",
        "x_p",
        "y_p",
        "theta_p",
        "x_g",
        "y_g",
        "theta_g",
        "vx_p",
        "vy_p",
        "omega_p",
        "vx_g",
        "vy_g",
        "omega_g",
        "backlash",
        "pressure_angle",
        "center_distance",
        "mesh_stiffness",
        "contact",
        "contact_losses",
        "gear_shaft_speed",
        "torque_reaction",
        "bearing_force_p",
        "bearing_force_g",
        "backlash_model",
        "stiffness_model",
        "backlash_nominal",
        "rel_tol",
    ] {
        md.variable_by_name(name)
            .unwrap_or_else(|_| panic!("the required interface names `{name}`"));
    }
    // Units carry display units where natural. (fmi-rs 0.3.4 looks for a misspelt
    // `UnitDefintions` element, so its parsed unit list is empty: check the text.)
    let text = xml::model_description();
    let rpm = 30.0 / std::f64::consts::PI;
    assert!(text.contains(&format!(
        "<Unit name=\"rad/s\">\n      <BaseUnit s=\"-1\" rad=\"1\"/>\n      <DisplayUnit name=\"rpm\" factor=\"{}\"/>",
        xml::real_text(rpm)
    )));
    let speed = md.variable_by_name("pinion_speed").unwrap();
    let start: f64 = speed
        .variableType
        .start()
        .as_ref()
        .unwrap()
        .parse()
        .unwrap();
    assert!((start * rpm - 1500.0).abs() < 1e-9);
    for v in variables::VARIABLES.iter() {
        if let Some(u) = v.info().unit {
            assert!(
                text.contains(&format!("<Unit name=\"{u}\">")),
                "unit {u} undefined"
            );
        }
    }
}

#[test]
fn html_documentation_describes_every_variable() {
    let html = docs::index_html();
    for v in variables::VARIABLES.iter() {
        assert!(
            html.contains(&format!("<code>{}</code>", v.name)),
            "{}",
            v.name
        );
    }
    assert!(html.contains(&xml::guid()));
}

/// The second model on the FMI layer: its checked-in model description and docs table are
/// current, and fmi-rs parses the description as valid FMI 2.0 with the declared
/// interface.
#[test]
fn torsional_shaft_files_are_current_and_valid() {
    let xml = torsional_shaft_fmu::model_description();
    let on_disk = std::fs::read_to_string(root().join(torsional_shaft_fmu::MODEL_DESCRIPTION_PATH))
        .unwrap_or_else(|e| panic!("modelDescription/TorsionalShaft.xml: {e}; {HOW}"));
    assert!(
        on_disk == xml,
        "modelDescription/TorsionalShaft.xml is stale; {HOW}"
    );
    let doc = std::fs::read_to_string(root().join(torsional_shaft_fmu::DOCS_PATH)).unwrap();
    assert!(
        torsional_shaft_fmu::with_current_table(&doc).as_deref() == Some(doc.as_str()),
        "the table in docs/fmu-shaft.md is stale; {HOW}"
    );
    let md = ModelDescription::from_string(&xml)
        .unwrap_or_else(|e| panic!("fmi-rs rejects TorsionalShaft.xml: {e:?}"));
    let problems: Vec<String> = md.validate().into_iter().map(|p| p.message).collect();
    assert!(problems.is_empty(), "{problems:#?}");
    assert_eq!(md.guid, torsional_shaft_fmu::guid());
    let names: Vec<&str> = md.modelVariables.iter().map(|v| v.name.as_str()).collect();
    for n in [
        "stiffness",
        "damping",
        "angle_a",
        "speed_a",
        "angle_b",
        "speed_b",
        "torque_a",
        "torque_b",
    ] {
        assert!(names.contains(&n), "{n} missing from {names:?}");
    }
}

/// The drivetrain components on the FMI layer: each one's checked-in model description and
/// docs table are current, fmi-rs parses the description as valid FMI 2.0, and the
/// connection names of docs/fmu-motor.md and docs/fmu-load.md are there with their units.
fn component_files_are_current_and_valid(
    what: &str,
    xml: String,
    md_path: &str,
    docs_path: &str,
    current_table: fn(&str) -> Option<String>,
    guid: String,
    required: &[(&str, Causality, Option<&str>)],
) {
    let on_disk = std::fs::read_to_string(root().join(md_path))
        .unwrap_or_else(|e| panic!("{md_path}: {e}; {HOW}"));
    assert!(on_disk == xml, "{md_path} is stale; {HOW}");
    let doc = std::fs::read_to_string(root().join(docs_path)).unwrap();
    assert!(
        current_table(&doc).as_deref() == Some(doc.as_str()),
        "the table in {docs_path} is stale; {HOW}"
    );
    let md = ModelDescription::from_string(&xml)
        .unwrap_or_else(|e| panic!("fmi-rs rejects {what}: {e:?}"));
    let problems: Vec<String> = md.validate().into_iter().map(|p| p.message).collect();
    assert!(problems.is_empty(), "{what}: {problems:#?}");
    assert_eq!(md.guid, guid);
    let cs = md.coSimulation.as_ref().unwrap();
    assert_eq!(cs.modelIdentifier, what);
    assert!(cs.canGetAndSetFMUstate && cs.canSerializeFMUstate);
    for (name, causality, unit) in required {
        let v = md
            .variable_by_name(name)
            .unwrap_or_else(|_| panic!("{what} lacks `{name}`"));
        assert_eq!(v.causality, *causality, "{what}.{name}");
        if let VariableType::Real { unit: u, .. } = &v.variableType {
            assert_eq!(u.as_deref(), *unit, "{what}.{name}");
        }
    }
    // Speeds display in rpm (fmi-rs misses the unit list: check the text).
    assert!(xml.contains("<DisplayUnit name=\"rpm\""), "{what}");
}

#[test]
fn motor_files_are_current_and_valid() {
    use Causality::*;
    component_files_are_current_and_valid(
        "Motor",
        motor_fmu::model_description(),
        motor_fmu::MODEL_DESCRIPTION_PATH,
        motor_fmu::DOCS_PATH,
        motor_fmu::with_current_table,
        motor_fmu::guid(),
        &[
            ("torque_law", Parameter, None),
            ("inertia", Parameter, Some("kg.m2")),
            ("initial_speed", Parameter, Some("rad/s")),
            ("speed_setpoint", Input, Some("rad/s")),
            ("voltage", Input, Some("V")),
            ("shaft_torque", Input, Some("N.m")),
            ("angle", Output, Some("rad")),
            ("speed", Output, Some("rad/s")),
            ("acceleration", Output, Some("rad/s2")),
            ("motor_torque", Output, Some("N.m")),
            ("power", Output, Some("W")),
            ("current", Output, Some("A")),
        ],
    );
}

#[test]
fn load_files_are_current_and_valid() {
    use Causality::*;
    component_files_are_current_and_valid(
        "Load",
        load_fmu::model_description(),
        load_fmu::MODEL_DESCRIPTION_PATH,
        load_fmu::DOCS_PATH,
        load_fmu::with_current_table,
        load_fmu::guid(),
        &[
            ("load_law", Parameter, None),
            ("inertia", Parameter, Some("kg.m2")),
            ("quadratic_coefficient", Parameter, Some("N.m.s2/rad2")),
            ("shaft_torque", Input, Some("N.m")),
            ("angle", Output, Some("rad")),
            ("speed", Output, Some("rad/s")),
            ("acceleration", Output, Some("rad/s2")),
            ("load_torque", Output, Some("N.m")),
            ("power", Output, Some("W")),
        ],
    );
}

/// Names in value-reference order (1, 2, …) as masters were configured with them before
/// the explicit `time` variable (value reference 0) was removed.
const EARLIER_VALUE_REFERENCES: [&str; 68] = [
    "pinion_speed",
    "drive_torque",
    "load_torque",
    "mesh_force",
    "dte",
    "dte_rate",
    "x_p",
    "y_p",
    "theta_p",
    "x_g",
    "y_g",
    "theta_g",
    "vx_p",
    "vy_p",
    "omega_p",
    "vx_g",
    "vy_g",
    "omega_g",
    "backlash",
    "backlash_rate",
    "pressure_angle",
    "line_of_action_angle",
    "center_distance",
    "mesh_stiffness",
    "mesh_phase",
    "contact",
    "contact_losses",
    "back_flank_impacts",
    "gear_shaft_speed",
    "torque_reaction",
    "bearing_force_p",
    "bearing_force_g",
    "teeth_pinion",
    "teeth_gear",
    "module",
    "face_width",
    "pressure_angle_nominal",
    "bore_diameter_pinion",
    "bore_diameter_gear",
    "youngs_modulus",
    "poisson_ratio",
    "density",
    "mass_pinion",
    "mass_gear",
    "inertia_pinion",
    "inertia_gear",
    "bearing_stiffness_pinion_x",
    "bearing_stiffness_pinion_y",
    "bearing_stiffness_gear_x",
    "bearing_stiffness_gear_y",
    "bearing_damping_ratio",
    "bearings_locked",
    "stiffness_model",
    "mesh_stiffness_mean",
    "mesh_stiffness_harmonic_ratio",
    "mesh_stiffness_single",
    "mesh_stiffness_double",
    "mesh_damping_ratio",
    "backlash_model",
    "backlash_nominal",
    "transmission_error_amplitude",
    "initial_state",
    "rel_tol",
    "abs_tol",
    "max_step",
    "fixed_step",
    "event_tol",
    "pinion_shaft_speed",
];

#[test]
fn no_independent_variable_and_the_value_references_stay() {
    // FMI 2.0 needs no explicit `time`; FMI Library printed "Start attribute is required"
    // for it twice per load.
    let text = xml::model_description();
    assert!(!text.contains("causality=\"independent\""));
    assert!(!text.contains("name=\"time\""));
    let md = ModelDescription::from_string(&text).unwrap();
    let names: Vec<(u32, &str)> = md
        .modelVariables
        .iter()
        .map(|v| (v.valueReference, v.name.as_str()))
        .collect();
    let earlier: Vec<(u32, &str)> = (1..)
        .zip(EARLIER_VALUE_REFERENCES.iter().copied())
        .collect();
    // Earlier rows keep their value references; new ones are only appended.
    assert_eq!(&names[..earlier.len()], earlier);
}
