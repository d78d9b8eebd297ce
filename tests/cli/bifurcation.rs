//! `gearpair bifurcation` end to end: file schemas, thread independence, errors.

use std::path::Path;
use std::process::Output;

use crate::cli_common::{gearpair, stderr};

/// A short sweep across the 4000 rpm region, where the teeth separate.
fn short_sweep(dir: &Path, name: &str, extra: &[&str]) -> Output {
    let out = dir.join(format!("{name}.csv"));
    let mut args = vec![
        "bifurcation",
        "--rpm-min",
        "3700",
        "--rpm-max",
        "4300",
        "--speeds",
        "4",
        "--transient",
        "60",
        "--record",
        "20",
        "--max-sample-step",
        "2e-5",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    gearpair(&args)
}

#[test]
fn files_follow_the_documented_schemas() {
    let dir = tempfile::tempdir().unwrap();
    // Continuation (up and down sweeps), with the Lyapunov exponent.
    let o = short_sweep(dir.path(), "b", &["--lyapunov", "--mode", "continuation"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8(o.stdout.clone()).unwrap();
    assert!(stdout.contains("integration steps"), "{stdout}");

    let long = std::fs::read_to_string(dir.path().join("b.csv")).unwrap();
    let mut lines = long.lines();
    assert_eq!(
        lines.next().unwrap(),
        "backlash_model,direction,pinion_speed_rpm,sample,value"
    );
    let mut kinds = std::collections::BTreeSet::new();
    let mut models = std::collections::BTreeSet::new();
    for line in lines {
        let c: Vec<&str> = line.split(',').collect();
        assert_eq!(c.len(), 5, "{line}");
        models.insert(c[0].to_string());
        assert!(c[1] == "up" || c[1] == "down", "{line}");
        let speed: f64 = c[2].parse().unwrap();
        assert!((3700.0..=4300.0).contains(&speed));
        kinds.insert(c[3].to_string());
        let v: f64 = c[4].parse().unwrap();
        assert!(v.is_finite() && v > 0.0 && v < 2e-4, "DTE {v} m");
    }
    assert_eq!(
        kinds.into_iter().collect::<Vec<_>>(),
        ["maxima", "poincare"]
    );
    assert_eq!(
        models.into_iter().collect::<Vec<_>>(),
        ["fixed", "time_varying"]
    );

    let summary = std::fs::read_to_string(dir.path().join("b_summary.csv")).unwrap();
    let mut lines = summary.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for col in [
        "backlash_model",
        "direction",
        "pinion_speed_rpm",
        "distinct_poincare",
        "period",
        "distinct_maxima",
        "contact_losses_per_period",
        "back_flank_impacts",
        "peak_mesh_force",
        "lyapunov",
        "steps",
        "contact_mismatches",
        "error",
    ] {
        assert!(header.contains(&col), "summary lacks {col}");
    }
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 16, "2 models × 2 directions × 4 speeds");
    for r in &rows {
        assert_eq!(r.len(), header.len(), "{r:?}");
    }
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let losses: f64 = rows
        .iter()
        .map(|r| r[col("contact_losses_per_period")].parse::<f64>().unwrap())
        .sum();
    assert!(losses > 0.0, "the 4000 rpm region loses contact");
    for r in &rows {
        let p = r[col("period")];
        assert!(p.starts_with("period-") || p == "non-periodic", "{p}");
        // Every speed has an exponent, finite and far below the fastest possible growth
        // (a stiff mode at 8 kHz cannot amplify faster than ~1e5 1/s).
        let l: f64 = r[col("lyapunov")].parse().unwrap();
        assert!(l.is_finite() && l.abs() < 1e5, "λ = {l}");
        assert!(r[col("steps")].parse::<u64>().unwrap() > 0);
    }

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("b_summary.json")).unwrap())
            .unwrap();
    assert_eq!(json["variable"], "dte");
    assert_eq!(json["mode"], "continuation");
    assert_eq!(json["speeds"].as_array().unwrap().len(), 16);
    assert!(json["lyapunov"]["d0"].as_f64().unwrap() > 0.0);
    assert!(json["timing"]["steps"].as_u64().unwrap() > 0);
    assert!(json["timing"]["wall_seconds"].as_f64().unwrap() > 0.0);
    assert!(json["tolerance"].as_f64().unwrap() > 0.0);
    assert!(json["jumps"].is_array());

    let img = image::open(dir.path().join("b.png")).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (1800, 1200));
    let ink = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(ink > 20_000, "{ink}");
}

#[test]
fn one_and_two_threads_give_identical_files() {
    let dir = tempfile::tempdir().unwrap();
    for mode in ["continuation", "independent"] {
        for threads in ["1", "2"] {
            let name = format!("{mode}{threads}");
            let o = short_sweep(
                dir.path(),
                &name,
                &[
                    "--threads",
                    threads,
                    "--no-plot",
                    "--mode",
                    mode,
                    "--lyapunov",
                ],
            );
            assert!(o.status.success(), "{}", stderr(&o));
        }
        for file in ["{}.csv", "{}_summary.csv"] {
            let read = |t: &str| {
                std::fs::read(dir.path().join(file.replace("{}", &format!("{mode}{t}")))).unwrap()
            };
            assert!(
                read("1") == read("2"),
                "{mode}: {file} depends on the thread count"
            );
        }
    }
    let text = std::fs::read_to_string(dir.path().join("continuation1.csv")).unwrap();
    assert!(text.contains(",up,") && text.contains(",down,"));
    let text = std::fs::read_to_string(dir.path().join("independent1.csv")).unwrap();
    assert!(text.contains(",independent,"));
}

#[test]
fn default_mode_is_independent_speeds() {
    let dir = tempfile::tempdir().unwrap();
    let o = short_sweep(dir.path(), "d", &["--no-plot", "--backlash", "fixed"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let long = std::fs::read_to_string(dir.path().join("d.csv")).unwrap();
    assert!(long.lines().skip(1).all(|l| l.contains(",independent,")));
    let rows = std::fs::read_to_string(dir.path().join("d_summary.csv")).unwrap();
    assert_eq!(rows.lines().count(), 1 + 4, "header + 4 speeds");
    // No --lyapunov: the column is empty.
    let header: Vec<&str> = rows.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "lyapunov").unwrap();
    for l in rows.lines().skip(1) {
        assert_eq!(l.split(',').nth(col).unwrap(), "");
    }
}

#[test]
fn bad_options_exit_2_naming_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.csv");
    let out = out.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["--rpm-min", "500", "--rpm-max", "400"],
            "empty speed range",
        ),
        (vec!["--speeds", "0"], "--speeds"),
        (vec!["--rpm-min", "-100"], "--rpm-min"),
        (vec!["--variable", "temperature"], "temperature"),
        (vec!["--variable", "mesh_force"], "--tolerance"),
        (vec!["--backlash", "elastic"], "elastic"),
        (vec!["--mode", "sideways"], "sideways"),
        (vec!["--sampling", "minima"], "minima"),
        (vec!["--transient", "0"], "--transient"),
        (vec!["--record", "1"], "--record"),
        (vec!["--plot", "/no/such/dir/f.png"], "/no/such/dir"),
        (vec!["--lyapunov", "--lyapunov-d0", "0"], "--lyapunov-d0"),
        (vec!["--lyapunov", "--lyapunov-d0", "nan"], "--lyapunov-d0"),
        (
            vec!["--lyapunov", "--lyapunov-align", "301"],
            "--lyapunov-align",
        ),
    ];
    for (extra, needle) in cases {
        let mut args = vec!["bifurcation", "--out", out];
        if !extra.contains(&"--speeds") {
            args.extend(["--speeds", "2"]);
        }
        args.extend(&extra);
        let o = gearpair(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(needle), "{extra:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// The data rows of a CSV (header dropped).
fn rows(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(str::to_string)
        .collect()
}

#[test]
fn speed_indices_run_the_same_rows_as_the_full_grid() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, extra: &[&str]| {
        let out = dir.path().join(format!("{name}.csv"));
        let mut args = vec![
            "bifurcation",
            "--rpm-min",
            "3700",
            "--rpm-max",
            "4300",
            "--speeds",
            "5",
            "--transient",
            "60",
            "--record",
            "20",
            "--max-sample-step",
            "2e-5",
            "--no-plot",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = gearpair(&args);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        (
            rows(&out),
            rows(&dir.path().join(format!("{name}_summary.csv"))),
        )
    };
    let (full_long, full_summary) = run("full", &[]);
    // Rows of the full run: fixed speeds 0..5, then time_varying speeds 0..5.
    assert_eq!(full_summary.len(), 10);
    let speed = |row: &str| row.split(',').nth(2).unwrap().to_string();
    for (start, end) in [(1, 4), (4, 5)] {
        let (long, summary) = run(
            &format!("part{start}"),
            &["--speed-indices", &format!("{start}:{end}")],
        );
        // The summary rows of those speeds, bit for bit (numbers are written round-trip).
        let expected: Vec<String> = [0, 5]
            .iter()
            .flat_map(|m| full_summary[m + start..m + end].iter().cloned())
            .collect();
        assert_eq!(summary, expected, "summary of {start}:{end}");
        // The long rows of those speeds, in the same order.
        let speeds: Vec<String> = full_summary[start..end].iter().map(|r| speed(r)).collect();
        let expected: Vec<String> = full_long
            .iter()
            .filter(|r| speeds.contains(&speed(r)))
            .cloned()
            .collect();
        assert!(expected.len() >= 2 * (end - start) * 20, "{start}:{end}");
        assert_eq!(long, expected, "long CSV of {start}:{end}");
    }
}

#[test]
fn bad_speed_indices_exit_2_naming_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.csv");
    let out = out.to_str().unwrap();
    for (range, extra, needle) in [
        ("3", &[][..], "START:END"),
        ("a:3", &[], "`a`"),
        ("1:-2", &[], "`-2`"),
        ("2:2", &[], "selects no speed"),
        ("3:1", &[], "selects no speed"),
        ("0:5", &[], "past the grid of --speeds 4"),
        ("0:2", &["--mode", "continuation"], "--mode independent"),
    ] {
        let mut args = vec![
            "bifurcation",
            "--speeds",
            "4",
            "--no-plot",
            "--out",
            out,
            "--speed-indices",
            range,
        ];
        args.extend_from_slice(extra);
        let o = gearpair(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{range} {extra:?}: {err}");
        assert!(err.contains("--speed-indices"), "{range}: {err}");
        assert!(err.contains(needle), "{range}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    assert!(!Path::new(out).exists(), "nothing was run");
}

#[test]
fn huge_speed_counts_are_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b.csv");
    // Under a 1 GB address-space limit: the former code allocated the 8 GB speed list
    // (and 24 GB in all) before any check, which aborts here instead of exiting with 2.
    let cmd = format!(
        "ulimit -v 1000000 && exec '{}' bifurcation --speeds 1000000000 --out '{}'",
        env!("CARGO_BIN_EXE_gearpair"),
        out.display()
    );
    let o = std::process::Command::new("sh")
        .args(["-c", &cmd])
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--speeds") && err.contains("memory"), "{err}");
    assert!(err.contains("limit"), "{err}");
    assert!(
        !err.contains("panicked") && !err.contains("memory allocation"),
        "{err}"
    );
    assert!(!out.exists());
    // The same for the other size options.
    for (extra, needle) in [
        (vec!["--record", "4000000000"], "--record"),
        (vec!["--threads", "100000000"], "--threads"),
    ] {
        let mut args = vec!["bifurcation", "--out", out.to_str().unwrap()];
        args.extend(&extra);
        let o = gearpair(&args);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{extra:?}: {}", stderr(&o));
    }
}

#[test]
fn outputs_naming_the_same_file_or_a_bad_plot_are_refused_before_the_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b.csv");
    let png = dir.path().join("b.png");
    let out_s = out.to_str().unwrap();
    for (extra, needle) in [
        (vec!["--summary", out_s], "--out and --summary"),
        (
            vec!["--summary", png.to_str().unwrap()],
            "--summary and --plot",
        ),
        (
            vec!["--summary", dir.path().join("s.json").to_str().unwrap()],
            "the summary JSON",
        ),
        (vec!["--plot", "b.jpg"], ".png"),
    ] {
        // The default sweep (1200 speed runs, seconds) would run if the checks came late.
        let mut args = vec!["bifurcation", "--out", out_s];
        args.extend(&extra);
        let o = gearpair(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(needle), "{extra:?}: {err}");
        assert!(o.stdout.is_empty(), "{extra:?}: the sweep ran");
        assert!(
            crate::cli_common::files_starting_with(dir.path(), "").is_empty(),
            "{extra:?}: a file was created"
        );
    }
}

/// Slow speeds (seconds each, one thread), so that a Ctrl-C finds a speed running.
fn slow_sweep(out: &Path, extra: &[&str]) -> std::process::Child {
    let mut args = vec![
        "bifurcation",
        "--rpm-min",
        "100",
        "--rpm-max",
        "110",
        "--speeds",
        "3",
        "--backlash",
        "fixed",
        "--record",
        "2000",
        "--threads",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    crate::cli_common::spawn_gearpair(&args)
}

#[test]
fn a_second_ctrl_c_aborts_and_keeps_the_existing_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b.csv");
    let names = ["b.csv", "b_summary.csv", "b_summary.json", "b.png"];
    for n in names {
        std::fs::write(dir.path().join(n), format!("old {n}")).unwrap();
    }
    let mut child = slow_sweep(&out, &[]);
    // The temporary files exist once the checks passed and the sweep starts.
    assert!(crate::cli_common::wait_for_file(
        &mut child,
        dir.path(),
        ".b.csv."
    ));
    let mut err = crate::cli_common::StderrWatch::new(&mut child);
    crate::cli_common::signal(&child, "INT");
    // The first Ctrl-C was handled (the running speed goes on); the second aborts.
    assert!(err.wait_for("interrupted"), "{}", err.seen);
    crate::cli_common::signal(&child, "INT");
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{}", err.rest());
    for n in names {
        let text = std::fs::read_to_string(dir.path().join(n)).unwrap();
        assert_eq!(text, format!("old {n}"), "{n} was changed");
    }
    assert_eq!(
        crate::cli_common::files_starting_with(dir.path(), ""),
        {
            let mut v = names.map(String::from).to_vec();
            v.sort();
            v
        },
        "temporary files are removed"
    );
}

#[test]
fn a_first_ctrl_c_writes_the_finished_speeds_completely() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b.csv");
    std::fs::write(&out, "old").unwrap();
    let mut child = slow_sweep(&out, &["--no-plot"]);
    assert!(crate::cli_common::wait_for_file(
        &mut child,
        dir.path(),
        ".b.csv."
    ));
    let mut err = crate::cli_common::StderrWatch::new(&mut child);
    crate::cli_common::signal(&child, "INT");
    let status = child.wait().unwrap();
    let err = err.rest().to_string();
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("speed runs finished and written"), "{err}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("b_summary.json")).unwrap())
            .unwrap();
    assert_eq!(json["interrupted"], true);
    let n = json["speeds"].as_array().unwrap().len();
    assert!(n < 3, "{n} speeds: the interrupt stopped the sweep");
    let summary = std::fs::read_to_string(dir.path().join("b_summary.csv")).unwrap();
    assert_eq!(summary.lines().count(), 1 + n);
    let long = std::fs::read_to_string(&out).unwrap();
    assert!(long.starts_with("backlash_model,direction,pinion_speed_rpm,sample,value\n"));
    assert!(long.lines().skip(1).all(|l| l.split(',').count() == 5));
    assert_eq!(
        crate::cli_common::files_starting_with(dir.path(), "."),
        Vec::<String>::new()
    );
}

// ---------------------------------------------------------------------------------------------
// --from-csv: the summary JSON and the figure of a finished sweep, from its files.

/// The options of a short sweep (those of `short_sweep`, and `--backlash fixed`), with the
/// values of `extra`'s options replacing theirs and its other arguments appended.
fn grid(extra: &[&str]) -> Vec<String> {
    let mut args: Vec<String> = [
        "--rpm-min",
        "3700",
        "--rpm-max",
        "4300",
        "--speeds",
        "4",
        "--transient",
        "60",
        "--record",
        "20",
        "--max-sample-step",
        "2e-5",
        "--backlash",
        "fixed",
    ]
    .map(String::from)
    .to_vec();
    let options = args.len();
    let mut rest = extra.iter();
    while let Some(&a) = rest.next() {
        match (0..options).step_by(2).find(|&i| args[i] == a) {
            Some(i) => args[i + 1] = rest.next().unwrap().to_string(),
            None => args.push(a.to_string()),
        }
    }
    args
}

/// `gearpair bifurcation` with `grid(options)` and then `files`.
fn bifurcation(options: &[&str], files: &[&str]) -> Output {
    let mut args = vec!["bifurcation".to_string()];
    args.extend(grid(options));
    args.extend(files.iter().map(|f| f.to_string()));
    gearpair(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

/// The members of `timing` that describe the run rather than the results: with
/// --from-csv they are the --timing-* values (null without them).
const RUN_TIMING: [&str; 4] = [
    "wall_seconds",
    "cpu_seconds",
    "threads",
    "steps_per_cpu_second",
];

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The JSON without the run's timing members.
fn without_run_timing(mut json: serde_json::Value) -> serde_json::Value {
    let timing = json["timing"].as_object_mut().unwrap();
    for key in RUN_TIMING {
        assert!(timing.remove(key).is_some(), "timing.{key} is missing");
    }
    json
}

/// What a run printed from its jump report on (after the last `wrote` line).
fn jump_report(stdout: &str) -> String {
    let at = stdout.rfind("\nwrote ").unwrap();
    let rest = &stdout[at + 1..];
    rest[rest.find('\n').unwrap() + 1..].to_string()
}

#[test]
fn from_csv_writes_the_summary_json_and_the_figure_of_the_direct_run() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name);
    let p = |name: &str| path(name).to_str().unwrap().to_string();
    let cases: [&[&str]; 2] = [
        &["--backlash", "both", "--mode", "continuation", "--lyapunov"],
        &[
            "--backlash",
            "all",
            "--sampling",
            "poincare",
            "--plot-size",
            "900x600",
            "--set",
            "mesh_damping_ratio=0.1",
            "--speeds",
            "5",
            "--speed-indices",
            "1:4",
        ],
    ];
    for (i, options) in cases.iter().enumerate() {
        let o = bifurcation(
            options,
            &["--threads", "2", "--out", &p(&format!("d{i}.csv"))],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        let direct_out = String::from_utf8(o.stdout).unwrap();
        // The direct run's CSVs under other names, so that its JSON and PNG stay.
        for (from, to) in [
            ("d{}.csv", "r{}.csv"),
            ("d{}_summary.csv", "r{}_summary.csv"),
        ] {
            let name = |pattern: &str| pattern.replace("{}", &i.to_string());
            std::fs::copy(path(&name(from)), path(&name(to))).unwrap();
        }
        let o = bifurcation(options, &["--from-csv", &p(&format!("r{i}.csv"))]);
        let out = String::from_utf8(o.stdout.clone()).unwrap();
        assert!(o.status.success(), "{options:?}: {}", stderr(&o));
        let a = read_json(&path(&format!("d{i}_summary.json")));
        let b = read_json(&path(&format!("r{i}_summary.json")));
        let runs = a["speeds"].as_array().unwrap().len();
        assert_eq!(runs, if i == 0 { 16 } else { 9 });
        assert!(
            out.starts_with(&format!("read {runs} speed runs from ")),
            "{out}"
        );
        assert!(
            out.contains(&format!("wrote {}", p(&format!("r{i}.png")))),
            "{out}"
        );
        assert_eq!(jump_report(&out), jump_report(&direct_out), "{options:?}");
        for key in RUN_TIMING {
            assert!(b["timing"][key].is_null(), "{key}: {}", b["timing"]);
            assert!(!a["timing"][key].is_null(), "{key}: {}", a["timing"]);
        }
        assert!(b["timing"]["steps"].as_u64().unwrap() > 0);
        if i == 0 {
            assert!(!b["jumps"].as_array().unwrap().is_empty(), "{b}");
        }
        assert_eq!(without_run_timing(a), without_run_timing(b), "{options:?}");
        // The same figure, byte for byte.
        assert!(
            std::fs::read(path(&format!("d{i}.png"))).unwrap()
                == std::fs::read(path(&format!("r{i}.png"))).unwrap(),
            "{options:?}: the figures differ"
        );
    }

    // The run's timing, when given, is in the JSON; the rate is computed from it.
    let mut with_timing = cases[0].to_vec();
    with_timing.extend(["--no-plot", "--timing-wall", "12.5", "--timing-cpu", "20"]);
    with_timing.extend(["--timing-threads", "8"]);
    std::fs::remove_file(path("r0.png")).unwrap();
    let o = bifurcation(&with_timing, &["--from-csv", &p("r0.csv")]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!path("r0.png").exists(), "--no-plot");
    let t = &read_json(&path("r0_summary.json"))["timing"];
    assert_eq!(t["wall_seconds"], 12.5);
    assert_eq!(t["cpu_seconds"], 20.0);
    assert_eq!(t["threads"], 8);
    let steps = t["steps"].as_u64().unwrap() + t["lyapunov_steps"].as_u64().unwrap();
    assert_eq!(
        t["steps_per_cpu_second"].as_f64().unwrap(),
        steps as f64 / 20.0
    );
    assert_eq!(
        crate::cli_common::files_starting_with(dir.path(), "."),
        Vec::<String>::new()
    );
}

#[test]
fn from_csv_refuses_bad_input_with_exit_2_naming_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name);
    let p = |name: &str| path(name).to_str().unwrap().to_string();
    // Two runs over different speeds (one model, independent speeds, no figure).
    for (name, extra) in [("a", &[][..]), ("b", &["--rpm-min", "3600"][..])] {
        let o = bifurcation(extra, &["--no-plot", "--out", &p(&format!("{name}.csv"))]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let long = std::fs::read_to_string(path("a.csv")).unwrap();
    let mut lines: Vec<&str> = long.lines().collect();
    lines.remove(7);
    std::fs::write(path("short.csv"), lines.join("\n") + "\n").unwrap();
    std::fs::write(path("time.csv"), "time,dte\n0,0.0001\n").unwrap();
    std::fs::write(path("binary.csv"), [0xff, 0xfe, 0x00, 0x41]).unwrap();
    std::fs::copy(path("a_summary.csv"), path("s.json")).unwrap();
    // The outputs of --from-csv a.csv exist: an error leaves them as they are.
    std::fs::write(path("a_summary.json"), "old").unwrap();
    std::fs::write(path("a.png"), "old").unwrap();
    let (a, a_summary, b_summary) = (p("a.csv"), p("a_summary.csv"), p("b_summary.csv"));
    let jpg = p("a.jpg");
    let plot_jpg = ["--plot", jpg.as_str()];
    let (none, time, binary, short, s_json) = (
        p("none.csv"),
        p("time.csv"),
        p("binary.csv"),
        p("short.csv"),
        p("s.json"),
    );
    let cases: Vec<(&[&str], Vec<&str>, &str)> = vec![
        // Missing, unreadable and foreign files.
        (&[], vec![&none], "--from-csv"),
        (&[], vec![&none], "none.csv: cannot read it"),
        (&[], vec![&a, "--summary", &none], "--summary"),
        (
            &[],
            vec![&time, "--summary", &a_summary],
            "not a bifurcation CSV: its header is `time,dte`",
        ),
        (
            &[],
            vec![&a, "--summary", &a],
            "--from-csv and --summary name the same file",
        ),
        (
            &[],
            vec![&a, "--summary", &short],
            "line 1: not a bifurcation summary",
        ),
        (
            &[],
            vec![&binary, "--summary", &a_summary],
            "not a bifurcation CSV",
        ),
        (&[], vec![&a, "--summary", &binary], "not UTF-8"),
        // Files that are not of one sweep.
        (
            &[],
            vec![&short, "--summary", &a_summary],
            "not of one sweep",
        ),
        (&[], vec![&a, "--summary", &b_summary], "not of one sweep"),
        // Options that are not the run's.
        (
            &["--speeds", "5"],
            vec![&a],
            "check --rpm-min, --rpm-max, --speeds",
        ),
        (
            &["--rpm-min", "3600"],
            vec![&a],
            "summary row 1 is fixed, independent, 3700 rpm",
        ),
        (&["--record", "30"], vec![&a], "check --record"),
        (
            &["--max-sample-step", "1e-5"],
            vec![&a],
            "check --max-sample-step",
        ),
        (&["--lyapunov"], vec![&a], "check --lyapunov"),
        (&["--tolerance", "1e-12"], vec![&a], "check --tolerance"),
        (
            &["--backlash", "time-varying"],
            vec![&a],
            "check --backlash",
        ),
        (
            &["--backlash", "both"],
            vec![&a],
            "the next would be time_varying",
        ),
        (&["--mode", "continuation"], vec![&a], "check --mode"),
        (
            &["--variable", "mesh_force"],
            vec![&a],
            "--tolerance is required",
        ),
        // Options only a sweep has, outputs that would replace an input, bad values.
        (&["--threads", "2"], vec![&a], "'--threads <N>'"),
        (&["--out", "x.csv"], vec![&a], "'--out <FILE>'"),
        (
            &[],
            vec![&a, "--summary", &s_json],
            "would replace --summary's file",
        ),
        (&plot_jpg, vec![&a], ".png"),
        (
            &["--timing-cpu", "-1"],
            vec![&a],
            "--timing-cpu = -1 is invalid",
        ),
        (&["--timing-wall", "inf"], vec![&a], "--timing-wall"),
    ];
    for (options, files, needle) in &cases {
        let mut args = vec!["--from-csv"];
        args.extend(files);
        let o = bifurcation(options, &args);
        let err = stderr(&o);
        let what = format!("{options:?} {files:?}");
        assert_eq!(o.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains(needle), "{what}: `{needle}` not in {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(o.stdout.is_empty(), "{what}");
        assert_eq!(
            std::fs::read_to_string(path("a_summary.json")).unwrap(),
            "old"
        );
        assert_eq!(std::fs::read_to_string(path("a.png")).unwrap(), "old");
        assert_eq!(
            crate::cli_common::files_starting_with(dir.path(), "."),
            Vec::<String>::new()
        );
    }
    // --timing-* without --from-csv: a sweep measures its own.
    let o = bifurcation(&["--timing-cpu", "1"], &["--out", &p("c.csv")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--from-csv"), "{}", stderr(&o));
    assert!(!path("c.csv").exists());
    // With the run's own options the same files are accepted.
    let o = bifurcation(&[], &["--from-csv", &a]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(read_json(&path("a_summary.json"))["speeds"].is_array());
}
