//! `gearpair runup`: a motor run-up through the mesh resonance and back down on the
//! torque-driven model (`gearpair_analysis::runup`), written as CSV, a PNG of the DTE and
//! the mesh force against the instantaneous speed, and Campbell diagrams of the DTE.

use crate::params_cmd::load_params;
use crate::plot::{ExtraPanel, PALETTE, ScatterFigure, ScatterPanel, Series};
use crate::{CliError, check_outputs, check_png, create_output, install_ctrlc};
use clap::Args;
use gearpair_analysis::{RunUp, RunUpPlan, run_up};
use gearpair_core::{rad_s_to_rpm, rpm_to_rad_s};
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, Args)]
pub(crate) struct RunUpArgs {
    /// Motor speed set-point at the start and the end (rpm)
    #[arg(long, value_name = "RPM", default_value_t = 3000.0)]
    rpm_low: f64,
    /// Set-point at the top of the ramp (rpm)
    #[arg(long, value_name = "RPM", default_value_t = 5500.0)]
    rpm_high: f64,
    /// Duration of the ramp up and of the ramp down, each (s)
    #[arg(long, value_name = "S", default_value_t = 4.0)]
    ramp_time: f64,
    /// Dwell at the top between the ramps (s)
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    dwell: f64,
    /// Control interval of the motor law and sampling step (s)
    #[arg(long, value_name = "S", default_value_t = 5e-5)]
    dt: f64,
    /// Droop of the motor law T = T_0 + k_d (Ω_set − ω) (N·m·s/rad; default: a 100 rad/s
    /// speed loop on the pair's rigid-body inertia)
    #[arg(long, value_name = "NMS")]
    droop: Option<f64>,
    /// Parameter file (TOML, or JSON by the .json extension); `drive_mode` is set to torque
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
    /// Sets a parameter, after the file (repeatable), as for `simulate`
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
    /// Samples: time, set-point, speeds, drive torque, DTE, mesh force, contact (CSV)
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// PNG: DTE (run-up and run-down side by side) and the peak mesh force against the
    /// pinion speed
    #[arg(long, value_name = "FILE")]
    plot: Option<PathBuf>,
    /// PNG: Campbell diagram of the run-up (DTE spectrum against speed, mesh orders marked);
    /// the run-down's goes to the same name with `-down` before the extension
    #[arg(long, value_name = "FILE")]
    campbell: Option<PathBuf>,
    /// Samples per spectrum window of the Campbell diagram
    #[arg(long, value_name = "N", default_value_t = 1024)]
    window: usize,
}

fn usage(msg: impl Into<String>) -> CliError {
    CliError::Usage(msg.into())
}

pub(crate) fn run(args: &RunUpArgs) -> Result<(), CliError> {
    let p = load_params(args.params.as_deref(), &args.set)?;
    p.validate()?;
    for (name, v) in [("rpm-low", args.rpm_low), ("rpm-high", args.rpm_high)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(usage(format!(
                "--{name} = {v} is invalid: must be finite and >= 0 rpm"
            )));
        }
    }
    if args.window < 16 {
        return Err(usage(format!(
            "--window = {} is invalid: must be at least 16",
            args.window
        )));
    }
    let plan = RunUpPlan {
        speed_low: rpm_to_rad_s(args.rpm_low),
        speed_high: rpm_to_rad_s(args.rpm_high),
        ramp_time: args.ramp_time,
        dwell: args.dwell,
        dt: args.dt,
        droop: args.droop,
    };
    let campbell_down = args.campbell.as_ref().map(|c| {
        let stem = c
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        c.with_file_name(format!("{stem}-down.png"))
    });
    let mut outputs = vec![("--out", args.out.as_path())];
    for (name, path) in [
        ("--plot", &args.plot),
        ("--campbell", &args.campbell),
        ("--campbell", &campbell_down),
    ] {
        if let Some(path) = path {
            check_png(name, path)?;
            outputs.push((name, path.as_path()));
        }
    }
    check_outputs(&outputs)?;
    install_ctrlc("gearpair: interrupted; a second Ctrl-C stops at once");
    let started = Instant::now();
    let bar = indicatif::ProgressBar::new(1000);
    let result = run_up(&p, &plan, |f| bar.set_position((f * 1000.0) as u64));
    bar.finish_and_clear();
    let run = result.map_err(|e| match e {
        gearpair_analysis::RunUpError::Simulation { .. } => CliError::Runtime(e.to_string()),
        _ => usage(e.to_string()),
    })?;
    let elapsed = started.elapsed().as_secs_f64();
    write_csv(&args.out, &run)?;
    let mut report = format!(
        "wrote {} ({} samples) in {elapsed:.2} s ({:.3} s per simulated second); droop {} N·m·s/rad\n",
        args.out.display(),
        run.samples.len(),
        elapsed / plan.duration(),
        crate::format_number(run.droop),
    );
    let rpm = |w: Option<f64>| {
        w.map_or("none".to_string(), |w| {
            format!("{:.0} rpm", rad_s_to_rpm(w))
        })
    };
    report += &format!(
        "contact loss: run-up from {} to {}; run-down from {} to {}\n",
        rpm(run.first_loss_speed(1, 200, 5)),
        rpm(run.last_loss_speed(1)),
        rpm(run.first_loss_speed(-1, 200, 5)),
        rpm(run.last_loss_speed(-1)),
    );
    if let Some(path) = &args.plot {
        speed_figure(path, &run)?;
        report += &format!("wrote {}\n", path.display());
    }
    if let (Some(up), Some(down)) = (&args.campbell, &campbell_down) {
        let campbell = run
            .campbell(args.window)
            .map_err(|e| usage(format!("--window: {e}")))?;
        let f_max = campbell.order_frequency(3.5, args.rpm_high.max(args.rpm_low));
        let nyquist = 0.5 / args.dt;
        for (path, direction) in [(up, 1), (down, -1)] {
            crate::plot_campbell::campbell_figure(
                path,
                &campbell,
                direction,
                f_max.min(nyquist),
                (1400, 900),
            )
            .map_err(|e| CliError::Runtime(e.to_string()))?;
            report += &format!("wrote {}\n", path.display());
        }
    }
    crate::print_stdout(&report)
}

fn write_csv(path: &std::path::Path, run: &RunUp) -> Result<(), CliError> {
    let file = create_output("--out", path)?;
    let mut w = std::io::BufWriter::new(file.file());
    let io = |e: std::io::Error| CliError::Runtime(format!("cannot write {}: {e}", path.display()));
    writeln!(
        w,
        "time,direction,speed_setpoint_rpm,pinion_speed_rpm,pinion_speed_mean_rpm,drive_torque,dte,mesh_force,contact,contact_losses"
    )
    .map_err(io)?;
    for s in &run.samples {
        writeln!(
            w,
            "{:e},{},{:e},{:e},{:e},{:e},{:e},{:e},{},{}",
            s.time,
            s.direction,
            rad_s_to_rpm(s.speed_setpoint),
            rad_s_to_rpm(s.pinion_speed),
            rad_s_to_rpm(s.pinion_speed_mean),
            s.drive_torque,
            s.dte,
            s.mesh_force,
            s.contact,
            s.contact_losses
        )
        .map_err(io)?;
    }
    w.flush().map_err(io)?;
    drop(w);
    file.commit()
        .map_err(|e| CliError::Runtime(format!("cannot write {}: {e}", path.display())))
}

/// DTE against the mean speed of each control interval, run-up and run-down side by side;
/// under them the largest mesh force per 10 rpm of speed on both ramps.
fn speed_figure(path: &std::path::Path, run: &RunUp) -> Result<(), CliError> {
    let points = |direction: i8| -> Vec<(f64, f64)> {
        run.samples
            .iter()
            .filter(|s| s.direction == direction)
            .map(|s| (rad_s_to_rpm(s.pinion_speed_mean), s.dte * 1e6))
            .collect()
    };
    let peak_force = |direction: i8| -> Vec<(f64, f64)> {
        let mut bins = std::collections::BTreeMap::<i64, f64>::new();
        for s in run.samples.iter().filter(|s| s.direction == direction) {
            let bin = (rad_s_to_rpm(s.pinion_speed_mean) / 10.0).round() as i64;
            let e = bins.entry(bin).or_insert(f64::MIN);
            *e = e.max(s.mesh_force);
        }
        bins.into_iter()
            .map(|(b, f)| (b as f64 * 10.0, f))
            .collect()
    };
    let series = |label: &str, color, points| Series {
        label: label.into(),
        color,
        points,
    };
    let fig = ScatterFigure {
        title: "Run-up and run-down through the mesh resonance (torque-driven pair, droop motor)"
            .into(),
        x_label: "pinion speed, mean over a control interval [rpm]".into(),
        y_label: "DTE [µm]".into(),
        panels: vec![
            ScatterPanel {
                title: "run-up".into(),
                series: vec![series("run-up", PALETTE[0], points(1))],
            },
            ScatterPanel {
                title: "run-down".into(),
                series: vec![series("run-down", PALETTE[1], points(-1))],
            },
        ],
        extras: vec![ExtraPanel {
            title: "largest mesh force per 10 rpm".into(),
            y_label: "F_m [N]".into(),
            series: vec![
                series("run-up", PALETTE[0], peak_force(1)),
                series("run-down", PALETTE[1], peak_force(-1)),
            ],
            zero_line: false,
        }],
        ..Default::default()
    };
    crate::plot::scatter_figure(path, &fig, (1600, 1000))
        .map_err(|e| CliError::Runtime(e.to_string()))
}
