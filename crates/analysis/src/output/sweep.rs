//! The files of a bifurcation sweep: the long-format samples (CSV), the per-speed summary
//! (CSV) and the summary with the settings, timing and jumps (JSON). Writers take any
//! `io::Write`; [`super::atomic::AtomicFile`] makes them replace their targets whole.

use super::number::NumberBuffer;
use crate::TangentMetric;
use crate::bifurcation::{Direction, Jump, SpeedResult, SweepConfig, SweepMode};
use gearpair_core::params::Params;
use serde::Serialize;
use std::io::{self, Write};

fn csv_writer<W: Write>(out: W) -> csv::Writer<W> {
    csv::WriterBuilder::new()
        .buffer_capacity(1 << 20)
        .from_writer(out)
}

/// Header of the long format.
pub const LONG_COLUMNS: [&str; 5] = [
    "backlash_model",
    "direction",
    "pinion_speed_rpm",
    "sample",
    "value",
];

/// One row per sample: `backlash_model,direction,pinion_speed_rpm,sample,value`, the speed in
/// rpm, the value in the SI unit of the variable; results in the order given, the maxima
/// of a speed before its Poincaré points.
pub fn write_long_csv<W: Write>(out: W, results: &[SpeedResult]) -> io::Result<()> {
    let mut w = csv_writer(out);
    w.write_record(LONG_COLUMNS)?;
    let mut num = NumberBuffer::new();
    let mut speed = String::new();
    for r in results {
        speed.clear();
        speed.push_str(num.format(r.pinion_speed_rpm));
        for (kind, values) in [("maxima", &r.maxima), ("poincare", &r.poincare)] {
            for &v in values {
                w.write_field(r.backlash_model.name())?;
                w.write_field(r.direction.name())?;
                w.write_field(&speed)?;
                w.write_field(kind)?;
                w.write_field(num.format(v))?;
                w.write_record(None::<&[u8]>)?;
            }
        }
    }
    w.flush()
}

/// One row of the summary (CSV and JSON), in column order.
#[derive(Debug, Clone, Serialize)]
pub struct SummaryRow<'a> {
    pub backlash_model: &'static str,
    pub direction: &'static str,
    pub pinion_speed_rpm: f64,
    pub poincare_points: usize,
    pub distinct_poincare: usize,
    pub period: String,
    pub maxima: usize,
    pub distinct_maxima: usize,
    pub contact_losses_per_period: f64,
    pub back_flank_impacts: u64,
    pub peak_mesh_force: f64,
    pub value_min: f64,
    pub value_max: f64,
    pub samples_per_period: u32,
    pub lyapunov: Option<f64>,
    pub steps: u64,
    pub lyapunov_steps: u64,
    pub contact_mismatches: u64,
    pub lyapunov_error: Option<&'a str>,
    pub error: Option<&'a str>,
}

/// Header of the summary CSV: the fields of [`SummaryRow`] (a test keeps them equal).
pub const SUMMARY_COLUMNS: [&str; 20] = [
    "backlash_model",
    "direction",
    "pinion_speed_rpm",
    "poincare_points",
    "distinct_poincare",
    "period",
    "maxima",
    "distinct_maxima",
    "contact_losses_per_period",
    "back_flank_impacts",
    "peak_mesh_force",
    "value_min",
    "value_max",
    "samples_per_period",
    "lyapunov",
    "steps",
    "lyapunov_steps",
    "contact_mismatches",
    "lyapunov_error",
    "error",
];

/// The summary of each speed: the counts and labels of its result, and the range of all
/// its samples (maxima and Poincaré points; ±inf for a failed speed, which has none).
pub fn summary_rows(results: &[SpeedResult]) -> Vec<SummaryRow<'_>> {
    results
        .iter()
        .map(|r| {
            let all = r.maxima.iter().chain(&r.poincare);
            SummaryRow {
                backlash_model: r.backlash_model.name(),
                direction: r.direction.name(),
                pinion_speed_rpm: r.pinion_speed_rpm,
                poincare_points: r.poincare.len(),
                distinct_poincare: r.distinct_poincare,
                period: r.period_label(),
                maxima: r.maxima.len(),
                distinct_maxima: r.distinct_maxima,
                contact_losses_per_period: r.contact_losses_per_period,
                back_flank_impacts: r.back_flank_impacts,
                peak_mesh_force: r.peak_mesh_force,
                value_min: all.clone().copied().fold(f64::INFINITY, f64::min),
                value_max: all.copied().fold(f64::NEG_INFINITY, f64::max),
                samples_per_period: r.samples_per_period,
                lyapunov: r.lyapunov,
                steps: r.steps,
                lyapunov_steps: r.lyapunov_steps,
                contact_mismatches: r.contact_mismatches,
                lyapunov_error: r.lyapunov_error.as_deref(),
                error: r.error.as_deref(),
            }
        })
        .collect()
}

/// The summary CSV: numbers in the CSV number format, an absent exponent or message as
/// an empty field, messages quoted where they contain a comma or a quote.
pub fn write_summary_csv<W: Write>(out: W, rows: &[SummaryRow]) -> io::Result<()> {
    let mut w = csv_writer(out);
    w.write_record(SUMMARY_COLUMNS)?;
    let mut num = NumberBuffer::new();
    let mut int = itoa::Buffer::new();
    for r in rows {
        w.write_field(r.backlash_model)?;
        w.write_field(r.direction)?;
        w.write_field(num.format(r.pinion_speed_rpm))?;
        w.write_field(int.format(r.poincare_points))?;
        w.write_field(int.format(r.distinct_poincare))?;
        w.write_field(&r.period)?;
        w.write_field(int.format(r.maxima))?;
        w.write_field(int.format(r.distinct_maxima))?;
        w.write_field(num.format(r.contact_losses_per_period))?;
        w.write_field(int.format(r.back_flank_impacts))?;
        w.write_field(num.format(r.peak_mesh_force))?;
        w.write_field(num.format(r.value_min))?;
        w.write_field(num.format(r.value_max))?;
        w.write_field(int.format(r.samples_per_period))?;
        match r.lyapunov {
            Some(l) => w.write_field(num.format(l))?,
            None => w.write_field("")?,
        }
        w.write_field(int.format(r.steps))?;
        w.write_field(int.format(r.lyapunov_steps))?;
        w.write_field(int.format(r.contact_mismatches))?;
        w.write_field(r.lyapunov_error.unwrap_or(""))?;
        w.write_field(r.error.unwrap_or(""))?;
        w.write_record(None::<&[u8]>)?;
    }
    w.flush()
}

/// How long a sweep took and how much integration it did. The step counts are the sums of
/// the results'; the times and the thread count are what the caller measured, or None when
/// they are not known (a summary rebuilt from a sweep's files, see [`read_sweep_files`]).
#[derive(Debug, Clone, Serialize)]
pub struct SweepTiming {
    /// Elapsed time of the sweep (s).
    pub wall_seconds: Option<f64>,
    /// CPU time of all threads during the sweep (s; None where it cannot be read).
    pub cpu_seconds: Option<f64>,
    pub threads: Option<usize>,
    /// Accepted integration steps of the main trajectories and of the Lyapunov pairs.
    pub steps: u64,
    pub lyapunov_steps: u64,
    /// (steps + lyapunov_steps) per CPU second: the integration rate of one core.
    pub steps_per_cpu_second: Option<f64>,
}

impl SweepTiming {
    /// The timing of a sweep that ran here: `wall` seconds on `threads` threads.
    pub fn new(results: &[SpeedResult], wall: f64, cpu: Option<f64>, threads: usize) -> Self {
        SweepTiming::reported(results, Some(wall), cpu, Some(threads))
    }

    /// The timing with the times and thread count as reported by whoever ran the sweep
    /// (None: not known).
    pub fn reported(
        results: &[SpeedResult],
        wall: Option<f64>,
        cpu: Option<f64>,
        threads: Option<usize>,
    ) -> Self {
        let steps = results.iter().map(|r| r.steps).sum();
        let lyapunov_steps = results.iter().map(|r| r.lyapunov_steps).sum();
        let total = (steps + lyapunov_steps) as f64;
        SweepTiming {
            wall_seconds: wall,
            cpu_seconds: cpu,
            threads,
            steps,
            lyapunov_steps,
            steps_per_cpu_second: cpu.filter(|c| *c > 0.0).map(|c| total / c),
        }
    }
}

/// The Lyapunov settings as the JSON states them.
#[derive(Debug, Clone, Serialize)]
pub struct LyapunovJson {
    pub d0: f64,
    pub align_periods: u32,
    pub norm: &'static str,
    pub velocity_scale: f64,
}

/// The summary JSON, fields in this order.
#[derive(Debug, Clone, Serialize)]
pub struct SummaryJson<'a> {
    pub variable: &'static str,
    pub unit: &'static str,
    pub tolerance: f64,
    pub tolerance_rule: &'static str,
    pub mode: &'static str,
    pub transient_periods: u32,
    pub record_periods: u32,
    pub max_sample_step: f64,
    pub lyapunov: Option<LyapunovJson>,
    pub timing: &'a SweepTiming,
    pub interrupted: bool,
    pub params: &'a Params,
    pub speeds: Vec<SummaryRow<'a>>,
    pub jumps: &'a [Jump],
}

impl<'a> SummaryJson<'a> {
    /// The settings of `cfg` with the results, timing and jumps.
    pub fn new(
        cfg: &'a SweepConfig,
        timing: &'a SweepTiming,
        interrupted: bool,
        speeds: Vec<SummaryRow<'a>>,
        jumps: &'a [Jump],
    ) -> Self {
        SummaryJson {
            variable: cfg.variable.name,
            unit: cfg.variable.unit,
            tolerance: cfg.tolerance,
            tolerance_rule: "values closer than `tolerance` to the smallest value of a cluster are one point",
            mode: match cfg.mode {
                SweepMode::Independent => "independent",
                SweepMode::Continuation => "continuation",
            },
            transient_periods: cfg.transient_periods,
            record_periods: cfg.record_periods,
            max_sample_step: cfg.max_sample_step,
            lyapunov: cfg.lyapunov.map(|l| LyapunovJson {
                d0: l.d0,
                align_periods: l.align_periods,
                norm: "Euclidean in (x_p, y_p, x_g, y_g, r_bp θ_p − r_bg θ_g) [m] and their rates divided by velocity_scale; rigid-body rotation removed",
                velocity_scale: cfg
                    .models
                    .first()
                    .and_then(|m| {
                        let mut p = cfg.params.clone();
                        p.design.backlash_model = *m;
                        gearpair_core::model::Model::new(&p).ok()
                    })
                    .map_or(f64::NAN, |m| TangentMetric::new(&m).w_ref),
            }),
            timing,
            interrupted,
            params: &cfg.params,
            speeds,
            jumps,
        }
    }
}

/// Pretty-printed JSON and a final newline, streamed (a large sweep's summary is not
/// held in memory as text).
pub fn write_summary_json<W: Write>(out: W, json: &SummaryJson) -> io::Result<()> {
    let mut out = io::BufWriter::with_capacity(1 << 16, out);
    serde_json::to_writer_pretty(&mut out, json).map_err(io::Error::other)?;
    out.write_all(b"\n")?;
    out.flush()
}

// ---------------------------------------------------------------------------------------------
// Reading a sweep's files back.

/// One of the two CSV files of a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SweepFile {
    /// The long-format samples ([`write_long_csv`]).
    Long,
    /// The per-speed summary ([`write_summary_csv`]).
    Summary,
}

impl std::fmt::Display for SweepFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SweepFile::Long => "the long CSV",
            SweepFile::Summary => "the summary CSV",
        })
    }
}

/// Why a sweep's files cannot be turned back into its results.
#[derive(Debug, Clone, PartialEq)]
pub enum ReadError {
    /// A file is not what [`write_long_csv`] or [`write_summary_csv`] write, or the two
    /// files are not of one sweep; `line` (1-based) is where the problem shows.
    File {
        file: SweepFile,
        line: Option<u64>,
        reason: String,
    },
    /// The files are a sweep's, but not of a sweep with these settings: `setting` names
    /// the [`SweepConfig`] field (`models`, `mode`, `speeds_rpm`, `record_periods`,
    /// `max_sample_step`, `lyapunov`, `tolerance`).
    Settings {
        setting: &'static str,
        reason: String,
    },
}

impl std::fmt::Display for ReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReadError::File {
                file,
                line: Some(line),
                reason,
            } => write!(f, "{file}, line {line}: {reason}"),
            ReadError::File {
                file,
                line: None,
                reason,
            } => write!(f, "{file}: {reason}"),
            ReadError::Settings { setting, reason } => {
                write!(
                    f,
                    "sweep setting `{setting}` does not match the files: {reason}"
                )
            }
        }
    }
}

impl std::error::Error for ReadError {}

fn file_err(file: SweepFile, line: Option<u64>, reason: impl Into<String>) -> ReadError {
    ReadError::File {
        file,
        line,
        reason: reason.into(),
    }
}

/// A csv error as a [`ReadError`] of `file`.
fn csv_err(file: SweepFile, e: csv::Error) -> ReadError {
    let line = e.position().map(csv::Position::line);
    let reason = match e.kind() {
        csv::ErrorKind::Io(io) => format!("cannot read it: {io}"),
        csv::ErrorKind::Utf8 { .. } => "not UTF-8 text, so not a file gearpair wrote".to_string(),
        _ => e.to_string(),
    };
    file_err(file, line, reason)
}

/// A record as its line reads (fields joined by commas), for messages.
fn record_text(rec: &csv::ByteRecord) -> String {
    rec.iter()
        .map(String::from_utf8_lossy)
        .collect::<Vec<_>>()
        .join(",")
}

/// At most `max` characters of `s`, control characters escaped, for messages that quote
/// a file.
fn excerpt(s: &str, max: usize) -> String {
    let mut out = String::new();
    for (n, c) in s.chars().enumerate() {
        if n == max {
            out.push('…');
            break;
        }
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

fn model_named(s: &str) -> Option<gearpair_core::BacklashModel> {
    gearpair_core::BacklashModel::ALL
        .iter()
        .copied()
        .find(|m| m.name() == s)
}

fn direction_named(s: &str) -> Option<Direction> {
    [Direction::Independent, Direction::Up, Direction::Down]
        .into_iter()
        .find(|d| d.name() == s)
}

/// A summary row with what the long CSV must hold for it.
struct SummaryRecord {
    line: u64,
    result: SpeedResult,
    maxima: usize,
    poincare: usize,
    value_min: f64,
    value_max: f64,
}

/// "fixed, independent, 3700 rpm": a speed run as the messages name it.
fn run_name(r: &SpeedResult) -> String {
    format!(
        "{}, {}, {} rpm",
        r.backlash_model.name(),
        r.direction.name(),
        super::number::format_number(r.pinion_speed_rpm)
    )
}

fn parse_summary_record(rec: &csv::StringRecord, line: u64) -> Result<SummaryRecord, ReadError> {
    let err = |reason: String| file_err(SweepFile::Summary, Some(line), reason);
    if rec.len() != SUMMARY_COLUMNS.len() {
        return Err(err(format!(
            "{} fields, where the header has {} columns",
            rec.len(),
            SUMMARY_COLUMNS.len()
        )));
    }
    let field = |i: usize| &rec[i];
    let bad = |i: usize, what: &str| {
        err(format!(
            "column `{}`: `{}` is not {what}",
            SUMMARY_COLUMNS[i],
            excerpt(field(i), 40)
        ))
    };
    let number = |i: usize| field(i).parse::<f64>().map_err(|_| bad(i, "a number"));
    let count = |i: usize| {
        field(i)
            .parse::<u64>()
            .map_err(|_| bad(i, "a count (0, 1, 2, …)"))
    };
    let size = |i: usize| {
        count(i)
            .and_then(|n| usize::try_from(n).map_err(|_| bad(i, "a count this machine can hold")))
    };
    let text = |i: usize| (!field(i).is_empty()).then(|| field(i).to_string());
    let backlash_model = model_named(field(0)).ok_or_else(|| {
        bad(
            0,
            "a backlash model (fixed, time_varying or time_varying_consistent)",
        )
    })?;
    let direction =
        direction_named(field(1)).ok_or_else(|| bad(1, "a direction (independent, up or down)"))?;
    let error = text(19);
    let period = match field(5) {
        "failed" | "non-periodic" => None,
        label => Some(
            label
                .strip_prefix("period-")
                .and_then(|n| n.parse::<usize>().ok())
                .filter(|n| *n >= 1 && label == format!("period-{n}"))
                .ok_or_else(|| bad(5, "a period label (period-n, non-periodic or failed)"))?,
        ),
    };
    if (field(5) == "failed") != error.is_some() {
        return Err(err(if error.is_some() {
            format!(
                "the run failed (column `error`) but its period is `{}`, not `failed`",
                field(5)
            )
        } else {
            "the period is `failed` but the column `error` says nothing".to_string()
        }));
    }
    let lyapunov = match field(14) {
        "" => None,
        _ => Some(number(14)?),
    };
    let samples_per_period = u32::try_from(count(13)?).map_err(|_| bad(13, "a sample count"))?;
    Ok(SummaryRecord {
        line,
        maxima: size(6)?,
        poincare: size(3)?,
        value_min: number(11)?,
        value_max: number(12)?,
        result: SpeedResult {
            backlash_model,
            direction,
            pinion_speed_rpm: number(2)?,
            poincare: Vec::new(),
            maxima: Vec::new(),
            distinct_poincare: size(4)?,
            period,
            distinct_maxima: size(7)?,
            contact_losses_per_period: number(8)?,
            back_flank_impacts: count(9)?,
            peak_mesh_force: number(10)?,
            samples_per_period,
            lyapunov,
            steps: count(15)?,
            lyapunov_steps: count(16)?,
            contact_mismatches: count(17)?,
            lyapunov_error: text(18),
            error,
        },
    })
}

fn parse_summary(text: &[u8]) -> Result<Vec<SummaryRecord>, ReadError> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text);
    let mut records = reader.records();
    let header = match records.next() {
        None => {
            return Err(file_err(
                SweepFile::Summary,
                None,
                "the file is empty, not a bifurcation summary",
            ));
        }
        Some(h) => h.map_err(|e| csv_err(SweepFile::Summary, e))?,
    };
    if !header.iter().eq(SUMMARY_COLUMNS) {
        return Err(file_err(
            SweepFile::Summary,
            Some(1),
            format!(
                "not a bifurcation summary: its header is `{}`, not `{}`",
                excerpt(&header.iter().collect::<Vec<_>>().join(","), 120),
                SUMMARY_COLUMNS.join(",")
            ),
        ));
    }
    let mut out = Vec::new();
    for rec in records {
        let rec = rec.map_err(|e| csv_err(SweepFile::Summary, e))?;
        let line = rec.position().map_or(0, csv::Position::line);
        out.push(parse_summary_record(&rec, line)?);
    }
    Ok(out)
}

/// Reads the samples of each summary row from the long CSV, in the order
/// [`write_long_csv`] writes them: per row its maxima, then its Poincaré points.
fn read_samples<R: io::Read>(long: R, rows: &mut [SummaryRecord]) -> Result<(), ReadError> {
    let err = |line: Option<u64>, reason: String| file_err(SweepFile::Long, line, reason);
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .buffer_capacity(1 << 20)
        .from_reader(long);
    let mut rec = csv::ByteRecord::new();
    let more = |reader: &mut csv::Reader<R>, rec: &mut csv::ByteRecord| {
        reader
            .read_byte_record(rec)
            .map_err(|e| csv_err(SweepFile::Long, e))
    };
    if !more(&mut reader, &mut rec)? {
        return Err(err(None, "the file is empty, not a bifurcation CSV".into()));
    }
    if !rec.iter().eq(LONG_COLUMNS.iter().map(|c| c.as_bytes())) {
        return Err(err(
            Some(1),
            format!(
                "not a bifurcation CSV: its header is `{}`, not `{}`",
                excerpt(&record_text(&rec), 120),
                LONG_COLUMNS.join(",")
            ),
        ));
    }
    let mut last_line = 1;
    for row in rows.iter_mut() {
        let r = &mut row.result;
        let model = r.backlash_model.name().as_bytes();
        let direction = r.direction.name().as_bytes();
        for (kind, count) in [("maxima", row.maxima), ("poincare", row.poincare)] {
            let mut values = Vec::new();
            for k in 0..count {
                if !more(&mut reader, &mut rec)? {
                    return Err(err(
                        None,
                        format!(
                            "ends after line {last_line}, but the summary (line {}) counts {count} {kind} samples of {} and the file has {k} of them",
                            row.line,
                            run_name(r)
                        ),
                    ));
                }
                let line = rec.position().map_or(0, csv::Position::line);
                last_line = line;
                let same_speed = || {
                    std::str::from_utf8(&rec[2])
                        .ok()
                        .and_then(|s| s.parse::<f64>().ok())
                        .is_some_and(|s| s.to_bits() == r.pinion_speed_rpm.to_bits())
                };
                if rec.len() != 5
                    || &rec[0] != model
                    || &rec[1] != direction
                    || &rec[3] != kind.as_bytes()
                    || !same_speed()
                {
                    return Err(err(
                        Some(line),
                        format!(
                            "`{}` is not the {kind} sample of {} that the summary (line {}) counts next: the two files are not of one sweep",
                            excerpt(&record_text(&rec), 80),
                            run_name(r),
                            row.line
                        ),
                    ));
                }
                let value = std::str::from_utf8(&rec[4])
                    .ok()
                    .and_then(|s| s.parse::<f64>().ok())
                    .ok_or_else(|| {
                        err(
                            Some(line),
                            format!(
                                "the value `{}` is not a number",
                                excerpt(&String::from_utf8_lossy(&rec[4]), 40)
                            ),
                        )
                    })?;
                values.push(value);
            }
            match kind {
                "maxima" => r.maxima = values,
                _ => r.poincare = values,
            }
        }
    }
    if more(&mut reader, &mut rec)? {
        let line = rec.position().map_or(0, csv::Position::line);
        return Err(err(
            Some(line),
            format!(
                "`{}` is a sample that the summary does not count (its rows end {}): the two files are not of one sweep",
                excerpt(&record_text(&rec), 80),
                rows.last()
                    .map_or("before its first row".to_string(), |r| format!(
                        "with {} at line {}",
                        run_name(&r.result),
                        r.line
                    ))
            ),
        ));
    }
    Ok(())
}

/// The results of a sweep from the files it wrote: the summary CSV ([`write_summary_csv`])
/// and the long CSV ([`write_long_csv`]). Every number is read back bit for bit (the CSV
/// number format round-trips), so [`summary_rows`], [`crate::bifurcation::detect_jumps`]
/// and a figure drawn from the results are those of the sweep that wrote the files.
///
/// Checked: each file's header and fields; that the long CSV holds, row by row of the
/// summary, that row's maxima and Poincaré points with its model, direction and speed, and
/// nothing else; that each row's `value_min`, `value_max` are its samples' range; and that
/// writing the summary again gives the file read, byte for byte. Whether the files belong
/// to a given [`SweepConfig`] is [`check_sweep_files`]'s part.
pub fn read_sweep_files<L: io::Read, S: io::Read>(
    long: L,
    mut summary: S,
) -> Result<Vec<SpeedResult>, ReadError> {
    let mut text = Vec::new();
    summary
        .read_to_end(&mut text)
        .map_err(|e| file_err(SweepFile::Summary, None, format!("cannot read it: {e}")))?;
    let mut rows = parse_summary(&text)?;
    read_samples(long, &mut rows)?;
    let results: Vec<SpeedResult> = rows.iter().map(|r| r.result.clone()).collect();
    for (row, written) in rows.iter().zip(summary_rows(&results)) {
        for (name, read, range) in [
            ("value_min", row.value_min, written.value_min),
            ("value_max", row.value_max, written.value_max),
        ] {
            if read.to_bits() != range.to_bits() {
                return Err(file_err(
                    SweepFile::Summary,
                    Some(row.line),
                    format!(
                        "{name} = {} of {}, but its {} samples in the long CSV give {}: the two files are not of one sweep",
                        super::number::format_number(read),
                        run_name(&row.result),
                        row.maxima + row.poincare,
                        super::number::format_number(range)
                    ),
                ));
            }
        }
    }
    // Every field was read; writing them again must give the file (no other spelling of a
    // number, no column that is not read back).
    let mut again = Vec::with_capacity(text.len());
    write_summary_csv(&mut again, &summary_rows(&results))
        .map_err(|e| file_err(SweepFile::Summary, None, e.to_string()))?;
    if again != text {
        let read = String::from_utf8_lossy(&text);
        let written = String::from_utf8_lossy(&again);
        let (n, (a, b)) = read
            .split('\n')
            .zip(written.split('\n'))
            .enumerate()
            .find(|(_, (a, b))| a != b)
            .unwrap_or((
                read.split('\n').count().min(written.split('\n').count()),
                ("", ""),
            ));
        return Err(file_err(
            SweepFile::Summary,
            Some(n as u64 + 1),
            format!(
                "`{}` is not as gearpair writes these values (`{}`): the file was changed after the sweep",
                excerpt(a, 120),
                excerpt(b, 120)
            ),
        ));
    }
    Ok(results)
}

fn settings_err(setting: &'static str, reason: String) -> ReadError {
    ReadError::Settings { setting, reason }
}

/// Checks that `results` read back from files ([`read_sweep_files`]) are those of a
/// complete sweep with `cfg`: its models, directions and speeds in the order
/// [`crate::bifurcation::sweep`] returns them, and at each speed that ran, the
/// recorded mesh periods, the samples per period of the maxima search, whether the
/// Lyapunov exponent was computed, and the distinct points and period under
/// `cfg.tolerance`. What the files do not record (the parameters, the variable, the
/// transient, the Lyapunov d0 and alignment) cannot be checked and is taken from `cfg`.
pub fn check_sweep_files(cfg: &SweepConfig, results: &[SpeedResult]) -> Result<(), ReadError> {
    let directions: &[Direction] = match cfg.mode {
        SweepMode::Independent => &[Direction::Independent],
        SweepMode::Continuation => &[Direction::Up, Direction::Down],
    };
    let expected: Vec<(gearpair_core::BacklashModel, Direction, f64)> = cfg
        .models
        .iter()
        .flat_map(|&m| {
            directions.iter().flat_map(move |&d| {
                let speeds: Box<dyn Iterator<Item = &f64>> = match d {
                    Direction::Down => Box::new(cfg.speeds_rpm.iter().rev()),
                    _ => Box::new(cfg.speeds_rpm.iter()),
                };
                speeds.map(move |&s| (m, d, s))
            })
        })
        .collect();
    let name = |(m, d, s): (gearpair_core::BacklashModel, Direction, f64)| {
        format!(
            "{}, {}, {} rpm",
            m.name(),
            d.name(),
            super::number::format_number(s)
        )
    };
    for (i, (r, &e)) in results.iter().zip(&expected).enumerate() {
        let got = (r.backlash_model, r.direction, r.pinion_speed_rpm);
        if (got.0, got.1, got.2.to_bits()) != (e.0, e.1, e.2.to_bits()) {
            let setting = if got.0 != e.0 {
                "models"
            } else if got.1 != e.1 {
                "mode"
            } else {
                "speeds_rpm"
            };
            return Err(settings_err(
                setting,
                format!(
                    "summary row {} is {}, where a sweep with these settings has {}",
                    i + 1,
                    name(got),
                    name(e)
                ),
            ));
        }
    }
    if results.len() != expected.len() {
        return Err(settings_err(
            "speeds_rpm",
            if results.len() < expected.len() {
                format!(
                    "the files hold {} speed runs, a sweep with these settings has {} (the next would be {}); an interrupted run's files hold only the speeds that finished",
                    results.len(),
                    expected.len(),
                    name(expected[results.len()])
                )
            } else {
                format!(
                    "the files hold {} speed runs, more than the {} of a sweep with these settings",
                    results.len(),
                    expected.len()
                )
            },
        ));
    }
    let tol = cfg.tolerance;
    for r in results.iter().filter(|r| r.error.is_none()) {
        if r.poincare.len() != cfg.record_periods as usize {
            return Err(settings_err(
                "record_periods",
                format!(
                    "{} has {} Poincaré points (one per recorded mesh period), this setting records {}",
                    run_name(r),
                    r.poincare.len(),
                    cfg.record_periods
                ),
            ));
        }
        let m = cfg.samples_per_period(r.pinion_speed_rpm);
        if r.samples_per_period != m {
            return Err(settings_err(
                "max_sample_step",
                format!(
                    "{} was searched for maxima with {} samples per mesh period, this setting gives {m}",
                    run_name(r),
                    r.samples_per_period
                ),
            ));
        }
        let has_lyapunov = r.lyapunov.is_some() || r.lyapunov_error.is_some();
        if cfg.lyapunov.is_some() != has_lyapunov
            || (cfg.lyapunov.is_none() && r.lyapunov_steps > 0)
        {
            return Err(settings_err(
                "lyapunov",
                if has_lyapunov || r.lyapunov_steps > 0 {
                    format!(
                        "{} has a Lyapunov exponent (or the reason it has none), so the run computed them",
                        run_name(r)
                    )
                } else {
                    format!(
                        "{} has no Lyapunov exponent and no reason why, so the run computed none",
                        run_name(r)
                    )
                },
            ));
        }
        let counted = (
            crate::distinct_points(&r.poincare, tol),
            crate::sequence_period(&r.poincare, tol, cfg.max_period),
            crate::distinct_points(&r.maxima, tol),
        );
        if counted != (r.distinct_poincare, r.period, r.distinct_maxima) {
            let again = SpeedResult {
                distinct_poincare: counted.0,
                period: counted.1,
                distinct_maxima: counted.2,
                ..r.clone()
            };
            return Err(settings_err(
                "tolerance",
                format!(
                    "with the tolerance {} the samples of {} give {} distinct Poincaré points, {} and {} distinct maxima, where the summary has {}, {} and {}",
                    super::number::format_number(tol),
                    run_name(r),
                    counted.0,
                    again.period_label(),
                    counted.2,
                    r.distinct_poincare,
                    r.period_label(),
                    r.distinct_maxima
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variable;
    use gearpair_core::BacklashModel;

    fn result(speed: f64, maxima: Vec<f64>, error: Option<&str>) -> SpeedResult {
        SpeedResult {
            backlash_model: BacklashModel::TimeVarying,
            direction: Direction::Up,
            pinion_speed_rpm: speed,
            poincare: vec![1.0e-4, 1.5e-12],
            maxima,
            distinct_poincare: 2,
            period: Some(2),
            distinct_maxima: 1,
            contact_losses_per_period: 0.5,
            back_flank_impacts: 0,
            peak_mesh_force: 531.8,
            samples_per_period: 32,
            lyapunov: None,
            steps: 1000,
            lyapunov_steps: 0,
            contact_mismatches: 0,
            lyapunov_error: None,
            error: error.map(String::from),
        }
    }

    /// Both files of `results`, as the CLI writes them.
    fn files(results: &[SpeedResult]) -> (Vec<u8>, Vec<u8>) {
        let (mut long, mut summary) = (Vec::new(), Vec::new());
        write_long_csv(&mut long, results).unwrap();
        write_summary_csv(&mut summary, &summary_rows(results)).unwrap();
        (long, summary)
    }

    /// Results equal bit for bit (Debug prints every f64 in its shortest round-trip form,
    /// the sign of zero included).
    fn assert_same(a: &[SpeedResult], b: &[SpeedResult]) {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert_eq!(format!("{x:?}"), format!("{y:?}"));
        }
    }

    #[test]
    fn written_files_read_back_to_the_same_results() {
        let failed = SpeedResult {
            poincare: vec![],
            maxima: vec![],
            distinct_poincare: 0,
            period: None,
            distinct_maxima: 0,
            contact_losses_per_period: f64::NAN,
            peak_mesh_force: f64::NAN,
            samples_per_period: 0,
            steps: 0,
            ..result(
                4000.0,
                vec![],
                Some("diverged at t = 1, \"badly\"\nand on a second line"),
            )
        };
        let odd = SpeedResult {
            backlash_model: BacklashModel::TimeVaryingConsistent,
            direction: Direction::Down,
            poincare: vec![-0.0, 1e30, 5e-324, -2.5e20],
            maxima: vec![1.0300786997423634e-4, 0.1 + 0.2],
            period: None,
            lyapunov: Some(-221.86 - 1e-13),
            lyapunov_steps: 12,
            lyapunov_error: None,
            ..result(3931.55, vec![], None)
        };
        let lost = SpeedResult {
            lyapunov_error: Some("Lyapunov pair: step size underflow, at t = 0.5".into()),
            contact_mismatches: 3,
            back_flank_impacts: 7,
            ..result(1e-3, vec![2e-4], None)
        };
        let results = [result(100.0, vec![1e-4, 2e-4], None), failed, odd, lost];
        let (long, summary) = files(&results);
        let back = read_sweep_files(&long[..], &summary[..]).unwrap();
        assert_same(&results, &back);
        // The files written again are the files read.
        assert_eq!(files(&back), (long, summary));
    }

    fn small_sweep() -> SweepConfig {
        let mut cfg = SweepConfig::new(Params::default(), *variable("dte").unwrap());
        cfg.models = vec![BacklashModel::Fixed];
        cfg.speeds_rpm = crate::bifurcation::linspace(3900.0, 4300.0, 3);
        cfg.transient_periods = 40;
        cfg.record_periods = 12;
        cfg.max_sample_step = 2e-5;
        cfg.lyapunov = Some(crate::LyapunovConfig::default());
        cfg
    }

    #[test]
    fn a_sweep_read_back_gives_its_summary_and_jumps_and_matches_its_settings() {
        use crate::bifurcation::{detect_jumps, sweep};
        let cfg = small_sweep();
        let results = sweep(&cfg, &|| {}, &std::sync::atomic::AtomicBool::new(false)).unwrap();
        let (long, summary) = files(&results);
        let back = read_sweep_files(&long[..], &summary[..]).unwrap();
        assert_same(&results, &back);
        assert_eq!(detect_jumps(&results, 0.1), detect_jumps(&back, 0.1));
        check_sweep_files(&cfg, &back).unwrap();

        // Settings the files contradict, each named.
        type Change = Box<dyn Fn(&mut SweepConfig)>;
        let cases: Vec<(Change, &str, &str)> = vec![
            (
                Box::new(|c| c.record_periods = 20),
                "record_periods",
                "12 Poincaré points",
            ),
            (
                Box::new(|c| c.max_sample_step = 1e-5),
                "max_sample_step",
                "samples per mesh period",
            ),
            (
                Box::new(|c| c.lyapunov = None),
                "lyapunov",
                "has a Lyapunov exponent",
            ),
            (
                Box::new(|c| c.tolerance = 0.0),
                "tolerance",
                "distinct Poincaré points",
            ),
            (
                Box::new(|c| c.models = vec![BacklashModel::TimeVarying]),
                "models",
                "summary row 1 is fixed",
            ),
            (
                Box::new(|c| c.mode = SweepMode::Continuation),
                "mode",
                "fixed, up, 3900 rpm",
            ),
            (
                Box::new(|c| c.speeds_rpm = crate::bifurcation::linspace(3900.0, 4300.0, 4)),
                "speeds_rpm",
                "summary row 2",
            ),
            (
                Box::new(|c| c.models.push(BacklashModel::TimeVarying)),
                "speeds_rpm",
                "the next would be time_varying, independent, 3900 rpm",
            ),
            (
                Box::new(|c| c.speeds_rpm.pop().map(drop).unwrap()),
                "speeds_rpm",
                "more than the 2",
            ),
        ];
        for (change, setting, needle) in cases {
            let mut c = cfg.clone();
            change(&mut c);
            let e = check_sweep_files(&c, &back).unwrap_err();
            let text = e.to_string();
            assert!(
                matches!(&e, ReadError::Settings { setting: s, .. } if s == &setting),
                "{setting}: {text}"
            );
            assert!(text.contains(needle), "{setting}: {text}");
        }
        let mut none = small_sweep();
        none.lyapunov = None;
        let plain: Vec<SpeedResult> = results
            .iter()
            .map(|r| SpeedResult {
                lyapunov: None,
                lyapunov_steps: 0,
                ..r.clone()
            })
            .collect();
        check_sweep_files(&none, &plain).unwrap();
        let e = check_sweep_files(&cfg, &plain).unwrap_err().to_string();
        assert!(e.contains("no Lyapunov exponent"), "{e}");
    }

    #[test]
    fn files_that_are_not_a_sweeps_or_disagree_are_refused_naming_the_line() {
        let results = [
            result(3700.0, vec![1e-4, 2e-4], None),
            result(3800.0, vec![3e-4], None),
        ];
        let (long, summary) = files(&results);
        let (long, summary) = (
            String::from_utf8(long).unwrap(),
            String::from_utf8(summary).unwrap(),
        );
        let read = |l: &str, s: &str| read_sweep_files(l.as_bytes(), s.as_bytes()).unwrap_err();
        let cases: Vec<(String, String, SweepFile, Option<u64>, &str)> = vec![
            (
                long.clone(),
                String::new(),
                SweepFile::Summary,
                None,
                "empty",
            ),
            (
                String::new(),
                summary.clone(),
                SweepFile::Long,
                None,
                "empty",
            ),
            (
                long.clone(),
                "time,dte\n0,1\n".into(),
                SweepFile::Summary,
                Some(1),
                "not a bifurcation summary: its header is `time,dte`",
            ),
            (
                "time,dte\n0,1\n".into(),
                summary.clone(),
                SweepFile::Long,
                Some(1),
                "not a bifurcation CSV",
            ),
            (
                long.clone(),
                summary.replace(",531.8,", ",5x1,"),
                SweepFile::Summary,
                Some(2),
                "column `peak_mesh_force`: `5x1` is not a number",
            ),
            (
                long.clone(),
                summary.replace("period-2", "period-0"),
                SweepFile::Summary,
                Some(2),
                "column `period`",
            ),
            (
                long.clone(),
                summary.replace(",1000,0,0,,\n", ",1000,0,0,\n"),
                SweepFile::Summary,
                Some(2),
                "19 fields",
            ),
            (
                long.replace("time_varying,up,3800,maxima,0.0003\n", ""),
                summary.clone(),
                SweepFile::Long,
                Some(6),
                "not the maxima sample of time_varying, up, 3800 rpm",
            ),
            (
                long.replace(",3800,poincare,1.5e-12\n", ",3800,poincare,1.5e-12\nx\n"),
                summary.clone(),
                SweepFile::Long,
                Some(9),
                "a sample that the summary does not count",
            ),
            (
                long.replace("time_varying,up,3800,poincare,1.5e-12\n", ""),
                summary.clone(),
                SweepFile::Long,
                None,
                "counts 2 poincare samples of time_varying, up, 3800 rpm and the file has 1",
            ),
            (
                long.replace("3700,maxima,0.0002", "3700,maxima,nope"),
                summary.clone(),
                SweepFile::Long,
                Some(3),
                "`nope` is not a number",
            ),
            (
                long.replace("3700,maxima,0.0002", "3700,maxima,0.00021"),
                summary.clone(),
                SweepFile::Summary,
                Some(2),
                "value_max = 0.0002 of time_varying, up, 3700 rpm, but its 4 samples",
            ),
            (
                long.clone(),
                summary.replace(",531.8,", ",531.80,"),
                SweepFile::Summary,
                Some(2),
                "is not as gearpair writes these values",
            ),
            (
                long.clone(),
                summary.replacen(",,\n", ",,boom\n", 1),
                SweepFile::Summary,
                Some(2),
                "its period is `period-2`, not `failed`",
            ),
        ];
        for (l, s, file, line, needle) in cases {
            let e = read(&l, &s);
            let text = e.to_string();
            match &e {
                ReadError::File {
                    file: f, line: n, ..
                } => {
                    assert_eq!((*f, *n), (file, line), "{text}");
                }
                other => panic!("{other}"),
            }
            assert!(text.contains(needle), "{needle}: {text}");
        }
    }

    #[test]
    fn summary_columns_are_the_row_fields_in_order() {
        let r = result(100.0, vec![], None);
        let rows = summary_rows(std::slice::from_ref(&r));
        let v = serde_json::to_value(&rows[0]).unwrap();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(keys, SUMMARY_COLUMNS);
    }

    #[test]
    fn long_csv_rows_in_plain_numbers() {
        let results = [result(3700.0, vec![1.0300786997423634e-4], None)];
        let mut out = Vec::new();
        write_long_csv(&mut out, &results).unwrap();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "backlash_model,direction,pinion_speed_rpm,sample,value\n\
             time_varying,up,3700,maxima,0.00010300786997423634\n\
             time_varying,up,3700,poincare,0.0001\n\
             time_varying,up,3700,poincare,1.5e-12\n"
        );
    }

    #[test]
    fn summary_csv_quotes_messages_and_leaves_absent_values_empty() {
        let ok = result(3931.55, vec![2e-4, 1e-4], None);
        let failed = SpeedResult {
            poincare: vec![],
            ..result(4000.0, vec![], Some("diverged at t = 1, \"badly\""))
        };
        let results = [ok, failed];
        let rows = summary_rows(&results);
        assert_eq!((rows[0].value_min, rows[0].value_max), (1.5e-12, 2e-4));
        let mut out = Vec::new();
        write_summary_csv(&mut out, &rows).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], SUMMARY_COLUMNS.join(","));
        assert_eq!(
            lines[1],
            "time_varying,up,3931.55,2,2,period-2,2,1,0.5,0,531.8,1.5e-12,0.0002,32,,1000,0,0,,"
        );
        assert!(
            lines[2].ends_with(",\"diverged at t = 1, \"\"badly\"\"\""),
            "{}",
            lines[2]
        );
        assert!(lines[2].contains(",failed,"), "{}", lines[2]);
        // The range of a speed without samples is empty: +inf .. -inf.
        assert!(lines[2].contains(",inf,-inf,"), "{}", lines[2]);
    }

    #[test]
    fn summary_json_keeps_the_documented_field_order() {
        let cfg = SweepConfig::new(Params::default(), *variable("dte").unwrap());
        let results = [result(100.0, vec![1e-4], None)];
        let timing = SweepTiming::new(&results, 1.5, Some(3.0), 2);
        assert_eq!(timing.steps_per_cpu_second, Some(1000.0 / 3.0));
        let json = SummaryJson::new(&cfg, &timing, false, summary_rows(&results), &[]);
        let mut out = Vec::new();
        write_summary_json(&mut out, &json).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert!(text.ends_with("}\n"));
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(
            keys,
            [
                "variable",
                "unit",
                "tolerance",
                "tolerance_rule",
                "mode",
                "transient_periods",
                "record_periods",
                "max_sample_step",
                "lyapunov",
                "timing",
                "interrupted",
                "params",
                "speeds",
                "jumps"
            ]
        );
        assert_eq!(v["speeds"][0]["pinion_speed_rpm"], 100.0);
        assert_eq!(v["params"]["teeth_pinion"], 27);
    }
}
