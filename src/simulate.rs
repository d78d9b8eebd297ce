//! `gearpair simulate`: constant-speed run, time series (CSV or .npy), optional PNG sheet.

use crate::params_cmd::load_params;
use crate::plot::{self, SimulationSheet};
use crate::{CANCEL, CliError, format_number, print_stdout};
use clap::Args;
use gearpair_analysis::output::{AtomicFile, MemoryEstimate, TimeSeriesFormat, TimeSeriesWriter};
use gearpair_analysis::steady::{SteadyState, SteadySummary};
use gearpair_analysis::{Advance, mesh_period};
use gearpair_core::geometry::Geometry;
use gearpair_core::units::{rad_s_to_rpm, rpm_to_rad_s};
use gearpair_core::{BacklashModel, Outputs, Params, Simulator, StiffnessModel};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(Debug, Args)]
// Numbers may be negative (`--dt -1e-5`), so that the error is ours and names the
// argument, rather than clap mistaking `-1e-5` for a flag.
pub(crate) struct SimulateArgs {
    /// Pinion speed (rpm; default: `pinion_speed` of the parameters, 1500 rpm).
    #[arg(long, value_name = "RPM", allow_hyphen_values = true)]
    pub(crate) speed: Option<f64>,
    /// Simulated time (s).
    #[arg(
        long,
        value_name = "S",
        default_value_t = 0.2,
        allow_hyphen_values = true
    )]
    pub(crate) duration: f64,
    /// Backlash model: fixed, time-varying or consistent (default: the parameters').
    #[arg(long, value_name = "MODEL", value_parser = parse_backlash)]
    pub(crate) backlash: Option<BacklashModel>,
    /// Mesh stiffness model: potential-energy, rectangular, harmonic or constant.
    #[arg(long, value_name = "MODEL", value_parser = parse_stiffness)]
    pub(crate) stiffness: Option<StiffnessModel>,
    /// Drive torque on the pinion (N·m); the load torque stays balanced unless the
    /// parameter file sets `load_torque`.
    #[arg(long, value_name = "NM", allow_hyphen_values = true)]
    pub(crate) torque: Option<f64>,
    /// Parameter file (TOML, or JSON by the .json extension).
    #[arg(long, value_name = "FILE")]
    pub(crate) params: Option<PathBuf>,
    /// Sets a parameter, after the file (repeatable): `--set module="3 mm"`,
    /// `--set backlash_model=time_varying`, `--set pinion_speed="4200 rpm"`; the names
    /// and units `gearpair params` lists.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub(crate) set: Vec<String>,
    /// Output step (s; default: min(1e-5 s, 1/(40 f_mesh))).
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub(crate) dt: Option<f64>,
    /// Start of the steady state (s) for the phase portrait, the Poincaré points, the
    /// spectrum and the printed summary (default: half the duration).
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub(crate) transient: Option<f64>,
    /// Time series: a `time` column and every field of the simulator outputs; CSV, or a
    /// NumPy structured array when the name ends in .npy.
    #[arg(long, value_name = "FILE")]
    pub(crate) out: PathBuf,
    /// PNG sheet: DTE and mesh force vs time, phase portrait, Poincaré points, spectrum.
    #[arg(long, value_name = "FILE")]
    pub(crate) plot: Option<PathBuf>,
    /// Size of the PNG sheet in pixels.
    #[arg(long, value_name = "WxH", default_value = "1600x1200", value_parser = parse_size)]
    pub(crate) plot_size: (u32, u32),
    /// The stroboscopic samples (once per mesh period after the transient), same columns
    /// as --out; CSV or .npy by the extension.
    #[arg(long, value_name = "FILE")]
    pub(crate) poincare: Option<PathBuf>,
}

fn parse_backlash(s: &str) -> Result<BacklashModel, String> {
    BacklashModel::parse(s).ok_or_else(|| {
        format!("unknown backlash model `{s}` (expected fixed, time-varying or consistent)")
    })
}

fn parse_stiffness(s: &str) -> Result<StiffnessModel, String> {
    StiffnessModel::parse(s).ok_or_else(|| {
        format!(
            "unknown stiffness model `{s}` (expected potential-energy, rectangular, harmonic or constant)"
        )
    })
}

pub(crate) fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("`{s}` is not a size WxH in pixels, e.g. 1600x1200 (200..=20000 each)");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if (200..=20_000).contains(&w) && (150..=20_000).contains(&h) {
        Ok((w, h))
    } else {
        Err(bad())
    }
}

/// Largest CSV the command agrees to write (rows); beyond it a larger --dt is asked for.
const MAX_ROWS: f64 = 5e7;

/// What to run, resolved from the arguments and the parameters.
#[derive(Debug, Clone)]
pub(crate) struct Run {
    pub(crate) params: Params,
    /// Pinion speed (rad/s).
    pub(crate) omega: f64,
    pub(crate) drive_torque: f64,
    pub(crate) load_torque: f64,
    pub(crate) duration: f64,
    pub(crate) dt: f64,
    pub(crate) transient: f64,
    /// Mesh period (s; None at zero speed).
    pub(crate) mesh_period: Option<f64>,
    pub(crate) geometry: Geometry,
    /// Rows of the time series.
    pub(crate) rows: u64,
    pub(crate) out_format: TimeSeriesFormat,
    pub(crate) poincare_format: TimeSeriesFormat,
}

fn usage(msg: impl Into<String>) -> CliError {
    CliError::Usage(msg.into())
}

fn check_arg(name: &str, v: f64, ok: bool, allowed: &str) -> Result<(), CliError> {
    if v.is_finite() && ok {
        Ok(())
    } else {
        Err(usage(format!(
            "--{name} = {v} is invalid: must be {allowed}",
            v = gearpair_core::params::Compact(v)
        )))
    }
}

/// Validates the arguments and applies them to the parameters.
pub(crate) fn resolve(args: &SimulateArgs) -> Result<Run, CliError> {
    let mut p = load_params(args.params.as_deref(), &args.set)?;
    if let Some(speed) = args.speed {
        check_arg("speed", speed, speed >= 0.0, "finite and >= 0 rpm")?;
        p.operating_point.pinion_speed = rpm_to_rad_s(speed);
    }
    check_arg(
        "duration",
        args.duration,
        args.duration > 0.0,
        "finite and > 0 s",
    )?;
    if let Some(t) = args.torque {
        check_arg("torque", t, true, "finite")?;
        p.operating_point.drive_torque = t;
    }
    if let Some(b) = args.backlash {
        p.design.backlash_model = b;
    }
    if let Some(s) = args.stiffness {
        p.design.stiffness_model = s;
    }
    if p.operating_point.pinion_speed < 0.0 {
        return Err(usage(format!(
            "pinion_speed = {} rad/s from the parameters is negative; `simulate` needs a speed >= 0",
            gearpair_core::params::Compact(p.operating_point.pinion_speed)
        )));
    }
    // The overrides go through the same validation as a parameter file.
    p.validate()?;
    let geometry = Geometry::new(&p)?;
    let omega = p.operating_point.pinion_speed;
    let mesh_period = if omega > 0.0 {
        Some(mesh_period(p.design.teeth_pinion, omega).map_err(|e| usage(e.to_string()))?)
    } else {
        None
    };
    let dt = match args.dt {
        Some(dt) => {
            check_arg("dt", dt, dt > 0.0, "finite and > 0 s")?;
            dt
        }
        // 40 samples per mesh period resolve the mesh harmonics; 1e-5 s (100 kHz) resolves
        // the ringing of the highest coupled mode (≈ 8 kHz) at low speed.
        None => mesh_period.map_or(1e-5, |t| (t / 40.0).min(1e-5)),
    };
    if dt > args.duration {
        return Err(usage(format!(
            "--dt = {dt} s is longer than --duration = {} s",
            args.duration
        )));
    }
    let rows = args.duration / dt + 2.0;
    if rows > MAX_ROWS {
        return Err(usage(format!(
            "the run would write {rows:.3e} rows (more than {MAX_ROWS:e}); increase --dt or shorten --duration"
        )));
    }
    let transient = match args.transient {
        Some(t) => {
            check_arg(
                "transient",
                t,
                (0.0..args.duration).contains(&t),
                "finite, >= 0 and below --duration",
            )?;
            t
        }
        None => 0.5 * args.duration,
    };
    let load_torque = p
        .operating_point
        .load_torque
        .unwrap_or(p.operating_point.drive_torque * geometry.r_bg / geometry.r_bp);
    // The files: formats by extension, distinct paths in existing directories. Nothing
    // is opened before every check has passed.
    let format = |option: &str, path: &Path| {
        TimeSeriesFormat::for_path(path).map_err(|e| usage(format!("{option}: {e}")))
    };
    let out_format = format("--out", &args.out)?;
    let poincare_format = match &args.poincare {
        Some(path) => format("--poincare", path)?,
        None => TimeSeriesFormat::Csv,
    };
    if let Some(plot) = &args.plot {
        crate::check_png("--plot", plot)?;
    }
    let mut outputs: Vec<(&str, &Path)> = vec![("--out", &args.out)];
    outputs.extend(args.poincare.as_deref().map(|p| ("--poincare", p)));
    outputs.extend(args.plot.as_deref().map(|p| ("--plot", p)));
    crate::check_outputs(&outputs)?;
    let run = Run {
        omega,
        drive_torque: p.operating_point.drive_torque,
        load_torque,
        duration: args.duration,
        dt,
        transient,
        mesh_period,
        geometry,
        params: p,
        rows: output_count(args.duration, dt),
        out_format,
        poincare_format,
    };
    crate::check_memory("the run", &memory_estimate(&run, args))?;
    Ok(run)
}

/// What the run holds in memory (the time series itself streams to the file): the
/// Poincaré points, and with --plot the traces of the sheet, the spectrum and the image.
fn memory_estimate(run: &Run, args: &SimulateArgs) -> MemoryEstimate {
    let strobes = run
        .mesh_period
        .map_or(0.0, |t| (run.duration - run.transient) / t + 2.0);
    let steady_rows = (run.duration - run.transient) / run.dt + 2.0;
    let rows = run.duration / run.dt + 2.0;
    let plot = args.plot.is_some();
    let mut e = MemoryEstimate::default();
    e.add(
        format!("{strobes:.3e} Poincaré points (one per mesh period)"),
        "--duration, --transient, --speed",
        SteadyState::memory_estimate(0.0, strobes, false) + if plot { 16.0 * strobes } else { 0.0 },
    );
    if plot {
        e.add(
            format!("the sheet's traces and spectrum of {rows:.3e} rows"),
            "--duration, --dt",
            5.0 * 8.0 * rows + SteadyState::memory_estimate(steady_rows, 0.0, true),
        );
        let (w, h) = args.plot_size;
        e.add(
            format!("the {w}x{h} image"),
            "--plot-size",
            3.0 * w as f64 * h as f64,
        );
    }
    e
}

/// Output times: t_start + i dt while ≤ duration, and the end time itself.
pub(crate) fn output_times(t_start: f64, duration: f64, dt: f64) -> impl Iterator<Item = f64> {
    let n = (duration / dt * (1.0 + 1e-12)).floor() as u64;
    let last_on_grid = n as f64 * dt;
    let extra = duration - last_on_grid > 1e-9 * dt;
    (0..=n)
        .map(move |i| t_start + i as f64 * dt)
        .chain(extra.then_some(t_start + duration))
}

/// Number of times `output_times` gives (without iterating them).
pub(crate) fn output_count(duration: f64, dt: f64) -> u64 {
    let n = (duration / dt * (1.0 + 1e-12)).floor() as u64;
    let extra = duration - n as f64 * dt > 1e-9 * dt;
    n + 1 + u64::from(extra)
}

/// Stroboscopic times t_start + k T in [t_start + from, t_start + duration].
pub(crate) fn strobe_times(
    t_start: f64,
    from: f64,
    duration: f64,
    period: f64,
) -> impl Iterator<Item = f64> {
    let k0 = (from / period * (1.0 - 1e-12)).ceil().max(0.0) as u64;
    let k1 = (duration / period * (1.0 + 1e-12)).floor() as u64;
    (k0..=k1)
        .filter(move |&k| k as f64 * period <= duration * (1.0 + 1e-12))
        .map(move |k| t_start + k as f64 * period)
}

/// Advances `sys` through the union of the output and stroboscopic times, in order, and
/// hands each sample to its sink. A time in both lists is visited once. When `cancel`
/// becomes true it stops after the current output row and returns `Ok(false)`; `Ok(true)`
/// when every time was visited.
pub(crate) fn drive<S>(
    sys: &mut S,
    t_now: f64,
    outputs: impl Iterator<Item = f64>,
    strobes: impl Iterator<Item = f64>,
    cancel: &AtomicBool,
    mut on_row: impl FnMut(&Outputs) -> Result<(), CliError>,
    mut on_strobe: impl FnMut(&Outputs) -> Result<(), CliError>,
) -> Result<bool, CliError>
where
    S: Advance<Sample = Outputs>,
    S::Error: std::fmt::Display,
{
    let mut outputs = outputs.peekable();
    let mut strobes = strobes.peekable();
    let mut now = t_now;
    let mut advance = |sys: &mut S, t: f64| -> Result<(), CliError> {
        if t > now {
            sys.advance_to(t).map_err(|e| {
                CliError::Runtime(format!("the simulation failed at t = {t} s: {e}"))
            })?;
            now = t;
        }
        Ok(())
    };
    loop {
        let (t_out, t_strobe) = (outputs.peek().copied(), strobes.peek().copied());
        let output_first = match (t_out, t_strobe) {
            (None, None) => return Ok(true),
            // Times a rounding error apart are one visit, not a step of 1e-17 s.
            (Some(t), Some(s)) => t <= s + 1e-12 * s.abs(),
            (Some(_), None) => true,
            (None, Some(_)) => false,
        };
        if let (true, Some(t)) = (output_first, t_out) {
            advance(sys, t)?;
            let o = sys.sample();
            on_row(&o)?;
            outputs.next();
            if t_strobe.is_some_and(|s| (s - t).abs() <= 1e-12 * s.abs()) {
                on_strobe(&o)?;
                strobes.next();
            }
            // Checked after the row, so that even an early Ctrl-C leaves the first row.
            if cancel.load(Ordering::Relaxed) {
                return Ok(false);
            }
        } else if let Some(s) = t_strobe {
            advance(sys, s)?;
            on_strobe(&sys.sample())?;
            strobes.next();
        }
    }
}

/// What the plot needs, in display units (µm, mm/s).
#[derive(Debug, Default)]
struct Trace {
    time: Vec<f64>,
    dte: Vec<f64>,
    backlash: Vec<f64>,
    dte_rate: Vec<f64>,
    mesh_force: Vec<f64>,
}

impl Trace {
    fn with_capacity(n: usize) -> Trace {
        Trace {
            time: Vec::with_capacity(n),
            dte: Vec::with_capacity(n),
            backlash: Vec::with_capacity(n),
            dte_rate: Vec::with_capacity(n),
            mesh_force: Vec::with_capacity(n),
        }
    }

    fn push(&mut self, o: &Outputs) {
        self.time.push(o.time);
        self.dte.push(o.dte * 1e6);
        self.backlash.push(o.backlash * 1e6);
        self.dte_rate.push(o.dte_rate * 1e3);
        self.mesh_force.push(o.mesh_force);
    }
}

/// A time-series file being written: its temporary file and the writer on it.
struct SeriesFile<'a> {
    path: &'a Path,
    writer: TimeSeriesWriter<&'a std::fs::File>,
}

impl<'a> SeriesFile<'a> {
    fn new(
        path: &'a Path,
        file: &'a AtomicFile,
        format: TimeSeriesFormat,
        template: &Outputs,
    ) -> Result<Self, CliError> {
        let writer = TimeSeriesWriter::new(format, file.file(), template)
            .map_err(|e| write_error(path, e))?;
        Ok(SeriesFile { path, writer })
    }

    fn write(&mut self, o: &Outputs) -> Result<(), CliError> {
        self.writer.write(o).map_err(|e| write_error(self.path, e))
    }

    fn finish(self) -> Result<(), CliError> {
        self.writer.finish().map_err(|e| write_error(self.path, e))
    }
}

fn write_error(path: &Path, e: std::io::Error) -> CliError {
    CliError::Runtime(format!("cannot write {}: {e}", path.display()))
}

pub(crate) fn run(args: &SimulateArgs) -> Result<(), CliError> {
    let run = resolve(args)?;
    let mut sim = Simulator::new(run.params.clone())?;
    // No work limit: `drive` advances from one output or stroboscopic time to the next, and
    // the interval between them (`--dt`, the Poincaré period, `--duration`) is the user's
    // choice; a long interval is a legitimate run, not a call that blocks a host (the limit
    // exists for the FMU and interactive library users). Ctrl-C and the progress bar are per
    // output row, as before.
    sim.set_max_steps_per_call(None);
    sim.set_inputs(run.omega, run.drive_torque, run.load_torque)
        .map_err(|e| usage(e.to_string()))?;
    let t0 = sim.time();

    crate::install_ctrlc(
        "interrupted: writing the rows simulated so far (Ctrl-C again to abort and keep the existing files)",
    );
    // Every output goes to a temporary file beside its target; the targets are replaced
    // together at the end, so a failure anywhere before leaves all of them as they were.
    let out_file = crate::create_output("--out", &args.out)?;
    let strobe_file = match &args.poincare {
        Some(path) => Some(crate::create_output("--poincare", path)?),
        None => None,
    };
    let plot_file = match &args.plot {
        Some(path) => Some(crate::create_output("--plot", path)?),
        None => None,
    };

    let template = sim.outputs();
    let mut out = SeriesFile::new(&args.out, &out_file, run.out_format, &template)?;
    let mut strobe_out = match (&strobe_file, &args.poincare) {
        (Some(file), Some(path)) => {
            Some(SeriesFile::new(path, file, run.poincare_format, &template)?)
        }
        _ => None,
    };

    let bar = progress_bar(run.rows);
    let want_trace = args.plot.is_some();
    let mut trace = if want_trace {
        Trace::with_capacity(run.rows as usize)
    } else {
        Trace::default()
    };
    // Fed by both the row and the strobe callback of `drive`.
    let steady = std::cell::RefCell::new(SteadyState::new(
        t0,
        run.transient,
        run.dt,
        run.params.design.backlash_nominal,
        want_trace,
    ));
    let strobes: Box<dyn Iterator<Item = f64>> = match run.mesh_period {
        Some(t) => Box::new(strobe_times(t0, run.transient, run.duration, t)),
        None => Box::new(std::iter::empty()),
    };
    let started = std::time::Instant::now();
    let mut rows = 0u64;
    let mut last_time = t0;
    let finished = drive(
        &mut sim,
        t0,
        output_times(t0, run.duration, run.dt),
        strobes,
        &CANCEL,
        |o| {
            out.write(o)?;
            rows += 1;
            last_time = o.time;
            if rows.is_multiple_of(512) {
                bar.set_position(rows);
            }
            if want_trace {
                trace.push(o);
            }
            steady.borrow_mut().push(o);
            Ok(())
        },
        |o| {
            steady.borrow_mut().push_strobe(o);
            match strobe_out.as_mut() {
                Some(w) => w.write(o),
                None => Ok(()),
            }
        },
    )?;
    let elapsed = started.elapsed();
    bar.finish_and_clear();
    let columns = out.writer.columns();
    out.finish()?;
    strobe_out.map(SeriesFile::finish).transpose()?;

    let steady = steady.into_inner();
    let summary = steady.summary();
    let info = summary_lines(&run, &summary, want_trace);
    let mut text = format!(
        "wrote {} ({rows} rows × {columns} columns) in {:.2} s\n",
        args.out.display(),
        elapsed.as_secs_f64()
    );
    if let Some(path) = &args.poincare {
        text.push_str(&format!(
            "wrote {} ({} points)\n",
            path.display(),
            summary.poincare_points
        ));
    }
    let mut files = vec![out_file];
    files.extend(strobe_file);
    // An interrupted run may have too few rows for a sheet; its files are still written.
    if let (Some(path), Some(file)) = (&args.plot, plot_file)
        && (finished || trace.time.len() >= 2)
    {
        let started = std::time::Instant::now();
        // The sheet shows the Poincaré points in µm and mm/s.
        let points: Vec<(f64, f64)> = steady
            .poincare()
            .iter()
            .map(|&(d, r)| (d * 1e6, r * 1e3))
            .collect();
        draw_sheet(
            file.temp_path(),
            args.plot_size,
            &run,
            &trace,
            &points,
            &summary,
            &info,
        )?;
        text.push_str(&format!(
            "wrote {} in {:.2} s\n",
            path.display(),
            started.elapsed().as_secs_f64()
        ));
        files.push(file);
    }
    gearpair_analysis::output::commit_all(files).map_err(|(path, e)| write_error(&path, e))?;
    for line in &info {
        text.push_str("  ");
        text.push_str(line);
        text.push('\n');
    }
    print_stdout(&text)?;
    if !finished {
        return Err(CliError::Runtime(format!(
            "interrupted at t = {} s: {rows} of {} rows written",
            format_number(last_time - t0),
            run.rows
        )));
    }
    Ok(())
}

fn progress_bar(total: u64) -> ProgressBar {
    // Only on a terminal and for runs long enough to watch; never in pipes or tests.
    if !std::io::stderr().is_terminal() || total < 20_000 {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    if let Ok(style) =
        ProgressStyle::with_template("{spinner} simulating [{bar:40}] {percent:>3}% ETA {eta}")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

fn summary_lines(run: &Run, s: &SteadySummary, with_spectrum: bool) -> Vec<String> {
    let p = &run.params;
    let mut lines = vec![
        format!(
            "speed {} rpm, backlash {}, stiffness {}, T_p = {} N·m, T_g = {} N·m",
            format_number(rad_s_to_rpm(p.operating_point.pinion_speed)),
            p.design.backlash_model.name(),
            p.design.stiffness_model.name(),
            format_number(run.drive_torque),
            format_number(run.load_torque)
        ),
        match run.mesh_period {
            Some(t) => format!(
                "mesh frequency {} Hz; output step {} s; steady state from t = {} s",
                format_number(1.0 / t),
                format_number(run.dt),
                format_number(run.transient)
            ),
            None => format!(
                "speed 0: no mesh frequency; output step {} s",
                format_number(run.dt)
            ),
        },
    ];
    if let (Some(mean_force), Some((lo, hi))) = (s.mean_mesh_force, s.dte_range) {
        let static_force = run.drive_torque / run.geometry.r_bp;
        lines.push(format!(
            "steady mean mesh force {} N (T_p / r_bp = {} N)",
            format_number(mean_force),
            format_number(static_force)
        ));
        lines.push(format!(
            "steady DTE {} … {} µm (half backlash b0 = {} µm)",
            format_number(lo * 1e6),
            format_number(hi * 1e6),
            format_number(p.design.backlash_nominal * 1e6)
        ));
    }
    if let (Some((losses, losses_all)), Some((back, back_all))) =
        (s.contact_losses, s.back_flank_impacts)
    {
        lines.push(format!(
            "contact losses {losses} in the steady state ({losses_all} in total), back-flank impacts {back} ({back_all})"
        ));
    }
    if s.poincare_points > 0 {
        lines.push(format!(
            "Poincaré: {} points, {} distinct (tol {} µm){}",
            s.poincare_points,
            s.distinct_poincare,
            format_number(s.tolerance * 1e6),
            match s.period {
                Some(k) => format!(", period-{k}"),
                None => format!(", no period ≤ {}", gearpair_analysis::steady::MAX_PERIOD),
            }
        ));
    }
    if with_spectrum && let Some(peak) = &s.spectrum_peak {
        lines.push(format!(
            "DTE spectrum peak {} Hz, amplitude {} µm",
            format_number(peak.frequency),
            format_number(peak.amplitude * 1e6)
        ));
    }
    lines
}

fn draw_sheet(
    path: &Path,
    size: (u32, u32),
    run: &Run,
    trace: &Trace,
    poincare: &[(f64, f64)],
    summary: &SteadySummary,
    info: &[String],
) -> Result<(), CliError> {
    let f_mesh = run.mesh_period.map(|t| 1.0 / t);
    // Show the mesh harmonics and the coupled modes (up to ≈ 8 kHz) but not the empty top
    // of a finely sampled spectrum.
    let f_show = f_mesh.map_or(10e3, |f| (8.0 * f).max(10e3));
    let spec: Vec<(f64, f64)> = summary
        .spectrum
        .as_ref()
        .map(|s| {
            s.frequencies
                .iter()
                .zip(&s.amplitudes)
                .skip(1)
                .filter(|(f, _)| **f <= f_show)
                .map(|(&f, &a)| (f, a * 1e6))
                .collect()
        })
        .unwrap_or_default();
    let p = &run.params;
    let sheet = SimulationSheet {
        title: format!(
            "gearpair simulate: {} rpm, {} backlash, {} stiffness",
            format_number(rad_s_to_rpm(p.operating_point.pinion_speed)),
            p.design.backlash_model.name().replace('_', "-"),
            p.design.stiffness_model.name().replace('_', "-")
        ),
        time: &trace.time,
        dte: &trace.dte,
        backlash: &trace.backlash,
        dte_rate: &trace.dte_rate,
        mesh_force: &trace.mesh_force,
        steady_from: trace.time.first().copied().unwrap_or(0.0) + run.transient,
        poincare,
        spectrum: &spec,
        mesh_frequency: f_mesh,
        info: info.to_vec(),
    };
    plot::simulation_sheet(path, &sheet, size).map_err(|e| CliError::Runtime(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use gearpair_core::Contact;

    /// A real output record (so the tests follow new `Outputs` fields automatically).
    fn template() -> Outputs {
        Simulator::new(Params::default()).unwrap().outputs()
    }

    /// A "simulator" whose state is known in closed form: δ = sin(2π 100 t) µm, and the
    /// contact is back-flank for δ < 0, so the integer code is exercised.
    struct Fake {
        t: f64,
        visits: Vec<f64>,
    }
    impl Advance for Fake {
        type Sample = Outputs;
        type Error = String;
        fn advance_to(&mut self, t: f64) -> Result<(), String> {
            if t < self.t {
                return Err(format!("backwards: {t} < {}", self.t));
            }
            if t > 0.5 {
                return Err("diverged".into());
            }
            self.t = t;
            self.visits.push(t);
            Ok(())
        }
        fn sample(&self) -> Outputs {
            let dte = 1e-6 * (2.0 * std::f64::consts::PI * 100.0 * self.t).sin();
            Outputs {
                time: self.t,
                dte,
                mesh_force: 1000.0,
                contact: if dte < 0.0 {
                    Contact::Back
                } else {
                    Contact::Drive
                },
                contact_losses: 3,
                ..template()
            }
        }
    }

    #[test]
    fn output_and_strobe_times() {
        let t: Vec<f64> = output_times(0.0, 1.0, 0.25).collect();
        assert_eq!(t, [0.0, 0.25, 0.5, 0.75, 1.0]);
        let t: Vec<f64> = output_times(2.0, 1.0, 0.3).collect();
        assert_eq!(t.len(), 5);
        assert!((t[3] - 2.9).abs() < 1e-12 && t[4] == 3.0);
        // 0.1 s of 1/675 s periods from 0.05 s: k = 34..=67.
        let s: Vec<f64> = strobe_times(0.0, 0.05, 0.1, 1.0 / 675.0).collect();
        assert_eq!(s.len(), 67 - 34 + 1);
        assert!(s[0] >= 0.05 && *s.last().unwrap() <= 0.1);
        // A strobe exactly at `from` counts.
        let s: Vec<f64> = strobe_times(0.0, 0.5, 1.0, 0.25).collect();
        assert_eq!(s, [0.5, 0.75, 1.0]);
    }

    #[test]
    fn drive_visits_the_merged_times_once_in_order() {
        let mut fake = Fake {
            t: 0.0,
            visits: vec![],
        };
        let mut rows = vec![];
        let mut strobes = vec![];
        let finished = drive(
            &mut fake,
            0.0,
            output_times(0.0, 0.1, 0.01),
            strobe_times(0.0, 0.05, 0.1, 0.0125),
            &AtomicBool::new(false),
            |o| {
                rows.push(o.time);
                Ok(())
            },
            |o| {
                strobes.push(o.time);
                Ok(())
            },
        )
        .unwrap();
        assert!(finished);
        assert_eq!(rows.len(), 11);
        for (s, e) in strobes.iter().zip([0.05, 0.0625, 0.075, 0.0875, 0.1]) {
            assert!((s - e).abs() < 1e-15, "{strobes:?}");
        }
        assert_eq!(strobes.len(), 5);
        assert!(
            fake.visits.windows(2).all(|w| w[0] < w[1]),
            "{:?}",
            fake.visits
        );
        // 10 output steps after t = 0, plus the strobes that are not output times.
        assert_eq!(fake.visits.len(), 10 + 3);
    }

    #[test]
    fn drive_reports_simulation_failures_as_runtime_errors() {
        let mut fake = Fake {
            t: 0.0,
            visits: vec![],
        };
        let err = drive(
            &mut fake,
            0.0,
            output_times(0.0, 1.0, 0.1),
            std::iter::empty(),
            &AtomicBool::new(false),
            |_| Ok(()),
            |_| Ok(()),
        )
        .unwrap_err();
        match err {
            CliError::Runtime(m) => assert!(m.contains("diverged") && m.contains("t = 0.6")),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn cancel_stops_after_the_current_row() {
        let mut fake = Fake {
            t: 0.0,
            visits: vec![],
        };
        let cancel = AtomicBool::new(false);
        let mut rows = vec![];
        let finished = drive(
            &mut fake,
            0.0,
            output_times(0.0, 0.1, 0.01),
            std::iter::empty(),
            &cancel,
            |o| {
                rows.push(o.time);
                if rows.len() == 3 {
                    cancel.store(true, Ordering::SeqCst);
                }
                Ok(())
            },
            |_| Ok(()),
        )
        .unwrap();
        assert!(!finished);
        assert_eq!(rows.len(), 3, "{rows:?}");
        assert_eq!(*fake.visits.last().unwrap(), rows[2]);
    }

    #[test]
    fn output_count_is_the_number_of_output_times() {
        for (duration, dt) in [
            (1.0, 0.25),
            (1.0, 0.3),
            (0.2, 1e-5),
            (0.1, 2e-5),
            (0.05, 0.05),
        ] {
            assert_eq!(
                output_count(duration, dt),
                output_times(0.0, duration, dt).count() as u64,
                "{duration} / {dt}"
            );
        }
    }

    #[test]
    fn time_series_rows_have_the_contact_codes() {
        let mut fake = Fake {
            t: 0.0,
            visits: vec![],
        };
        let mut w = TimeSeriesWriter::new(
            TimeSeriesFormat::Csv,
            std::io::Cursor::new(Vec::new()),
            &template(),
        )
        .unwrap();
        drive(
            &mut fake,
            0.0,
            output_times(0.0, 0.02, 0.001),
            std::iter::empty(),
            &AtomicBool::new(false),
            |o| w.write(o).map_err(|e| CliError::Runtime(e.to_string())),
            |_| Ok(()),
        )
        .unwrap();
        let TimeSeriesWriter::Csv(w) = w else {
            unreachable!()
        };
        let text = String::from_utf8(w.finish().unwrap().into_inner()).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let json = serde_json::to_value(template()).unwrap();
        let names: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        assert_eq!(header, names);
        assert_eq!(header[0], "time");
        let i_contact = header.iter().position(|h| *h == "contact").unwrap();
        let i_dte = header.iter().position(|h| *h == "dte").unwrap();
        let i_losses = header.iter().position(|h| *h == "contact_losses").unwrap();
        let mut codes = std::collections::BTreeSet::new();
        for line in lines {
            let cells: Vec<&str> = line.split(',').collect();
            assert_eq!(cells.len(), header.len());
            let t: f64 = cells[0].parse().unwrap();
            let dte: f64 = cells[i_dte].parse().unwrap();
            // Floats round-trip exactly.
            fake.t = t;
            assert_eq!(dte, fake.sample().dte);
            let code: i32 = cells[i_contact].parse().unwrap();
            assert_eq!(code, if dte < 0.0 { -1 } else { 1 });
            codes.insert(code);
            assert_eq!(cells[i_losses], "3");
        }
        assert_eq!(codes.into_iter().collect::<Vec<_>>(), [-1, 1]);
    }

    #[test]
    fn size_and_model_parsers() {
        assert_eq!(parse_size("800x600"), Ok((800, 600)));
        assert!(parse_size("800").is_err());
        assert!(parse_size("10x10").is_err());
        assert_eq!(
            parse_backlash("time-varying"),
            Ok(BacklashModel::TimeVarying)
        );
        assert_eq!(
            parse_backlash("consistent"),
            Ok(BacklashModel::TimeVaryingConsistent)
        );
        assert!(parse_backlash("elastic").unwrap_err().contains("elastic"));
        assert_eq!(
            parse_stiffness("potential-energy"),
            Ok(StiffnessModel::PotentialEnergy)
        );
        assert!(parse_stiffness("soft").unwrap_err().contains("soft"));
    }

    fn args(extra: &[&str]) -> SimulateArgs {
        use clap::Parser;
        #[derive(Parser)]
        struct Wrap {
            #[command(flatten)]
            a: SimulateArgs,
        }
        let mut argv = vec!["x", "--out", "/tmp/never-written.csv"];
        argv.extend_from_slice(extra);
        Wrap::try_parse_from(argv).unwrap().a
    }

    #[test]
    fn resolve_applies_overrides_and_defaults() {
        let r = resolve(&args(&["--speed", "1500", "--torque", "20"])).unwrap();
        assert!((1.0 / r.mesh_period.unwrap() - 675.0).abs() < 1e-9);
        // 1/(40 · 675 Hz) = 37 µs > 10 µs: the 1e-5 s cap applies.
        assert_eq!(r.dt, 1e-5);
        let r6000 = resolve(&args(&["--speed", "6000"])).unwrap();
        assert!((r6000.dt - 1.0 / (40.0 * 2700.0)).abs() < 1e-15);
        assert_eq!(r.drive_torque, 20.0);
        assert!(
            (r.load_torque - 20.0 * 41.0 / 27.0).abs() < 1e-9,
            "balanced load"
        );
        assert_eq!(r.transient, 0.1);
        let r = resolve(&args(&[
            "--backlash",
            "time-varying",
            "--stiffness",
            "constant",
        ]))
        .unwrap();
        assert_eq!(r.params.design.backlash_model, BacklashModel::TimeVarying);
        assert_eq!(r.params.design.stiffness_model, StiffnessModel::Constant);
    }

    #[test]
    fn memory_estimate_counts_the_kept_samples() {
        // Without --plot only the Poincaré points are kept: 675 per simulated second.
        let a = args(&["--duration", "400", "--dt", "1e-5"]);
        let e = memory_estimate(&resolve(&a).unwrap(), &a);
        assert!(e.total() < 1e7, "{}", e.total());
        // With it, the sheet's traces and the spectrum of 1e7 rows: over a gigabyte.
        let a = args(&["--duration", "100", "--dt", "1e-5", "--plot", "/tmp/p.png"]);
        let e = memory_estimate(&resolve(&a).unwrap(), &a);
        assert!(e.total() > 1e9, "{}", e.total());
        let traces = e.items.iter().find(|i| i.what.contains("traces")).unwrap();
        assert!(traces.options.contains("--dt"));
    }

    #[test]
    fn resolve_rejects_bad_values_with_the_argument_name() {
        for (argv, needle) in [
            (vec!["--duration", "-1"], "--duration"),
            (vec!["--duration", "0"], "--duration"),
            (vec!["--speed", "-5"], "--speed"),
            (vec!["--speed", "NaN"], "--speed"),
            (vec!["--dt", "0"], "--dt"),
            (vec!["--dt", "1", "--duration", "0.1"], "--dt"),
            (vec!["--transient", "0.3"], "--transient"),
            (vec!["--torque", "inf"], "--torque"),
            (vec!["--torque", "1e9"], "drive_torque"),
            (vec!["--dt", "1e-12", "--duration", "1"], "rows"),
            (vec!["--params", "/no/such/file.toml"], "/no/such/file.toml"),
            (vec!["--plot", "/tmp/x.svg"], ".png"),
            (
                vec!["--poincare", "/tmp/never-written.csv"],
                "--out and --poincare",
            ),
            (vec!["--poincare", "/tmp/p.xlsx"], ".xlsx"),
            // 1e9 s at 1500 rpm: 6.75e11 Poincaré points, 21.6 TB.
            (vec!["--duration", "1e9", "--dt", "1e3"], "--duration"),
        ] {
            match resolve(&args(&argv)) {
                Err(CliError::Usage(m)) => assert!(m.contains(needle), "{argv:?}: {m}"),
                other => panic!("{argv:?}: {other:?}"),
            }
        }
    }
}
