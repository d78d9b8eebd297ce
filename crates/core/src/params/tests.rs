use super::*;
use std::collections::BTreeSet;

#[test]
fn defaults_are_valid() {
    Params::default().validate().unwrap();
}

#[test]
fn names_are_unique_including_former_names() {
    let mut names = BTreeSet::new();
    for p in PARAMETERS {
        assert!(names.insert(p.name), "{} twice", p.name);
        for a in p.aliases {
            assert!(names.insert(a.name), "former name {} twice", a.name);
        }
    }
}

#[test]
fn every_row_reads_and_writes_its_own_field() {
    for p in PARAMETERS {
        let mut params = Params::default();
        let changed = match (p.get)(&params) {
            Value::Real(x) => Value::Real(x * 1.5 + 1e-3),
            Value::Integer(i) => Value::Integer(if p.name.starts_with("teeth") {
                i + 1
            } else {
                1 - i.min(1)
            }),
            Value::Boolean(b) => Value::Boolean(!b),
            Value::Absent => Value::Real(3.0),
        };
        (p.set)(&mut params, changed).unwrap();
        assert_eq!((p.get)(&params), changed, "{}", p.name);
        // Exactly one parameter changed: the row's own.
        for other in PARAMETERS.iter().filter(|o| o.name != p.name) {
            assert_eq!(
                (other.get)(&params),
                other.default_value(),
                "setting {} changed {}",
                p.name,
                other.name
            );
        }
    }
}

#[test]
fn display_units_belong_to_the_unit() {
    for p in PARAMETERS {
        if let Some(d) = p.display_unit {
            let u = p
                .unit
                .unwrap_or_else(|| panic!("{}: display unit, no unit", p.name));
            assert!(
                u.display_unit(d).is_some(),
                "{}: {d} is no display unit of {}",
                p.name,
                u.name
            );
        }
        if !matches!(p.kind, Kind::Real | Kind::OptionalReal) {
            assert!(p.unit.is_none(), "{}: only reals carry units", p.name);
        }
    }
}

#[test]
fn bad_values_name_the_field_and_the_allowed_range() {
    let cases: [(&str, Value, &str); 12] = [
        (
            "teeth_pinion",
            Value::Integer(4),
            "an integer in [5, 10000]",
        ),
        ("module", Value::Real(-1.0), "finite and > 0"),
        ("face_width", Value::Real(0.0), "finite and > 0"),
        ("youngs_modulus", Value::Real(f64::NAN), "finite and > 0"),
        (
            "pressure_angle_nominal",
            Value::Real(45f64.to_radians()),
            "in (0, 45) deg",
        ),
        ("pressure_angle_nominal", Value::Real(0.0), "in (0, 45) deg"),
        ("backlash_nominal", Value::Real(-1e-6), "finite and >= 0"),
        ("mesh_damping_ratio", Value::Real(-0.1), "in [0, 10]"),
        (
            "bearing_stiffness_gear_y",
            Value::Real(0.0),
            "finite and > 0",
        ),
        ("drive_torque", Value::Real(f64::INFINITY), "|x| < 1e7 N·m"),
        ("load_torque", Value::Real(f64::NAN), "|x| < 1e7 N·m"),
        ("pinion_speed", Value::Real(2e5), "|x| <= 1e6 rpm"),
    ];
    for (name, value, allowed) in cases {
        let mut p = Params::default();
        (parameter(name).unwrap().set)(&mut p, value).unwrap();
        let err = p.validate().unwrap_err().to_string();
        assert!(
            err.contains(&format!("`{name}`")),
            "{err} should name {name}"
        );
        assert!(err.contains(allowed), "{err} should say {allowed}");
    }
    let mut p = Params::default();
    p.design.backlash_nominal = 2.0 * p.design.module;
    let err = p.validate().unwrap_err().to_string();
    assert!(
        err.contains("backlash_nominal") && err.contains("one module"),
        "{err}"
    );
}

#[test]
fn setters_refuse_what_the_field_cannot_hold_and_change_nothing() {
    let mut p = Params::default();
    for (name, bad) in [
        ("teeth_pinion", Value::Integer(-1)),
        ("backlash_model", Value::Integer(3)),
        ("stiffness_model", Value::Integer(-1)),
        ("initial_state", Value::Integer(2)),
        ("bearings_locked", Value::Real(1.0)),
        ("module", Value::Boolean(true)),
    ] {
        assert!(
            (parameter(name).unwrap().set)(&mut p, bad).is_err(),
            "{name}"
        );
    }
    assert_eq!(p, Params::default());
}

fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> std::path::PathBuf {
    let path = dir.path().join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn files_load_flat_or_by_section_with_units_and_defaults() {
    let dir = tempfile::tempdir().unwrap();
    let flat = write(
        &dir,
        "flat.toml",
        "backlash_model = \"time_varying\"\ndrive_torque = 20\nmodule = \"3 mm\"\n\
         pinion_speed = \"1500 rpm\"\nbacklash_nominal = \"50 µm\"\n",
    );
    let (p, notes) = Params::from_file_with_notes(&flat).unwrap();
    assert!(notes.is_empty());
    assert_eq!(p.design.backlash_model, BacklashModel::TimeVarying);
    assert_eq!(p.operating_point.drive_torque, 20.0);
    assert_eq!(p.design.module, 3e-3);
    assert_eq!(p.design.backlash_nominal, 5e-5);
    assert_eq!(
        p.operating_point.pinion_speed,
        Params::default().operating_point.pinion_speed
    );
    assert_eq!(p.design.teeth_pinion, 27);

    let sections = write(
        &dir,
        "s.toml",
        "[design]\nmodule = 3e-3\n[operating_point]\nload_torque = 12.5\n[solver]\nrel_tol = 1e-8\n\
         [initial]\ninitial_state = \"rest\"\n",
    );
    let p = Params::from_file(&sections).unwrap();
    assert_eq!(p.design.module, 3e-3);
    assert_eq!(p.operating_point.load_torque, Some(12.5));
    assert_eq!(p.solver.rel_tol, 1e-8);
    assert_eq!(p.initial.initial_state, InitialState::Rest);

    let json = write(
        &dir,
        "p.json",
        r#"{"backlash_nominal": 5e-5, "stiffness_model": "constant", "load_torque": null}"#,
    );
    let p = Params::from_file(&json).unwrap();
    assert_eq!(p.design.backlash_nominal, 5e-5);
    assert_eq!(p.design.stiffness_model, StiffnessModel::Constant);
    assert_eq!(p.operating_point.load_torque, None);

    // What a sweep records (the serialised parameters) reads back as the same parameters.
    let mut custom = Params::default();
    custom.design.module = 3e-3;
    custom.operating_point.load_torque = Some(-4.0);
    custom.design.backlash_model = BacklashModel::TimeVaryingConsistent;
    let back = write(&dir, "back.json", &serde_json::to_string(&custom).unwrap());
    assert_eq!(Params::from_file(&back).unwrap(), custom);
}

#[test]
fn former_names_still_load_with_a_note_and_the_same_bits() {
    let dir = tempfile::tempdir().unwrap();
    let old = write(
        &dir,
        "old.toml",
        "speed_rpm = 4200\npressure_angle_deg = 22.5\nbacklash = 5e-5\n",
    );
    let (p, notes) = Params::from_file_with_notes(&old).unwrap();
    assert_eq!(
        p.operating_point.pinion_speed,
        4200.0 * std::f64::consts::PI / 30.0
    );
    assert_eq!(p.design.pressure_angle_nominal, 22.5f64.to_radians());
    assert_eq!(p.design.backlash_nominal, 5e-5);
    assert_eq!(notes.len(), 3, "{notes:?}");
    assert!(
        notes
            .iter()
            .any(|n| n.contains("`speed_rpm` is a former name: write `pinion_speed`")),
        "{notes:?}"
    );
    // A former and a current name for the same parameter are refused.
    let both = write(
        &dir,
        "both.toml",
        "backlash = 5e-5\nbacklash_nominal = 1e-4\n",
    );
    let err = Params::from_file(&both).unwrap_err().to_string();
    assert!(err.contains("`backlash_nominal` is given twice"), "{err}");
}

#[test]
fn bad_files_are_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "a.toml",
            "mesh_damping_ration = 0.3\n",
            "did you mean `mesh_damping_ratio`?",
        ),
        (
            "b.json",
            r#"{"teeth_pinon": 30}"#,
            "did you mean `teeth_pinion`?",
        ),
        (
            "c.toml",
            "no_such_field = 1.0\n",
            "unknown parameter `no_such_field`",
        ),
        ("d.toml", "backlash_nominal = -1.0\n", "backlash_nominal"),
        (
            "e.toml",
            "module = \"2.5 inch\"\n",
            "unknown unit `inch` for `module`; use m, mm, µm",
        ),
        (
            "f.toml",
            "[design]\nrel_tol = 1e-8\n",
            "`rel_tol` belongs in [solver], not in [design]",
        ),
        (
            "g.toml",
            "backlash_model = \"wobbly\"\n",
            "one of fixed, time_varying, time_varying_consistent",
        ),
        ("h.toml", "teeth_pinion = 27.5\n", "expected an integer"),
        ("i.toml", "bearings_locked = 1\n", "expected true or false"),
        ("j.toml", "poisson_ratio = \"0.3 m\"\n", "dimensionless"),
    ];
    for (name, text, expected) in cases {
        let path = write(&dir, name, text);
        let err = Params::from_file(&path).unwrap_err().to_string();
        assert!(err.contains(expected), "{name}: {err}");
    }
    assert_eq!(suggest_field("colour_of_the_gearbox"), None);
    assert_eq!(edit_distance("kitten", "sitting"), 3);
}

#[test]
fn assignments_set_any_parameter_from_text() {
    let mut p = Params::default();
    for (text, check) in [
        ("pinion_speed=4200 rpm", "pinion_speed"),
        ("backlash_model = time-varying", "backlash_model"),
        ("load_torque=balanced", "load_torque"),
        ("bearings_locked=true", "bearings_locked"),
        ("module=3 mm", "module"),
    ] {
        let (name, value) = parse_assignment(text).unwrap();
        assert_eq!(p.set_from_text(&name, &value).unwrap(), None, "{check}");
    }
    assert_eq!(p.operating_point.pinion_speed, units::rpm_to_rad_s(4200.0));
    assert_eq!(p.design.backlash_model, BacklashModel::TimeVarying);
    assert!(p.design.bearings_locked);
    assert_eq!(p.design.module, 3e-3);
    let note = p.set_from_text("speed_rpm", "1000").unwrap().unwrap();
    assert!(note.contains("pinion_speed"), "{note}");
    assert_eq!(p.operating_point.pinion_speed, units::rpm_to_rad_s(1000.0));
    assert!(
        p.set_from_text("modul", "1")
            .unwrap_err()
            .contains("did you mean `module`?")
    );
    assert!(parse_assignment("module").is_err());
}

#[test]
fn choices_parse_their_names_and_other_names() {
    assert_eq!(
        BacklashModel::parse("Time-Varying"),
        Some(BacklashModel::TimeVarying)
    );
    assert_eq!(
        BacklashModel::parse("consistent"),
        Some(BacklashModel::TimeVaryingConsistent)
    );
    assert_eq!(
        StiffnessModel::parse("pe"),
        Some(StiffnessModel::PotentialEnergy)
    );
    assert_eq!(BacklashModel::parse("nope"), None);
    for m in BacklashModel::ALL.iter().copied() {
        assert_eq!(BacklashModel::from_code(m.code()), Some(m));
        assert_eq!(BacklashModel::parse(m.name()), Some(m));
    }
}

#[test]
fn the_balanced_load_is_the_torque_ratio_of_the_base_radii() {
    let p = Params::default();
    let g = crate::geometry::Geometry::new(&p).unwrap();
    assert_eq!(p.load_torque().unwrap(), 10.0 * g.r_bg / g.r_bp);
    let op = OperatingPoint::balanced(100.0, 5.0);
    assert_eq!(op.load_torque, None);
}
