//! `gearpair runup`: the files it writes, what it reports, and refused arguments.

use crate::cli_common::{gearpair, stderr, stdout};

#[test]
fn a_short_run_up_writes_the_samples_and_both_figures() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_string_lossy().into_owned();
    let (csv, plot, campbell) = (path("r.csv"), path("r.png"), path("c.png"));
    let o = gearpair(&[
        "runup",
        "--rpm-low",
        "1000",
        "--rpm-high",
        "1500",
        "--ramp-time",
        "0.1",
        "--dt",
        "1e-4",
        "--window",
        "128",
        "--out",
        &csv,
        "--plot",
        &plot,
        "--campbell",
        &campbell,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[0], "time");
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 2001, "0.2 s at 1e-4 s, both ends");
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    // The speed follows the set-point up and back down (a 100 rad/s loop lags a little).
    let (set, mean) = (col("speed_setpoint_rpm"), col("pinion_speed_mean_rpm"));
    let top = rows.iter().map(|r| r[mean]).fold(0.0, f64::max);
    assert!((top - 1500.0).abs() < 60.0, "top speed {top} rpm");
    let last = rows.last().unwrap();
    assert!((last[set] - 1000.0).abs() < 1e-9, "{}", last[set]);
    assert!((last[mean] - 1000.0).abs() < 60.0, "{}", last[mean]);
    for png in [&plot, &campbell, &path("c-down.png")] {
        let img = image::open(png).unwrap();
        assert!(img.width() > 500, "{png}");
    }
    assert!(
        stdout(&o).contains("contact loss: run-up from none"),
        "{}",
        stdout(&o)
    );
}

#[test]
fn bad_run_up_arguments_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("r.csv").to_string_lossy().into_owned();
    for (args, needle) in [
        (vec!["--rpm-high", "500"], "speed_high"),
        (vec!["--ramp-time", "0"], "ramp_time"),
        (vec!["--dt", "0.5"], "dt"),
        (vec!["--droop=-1"], "droop"),
        (vec!["--window", "4"], "--window"),
        (vec!["--plot", "x.svg"], "--plot"),
        (vec!["--set", "modul=3"], "module"),
    ] {
        let mut all = vec!["runup", "--out", &csv];
        all.extend(args.iter().copied());
        let o = gearpair(&all);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(
            !std::path::Path::new(&csv).exists(),
            "{args:?} wrote a file"
        );
    }
}
