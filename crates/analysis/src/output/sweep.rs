//! The files of a bifurcation sweep: the long-format samples (CSV), the per-speed summary
//! (CSV) and the summary with the settings, timing and jumps (JSON). Writers take any
//! `io::Write`; [`super::atomic::AtomicFile`] makes them replace their targets whole.

use super::number::NumberBuffer;
use crate::TangentMetric;
use crate::bifurcation::{Jump, SpeedResult, SweepConfig, SweepMode};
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

/// How long a sweep took and how much integration it did.
#[derive(Debug, Clone, Serialize)]
pub struct SweepTiming {
    pub wall_seconds: f64,
    /// CPU time of all threads during the sweep (None where it cannot be read).
    pub cpu_seconds: Option<f64>,
    pub threads: usize,
    /// Accepted integration steps of the main trajectories and of the Lyapunov pairs.
    pub steps: u64,
    pub lyapunov_steps: u64,
    /// (steps + lyapunov_steps) per CPU second: the integration rate of one core.
    pub steps_per_cpu_second: Option<f64>,
}

impl SweepTiming {
    pub fn new(results: &[SpeedResult], wall: f64, cpu: Option<f64>, threads: usize) -> Self {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bifurcation::Direction;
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
