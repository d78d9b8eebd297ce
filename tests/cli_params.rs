//! `gearpair params` end to end: the built binary, its text and JSON output, its errors.

mod cli_common;
use cli_common::{gearpair, stderr, stdout};

fn json(args: &[&str]) -> serde_json::Value {
    let o = gearpair(args);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&o.stdout).expect("--json prints valid JSON")
}

fn derived(v: &serde_json::Value, name: &str) -> f64 {
    v["derived"]
        .as_array()
        .unwrap()
        .iter()
        .find(|q| q["name"] == name)
        .unwrap_or_else(|| panic!("no derived quantity `{name}`"))["value"]
        .as_f64()
        .unwrap()
}

#[test]
fn text_lists_inputs_and_derived_values_with_units() {
    let o = gearpair(&["params"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("contact_ratio "))
        .expect("a contact_ratio line");
    let value: f64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!((value - 1.674).abs() < 0.005, "contact ratio {value}");
    // Inputs with their units.
    for (name, unit) in [
        ("module", "m"),
        ("youngs_modulus", "Pa"),
        ("drive_torque", "N·m"),
    ] {
        let line = text
            .lines()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("no line for {name}"));
        assert!(line.split_whitespace().any(|w| w == unit), "{line}");
    }
    assert!(text.contains("Derived quantities"));
}

#[test]
fn json_has_every_input_and_consistent_derived_values() {
    let v = json(&["params", "--json"]);
    let inputs = v["inputs"].as_array().unwrap();
    // Every Params field appears, with a unit and a description (the default Params
    // serialised by serde is the reference list of fields).
    let reference = serde_json::to_value(gearpair_core::Params::default()).unwrap();
    let fields = reference.as_object().unwrap();
    assert_eq!(inputs.len(), fields.len());
    for (name, value) in fields {
        let i = inputs
            .iter()
            .find(|i| i["name"] == name.as_str())
            .unwrap_or_else(|| panic!("input {name} missing"));
        assert_eq!(&i["value"], value, "{name}");
        assert!(i["unit"].is_string() && i["description"].as_str().unwrap().len() > 3);
    }
    let eps = derived(&v, "contact_ratio");
    assert!((eps - 1.674).abs() < 0.005, "contact ratio {eps}");
    // r_bp = m z_p cos α0 / 2, independently of the library.
    let r_bp = 2.5e-3 * 27.0 * 20f64.to_radians().cos() / 2.0;
    assert!((derived(&v, "base_radius_pinion") - r_bp).abs() < 1e-12);
    for q in v["derived"].as_array().unwrap() {
        assert!(q["unit"].is_string(), "{q}");
        assert!(q["value"].is_number(), "{q}");
    }
}

#[test]
fn params_file_is_applied() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("p.toml");
    std::fs::write(&path, "teeth_pinion = 30\ndrive_torque = 20.0\n").unwrap();
    let v = json(&["params", "--json", "--params", path.to_str().unwrap()]);
    let input = |n: &str| {
        v["inputs"]
            .as_array()
            .unwrap()
            .iter()
            .find(|i| i["name"] == n)
            .unwrap()["value"]
            .clone()
    };
    assert_eq!(input("teeth_pinion"), 30);
    assert_eq!(input("drive_torque"), 20.0);
    let r_bp = 2.5e-3 * 30.0 * 20f64.to_radians().cos() / 2.0;
    assert!((derived(&v, "base_radius_pinion") - r_bp).abs() < 1e-12);
}

#[test]
fn bad_parameter_files_exit_2_naming_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("bad.toml", "backlash = -1.0\n", "backlash"),
        ("nan.json", r#"{"youngs_modulus": -5}"#, "youngs_modulus"),
        ("typo.toml", "backlsh = 1e-4\n", "backlsh"),
        ("syntax.toml", "module = = 3\n", "syntax.toml"),
        (
            "angle.toml",
            "pressure_angle_deg = 50.0\n",
            "pressure_angle_deg",
        ),
    ];
    for (file, content, needle) in cases {
        let path = dir.path().join(file);
        std::fs::write(&path, content).unwrap();
        let o = gearpair(&["params", "--params", path.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{file}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(err.contains(needle), "{file}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let o = gearpair(&["params", "--params", "/no/such/params.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("/no/such/params.toml"));
    let o = gearpair(&["params", "--jsn"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--jsn"));
}
