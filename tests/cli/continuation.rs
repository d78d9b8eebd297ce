//! `gearpair continue`: the files it writes and refused arguments.

use crate::cli_common::{gearpair, stderr};

#[test]
fn a_short_continuation_writes_the_branch_its_points_and_the_figure() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_string_lossy().into_owned();
    let (csv, json, plot) = (path("c.csv"), path("c.json"), path("c.png"));
    // 4450–4600 rpm, fixed backlash: the period-1 orbit's contact loss vanishes near 4514 rpm.
    let o = gearpair(&[
        "continue",
        "--from",
        "4450 rpm",
        "--to",
        "4600 rpm",
        "--sweep-speeds",
        "6",
        "--out",
        &csv,
        "--json",
        &json,
        "--plot",
        &plot,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    assert_eq!(header.last(), Some(&"mu10_abs"));
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    assert!(rows.len() >= 5, "{} points", rows.len());
    let num = |r: &Vec<String>, name: &str| r[col(name)].parse::<f64>().unwrap();
    for r in &rows {
        // The largest multiplier's modulus is the first modulus, and stability follows it.
        assert_eq!(num(r, "largest_multiplier"), num(r, "mu1_abs"));
        assert_eq!(r[col("stable")] == "true", num(r, "mu1_abs") < 1.0);
        assert!(num(r, "dte_min") <= num(r, "dte_max"));
    }
    let first = &rows[0];
    let last = rows.last().unwrap();
    assert!((num(first, "pinion_speed_rpm") - 4450.0).abs() < 1e-9);
    assert!(num(last, "pinion_speed_rpm") >= 4600.0);
    assert!(num(first, "drive_gap_min") < 0.0 && num(last, "drive_gap_min") > 0.0);
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(j["settings"]["parameter"], "pinion_speed");
    let special = j["branches"][0]["special_points"].as_array().unwrap();
    let grazing: Vec<f64> = special
        .iter()
        .filter(|s| s["kind"] == "grazing")
        .map(|s| s["parameter"].as_f64().unwrap() * 60.0 / (2.0 * std::f64::consts::PI))
        .collect();
    assert_eq!(grazing.len(), 1, "{special:?}");
    assert!((4450.0..4600.0).contains(&grazing[0]), "{grazing:?}");
    assert_eq!(
        j["branches"][0]["points"][0]["multipliers"]
            .as_array()
            .unwrap()
            .len(),
        10
    );
    let img = image::open(&plot).unwrap();
    assert_eq!((img.width(), img.height()), (1600, 1000));
}

#[test]
fn bad_continuation_arguments_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("c.csv").to_string_lossy().into_owned();
    let cases: [(&[&str], &str); 9] = [
        (&["--param", "no_such"], "no_such"),
        (
            &["--param", "backlash_model", "--from", "0", "--to", "1"],
            "not a real number",
        ),
        (&["--param", "mesh_damping_ratio"], "--from is required"),
        (&["--from", "fast"], "--from fast"),
        (&["--from", "2000 rpm", "--to", "2000 rpm"], "`to`"),
        (&["--from", "-100 rpm"], "pinion_speed must stay > 0"),
        (&["--periods", "0"], "`periods`"),
        (&["--plot", "c.svg"], "PNG"),
        (&["--set", "drive_mode=torque"], "speed-driven"),
    ];
    for (args, needle) in cases {
        let mut all = vec!["continue", "--out", &csv];
        all.extend_from_slice(args);
        let o = gearpair(&all);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(
            !std::path::Path::new(&csv).exists(),
            "{args:?} wrote a file"
        );
    }
}
