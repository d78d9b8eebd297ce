//! `gearpair params` end to end: the built binary, its text and JSON output, its errors.

use crate::cli_common::{gearpair, stderr, stdout};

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
fn text_lists_parameters_by_role_and_derived_values_with_units() {
    let o = gearpair(&["params"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("contact_ratio "))
        .expect("a contact_ratio line");
    let value: f64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!((value - 1.674).abs() < 0.005, "contact ratio {value}");
    // Parameters in their display units.
    for (name, value, unit) in [
        ("module", "2.5", "mm"),
        ("youngs_modulus", "207", "GPa"),
        ("drive_torque", "10", "N·m"),
        ("pinion_speed", "1500", "rpm"),
    ] {
        let line = text
            .lines()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("no line for {name}"));
        let words: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(&words[1..3], [value, unit], "{line}");
    }
    for heading in [
        "Design [design]",
        "Operating point [operating_point]",
        "Solver settings [solver]",
    ] {
        assert!(text.contains(heading), "{heading}");
    }
    assert!(text.contains("Derived quantities"));
}

#[test]
fn json_has_every_parameter_of_the_table_and_consistent_derived_values() {
    let v = json(&["params", "--json"]);
    let listed = v["parameters"].as_array().unwrap();
    let table = gearpair_core::PARAMETERS;
    assert_eq!(listed.len(), table.len());
    for (i, p) in listed.iter().zip(table) {
        assert_eq!(i["name"], p.name);
        assert_eq!(i["role"], p.role.section());
        assert!(i["unit"].is_string() && i["description"].as_str().unwrap().len() > 3);
        assert!(i["allowed"].is_string() && i["display"].is_string());
    }
    let value = |n: &str| listed.iter().find(|i| i["name"] == n).unwrap()["value"].clone();
    // SI values, independently of the library: 2.5 mm, 20°, 1500 rpm.
    assert_eq!(value("module"), 2.5e-3);
    assert_eq!(value("pressure_angle_nominal"), 20f64.to_radians());
    assert_eq!(value("pinion_speed"), 1500.0 * std::f64::consts::PI / 30.0);
    assert_eq!(value("load_torque"), serde_json::Value::Null);
    assert_eq!(value("backlash_model"), "fixed");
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
fn params_file_and_set_are_applied_with_units_and_former_names_noted() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("p.toml");
    std::fs::write(
        &path,
        "[design]\nteeth_pinion = 30\n[operating_point]\ndrive_torque = 20.0\nspeed_rpm = 3000\n",
    )
    .unwrap();
    let args = [
        "params",
        "--json",
        "--params",
        path.to_str().unwrap(),
        "--set",
        "module=3 mm",
        "--set",
        "backlash_model=time-varying",
    ];
    let o = gearpair(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("`speed_rpm` is a former name: write `pinion_speed`"),
        "{}",
        stderr(&o)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let input = |n: &str| {
        v["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .find(|i| i["name"] == n)
            .unwrap()["value"]
            .clone()
    };
    assert_eq!(input("teeth_pinion"), 30);
    assert_eq!(input("drive_torque"), 20.0);
    assert_eq!(input("module"), 3e-3);
    assert_eq!(input("backlash_model"), "time_varying");
    assert_eq!(input("pinion_speed"), 3000.0 * std::f64::consts::PI / 30.0);
    let r_bp = 3e-3 * 30.0 * 20f64.to_radians().cos() / 2.0;
    assert!((derived(&v, "base_radius_pinion") - r_bp).abs() < 1e-12);
}

#[test]
fn bad_parameter_files_exit_2_naming_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("bad.toml", "backlash_nominal = -1.0\n", "backlash_nominal"),
        ("nan.json", r#"{"youngs_modulus": -5}"#, "youngs_modulus"),
        (
            "typo.toml",
            "backlsh = 1e-4\n",
            "did you mean `backlash_nominal`?",
        ),
        ("syntax.toml", "module = = 3\n", "syntax.toml"),
        (
            "angle.toml",
            "pressure_angle_deg = 50.0\n",
            "(50 deg) is invalid: must be in (0, 45) deg",
        ),
        (
            "unit.toml",
            "module = \"3 furlong\"\n",
            "unknown unit `furlong`",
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
    for (set, needle) in [
        ("modul=3", "did you mean `module`?"),
        ("module", "expected NAME=VALUE"),
        ("teeth_pinion=3", "an integer in [5, 10000]"),
    ] {
        let o = gearpair(&["params", "--set", set]);
        assert_eq!(o.status.code(), Some(2), "{set}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{set}: {}", stderr(&o));
    }
    let o = gearpair(&["params", "--params", "/no/such/params.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("/no/such/params.toml"));
    let o = gearpair(&["params", "--jsn"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--jsn"));
}

#[test]
fn markdown_reference_is_the_checked_in_page() {
    let o = gearpair(&["params", "--markdown"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/parameters.md"))
        .unwrap();
    assert_eq!(stdout(&o), page);
}
