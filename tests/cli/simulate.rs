//! `gearpair simulate` end to end: the built binary, its CSV, its PNG, its errors.

use std::path::Path;

use crate::cli_common::{gearpair, stderr};

struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Csv {
    fn read(path: &Path) -> Csv {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
        let rows = lines
            .map(|l| {
                let cells: Vec<f64> = l
                    .split(',')
                    .map(|c| {
                        c.parse()
                            .unwrap_or_else(|_| panic!("cell `{c}` is not a number"))
                    })
                    .collect();
                assert_eq!(cells.len(), header.len(), "ragged row");
                cells
            })
            .collect();
        Csv { header, rows }
    }
    fn col(&self, name: &str) -> Vec<f64> {
        let i = self
            .header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}"));
        self.rows.iter().map(|r| r[i]).collect()
    }
}

/// The header line documented in docs/cli.md (the line of the `text` block that starts
/// with `time,`).
fn documented_header() -> Vec<String> {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/cli.md")).unwrap();
    let line = doc
        .lines()
        .find(|l| l.starts_with("time,mesh_force,"))
        .expect("docs/cli.md documents the CSV header");
    line.split(',').map(String::from).collect()
}

fn base_radius_pinion() -> f64 {
    // r_bp = m z_p cos α0 / 2 for the default gears, computed here, not by the library.
    2.5e-3 * 27.0 * 20f64.to_radians().cos() / 2.0
}

#[test]
fn simulate_writes_the_documented_csv_and_a_nonblank_png() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv");
    let png = dir.path().join("run.png");
    let o = gearpair(&[
        "simulate",
        "--speed",
        "1500",
        "--duration",
        "0.2",
        "--backlash",
        "time-varying",
        "--out",
        csv.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));

    let data = Csv::read(&csv);
    assert_eq!(data.header, documented_header());
    // 0.2 s at the default step 1e-5 s (1/(40·675 Hz) is longer): 20001 rows, uniform.
    let t = data.col("time");
    assert_eq!(t.len(), 20_001);
    assert_eq!(t[0], 0.0);
    assert!((t[t.len() - 1] - 0.2).abs() < 1e-12);
    assert!(t.windows(2).all(|w| ((w[1] - w[0]) - 1e-5).abs() < 1e-12));
    for c in data.col("contact") {
        assert!(c == 1.0 || c == 0.0 || c == -1.0, "contact code {c}");
    }
    // The time-varying model moves the backlash with the bearings.
    let b = data.col("backlash");
    let spread =
        b.iter().cloned().fold(f64::MIN, f64::max) - b.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread > 0.0, "time-varying backlash is constant");

    // After the transient the mean mesh force balances the drive torque: T_p / r_bp.
    let f = data.col("mesh_force");
    let steady: Vec<f64> = t
        .iter()
        .zip(&f)
        .filter(|(t, _)| **t >= 0.1)
        .map(|(_, f)| *f)
        .collect();
    let mean = steady.iter().sum::<f64>() / steady.len() as f64;
    let expected = 10.0 / base_radius_pinion();
    assert!(
        ((mean - expected) / expected).abs() < 0.01,
        "mean force {mean} vs {expected}"
    );

    let img = image::open(&png).expect("the PNG decodes").to_rgb8();
    assert_eq!(img.dimensions(), (1600, 1200));
    let ink = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(ink > 1600 * 1200 / 20, "only {ink} non-background pixels");
}

#[test]
fn torque_and_stiffness_options_change_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("c.csv");
    let strobe = dir.path().join("p.csv");
    let o = gearpair(&[
        "simulate",
        "--speed",
        "1000",
        "--duration",
        "0.1",
        "--torque",
        "20",
        "--stiffness",
        "constant",
        "--dt",
        "2e-5",
        "--out",
        csv.to_str().unwrap(),
        "--poincare",
        strobe.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let data = Csv::read(&csv);
    assert_eq!(data.rows.len(), 5001);
    // Constant stiffness: k_m never changes.
    let k = data.col("mesh_stiffness");
    assert!(k.iter().all(|&v| v == k[0]));
    let f = data.col("mesh_force");
    let t = data.col("time");
    let steady: Vec<f64> = t
        .iter()
        .zip(&f)
        .filter(|(t, _)| **t >= 0.05)
        .map(|(_, f)| *f)
        .collect();
    let mean = steady.iter().sum::<f64>() / steady.len() as f64;
    let expected = 20.0 / base_radius_pinion();
    assert!(
        ((mean - expected) / expected).abs() < 0.01,
        "mean force {mean} vs {expected}"
    );
    // Poincaré rows: once per mesh period (1/450 s) from 0.05 s to 0.1 s, exactly on time.
    let p = Csv::read(&strobe);
    assert_eq!(p.header, data.header);
    let tp = p.col("time");
    let period = 1.0 / 450.0;
    assert_eq!(tp.len(), 23);
    for (i, t) in tp.iter().enumerate() {
        let k = (t / period).round();
        assert!((t - k * period).abs() < 1e-12, "strobe {i} at {t}");
    }
}

#[test]
fn contact_loss_shows_in_the_contact_column_and_the_counter() {
    // Light load near the 4000 rpm resonance: the teeth separate once per mesh period.
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("loss.csv");
    let o = gearpair(&[
        "simulate",
        "--speed",
        "4000",
        "--duration",
        "0.05",
        "--torque",
        "10",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let data = Csv::read(&csv);
    let contact = data.col("contact");
    let dte = data.col("dte");
    let b = data.col("backlash");
    assert!(contact.contains(&0.0), "no separation");
    // The code agrees with δ against ±b_t wherever δ is clearly on one side.
    for ((c, d), b) in contact.iter().zip(&dte).zip(&b) {
        if *d > b * 1.001 {
            assert_eq!(*c, 1.0);
        } else if d.abs() < b * 0.999 {
            assert_eq!(*c, 0.0);
        }
    }
    let losses = data.col("contact_losses");
    assert!(*losses.last().unwrap() > 0.0);
    assert!(
        losses.windows(2).all(|w| w[1] >= w[0]),
        "the counter never decreases"
    );
}

#[test]
fn bad_arguments_exit_2_with_a_message_naming_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.csv");
    let out = out.to_str().unwrap();
    let bad_params = dir.path().join("bad.toml");
    std::fs::write(&bad_params, "mesh_damping_ratio = -0.5\n").unwrap();
    let bad_params = bad_params.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--duration", "-1"], "--duration"),
        (vec!["--duration", "0"], "--duration"),
        (vec!["--speed", "-100"], "--speed"),
        (vec!["--backlash", "elastic"], "elastic"),
        (vec!["--stiffness", "soft"], "soft"),
        (vec!["--torque", "nan"], "--torque"),
        (vec!["--params", "/no/such/file.toml"], "/no/such/file.toml"),
        (vec!["--params", bad_params], "mesh_damping_ratio"),
        (vec!["--dt", "-1e-5"], "--dt"),
        (vec!["--plot", "/no/such/dir/x.png"], "/no/such/dir"),
        (vec!["--plot-size", "20x20"], "20x20"),
        (vec!["--sped", "100"], "--sped"),
    ];
    for (extra, needle) in cases {
        let mut args = vec!["simulate", "--duration", "0.01", "--out", out];
        args.extend(&extra);
        let o = gearpair(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(needle), "{extra:?}: {err}");
        assert!(!err.contains("panicked"), "{extra:?}: {err}");
    }
    // Missing --out, and an output file in a directory that does not exist.
    let o = gearpair(&["simulate", "--duration", "0.01"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--out"));
    let o = gearpair(&[
        "simulate",
        "--duration",
        "0.01",
        "--out",
        "/no/such/dir/run.csv",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("/no/such/dir/run.csv"));
}

/// Files in `dir` other than those named: a temporary file left behind shows here.
fn others(dir: &Path, known: &[&str]) -> Vec<String> {
    crate::cli_common::files_starting_with(dir, "")
        .into_iter()
        .filter(|n| !known.contains(&n.as_str()))
        .collect()
}

#[test]
fn existing_outputs_survive_a_failed_run() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv");
    let png = dir.path().join("run.png");
    std::fs::write(&csv, "old results\n").unwrap();
    std::fs::write(&png, "old plot").unwrap();
    // A fixed step far beyond the stability limit: the state blows up at t ≈ 7.5 ms,
    // after hundreds of rows were written (the old writer left them, truncated mid-row).
    let unstable = dir.path().join("unstable.toml");
    std::fs::write(&unstable, "fixed_step = 2e-4\n").unwrap();
    let o = gearpair(&[
        "simulate",
        "--duration",
        "0.05",
        "--params",
        unstable.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("the simulation failed"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "old results\n");
    assert_eq!(std::fs::read_to_string(&png).unwrap(), "old plot");
    let known = ["run.csv", "run.png", "unstable.toml"];
    assert!(
        others(dir.path(), &known).is_empty(),
        "{:?}",
        others(dir.path(), &known)
    );

    // Bad options after the file exists: refused before anything is opened.
    for extra in [
        &["--dt", "-1"][..],
        &["--plot", "run.svg"],
        &["--sped", "1"],
    ] {
        let mut args = vec![
            "simulate",
            "--duration",
            "0.01",
            "--out",
            csv.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = gearpair(&args);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        assert_eq!(std::fs::read_to_string(&csv).unwrap(), "old results\n");
    }
}

#[test]
fn outputs_naming_the_same_file_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    let a = dir.path().join("a.csv");
    let same = dir.path().join("sub").join("..").join("a.csv");
    let o = gearpair(&[
        "simulate",
        "--duration",
        "0.01",
        "--out",
        a.to_str().unwrap(),
        "--poincare",
        same.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("--out and --poincare name the same file"),
        "{err}"
    );
    assert!(!a.exists(), "nothing is written");
}

#[test]
fn a_bad_plot_extension_is_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv");
    // 1000 s would take minutes to simulate: the refusal comes first.
    let o = gearpair(&[
        "simulate",
        "--duration",
        "1000",
        "--dt",
        "1e-3",
        "--out",
        csv.to_str().unwrap(),
        "--plot",
        dir.path().join("run.svg").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains(".png"), "{}", stderr(&o));
    assert!(o.stdout.is_empty());
    assert!(others(dir.path(), &[]).is_empty(), "no file is created");
}

#[test]
fn ctrl_c_writes_the_rows_done_and_a_crash_keeps_the_old_file() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv");
    let args = [
        "simulate",
        "--duration",
        "1000",
        "--dt",
        "1e-2",
        "--out",
        csv.to_str().unwrap(),
    ];
    // A crash (SIGKILL: no handler runs) while the run writes: the old file is intact.
    std::fs::write(&csv, "old results\n").unwrap();
    let mut child = crate::cli_common::spawn_gearpair(&args);
    assert!(crate::cli_common::wait_for_file(
        &mut child,
        dir.path(),
        ".run.csv."
    ));
    crate::cli_common::signal(&child, "KILL");
    child.wait().unwrap();
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "old results\n");
    for leftover in others(dir.path(), &["run.csv"]) {
        // The temporary file of the killed run may remain; it never replaces anything.
        assert!(
            leftover.starts_with(".run.csv.") && leftover.contains(".tmp"),
            "{leftover}"
        );
        std::fs::remove_file(dir.path().join(leftover)).unwrap();
    }

    // Ctrl-C: the run stops after the current row and writes a complete, shorter file.
    let mut child = crate::cli_common::spawn_gearpair(&args);
    assert!(crate::cli_common::wait_for_file(
        &mut child,
        dir.path(),
        ".run.csv."
    ));
    let mut err = crate::cli_common::StderrWatch::new(&mut child);
    crate::cli_common::signal(&child, "INT");
    assert!(err.wait_for("interrupted"), "{}", err.seen);
    let status = child.wait().unwrap();
    let err = err.rest().to_string();
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("rows written"), "{err}");
    let data = Csv::read(&csv);
    assert_eq!(data.header, documented_header());
    let t = data.col("time");
    assert!(
        !t.is_empty() && *t.last().unwrap() < 1000.0,
        "{} rows",
        t.len()
    );
    assert!(t.windows(2).all(|w| ((w[1] - w[0]) - 1e-2).abs() < 1e-9));
    assert!(others(dir.path(), &["run.csv"]).is_empty());
}

#[test]
fn npy_output_holds_the_csv_values() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv");
    let npy = dir.path().join("run.npy");
    let strobe = dir.path().join("strobe.npy");
    let common = ["simulate", "--speed", "4000", "--duration", "0.02"];
    for (out, extra) in [(&csv, None), (&npy, Some(&strobe))] {
        let mut args = common.to_vec();
        args.extend(["--out", out.to_str().unwrap()]);
        if let Some(p) = extra {
            args.extend(["--poincare", p.to_str().unwrap()]);
        }
        let o = gearpair(&args);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let data = Csv::read(&csv);
    let bytes = std::fs::read(&npy).unwrap();
    // NumPy format 1.0: magic, version, header length, a Python dict padded to 64 bytes.
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
    let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + len]).unwrap();
    assert!(
        header.contains(&format!("'shape': ({},)", data.rows.len())),
        "{header}"
    );
    // Fields in the CSV's column order, each with its type.
    let mut at = 0;
    let mut types = Vec::new();
    for name in &data.header {
        let key = format!("('{name}', '");
        let i = header[at..]
            .find(&key)
            .unwrap_or_else(|| panic!("{name} in {header}"));
        at += i + key.len();
        types.push(&header[at..at + 3]);
    }
    let records = &bytes[10 + len..];
    let width = 8 * data.header.len();
    assert_eq!(records.len(), width * data.rows.len());
    for (record, row) in records.chunks_exact(width).zip(&data.rows) {
        for ((field, ty), v) in record.chunks_exact(8).zip(&types).zip(row) {
            let b: [u8; 8] = field.try_into().unwrap();
            let got = match *ty {
                "<f8" => f64::from_le_bytes(b),
                "<u8" => u64::from_le_bytes(b) as f64,
                "<i8" => i64::from_le_bytes(b) as f64,
                other => panic!("type {other}"),
            };
            assert_eq!(got.to_bits(), v.to_bits());
        }
    }
    assert!(std::fs::metadata(&strobe).unwrap().len() > 10 + len as u64);
}
