//! The FMU's `documentation/index.html` and the interface table of `docs/fmu.md`, both
//! written from the variable table so that they cannot disagree with the binary.

use super::variables::{Start, VARIABLES, Variable};
use super::xml::{self, escape};

fn start_text(v: &Variable) -> String {
    match v.start() {
        None => String::new(),
        Some(Start::Real(x)) => xml::real_text(x),
        Some(Start::Integer(i)) => i.to_string(),
        Some(Start::Boolean(b)) => b.to_string(),
    }
}

fn unit_text(v: &Variable) -> String {
    match (v.unit, v.display_unit) {
        (Some(u), Some(d)) => format!("{u} (display {d})"),
        (Some(u), None) => u.to_string(),
        _ => String::new(),
    }
}

const SUMMARY: &[&str] = &[
    "SpurGearPair simulates a spur gear pair (pinion and gear) with six degrees of freedom: \
     the bending displacements x, y of both bodies on their bearings and their rotations. \
     The teeth mesh through a time-varying mesh stiffness k_m(t) (potential-energy curve by \
     default), mesh damping, a static transmission error e(t) and a backlash nonlinearity: \
     the mesh force is zero while the dynamic transmission error |delta| is within the half \
     backlash b_t, so teeth can separate and impact on the drive or the back flank.",
    "The backlash is fixed (backlash_model = 0) or time-varying (1, 2): b_t = b0 + L0 \
     (inv alpha(t) - inv alpha0), where the operating pressure angle alpha(t) follows from the \
     centre distance a(t) changed by the bearing displacements.",
    "Inputs: speed_in is the nominal pinion speed. It is kinematic: the rotations theta_p, \
     theta_g are vibratory rotations about the nominal rotation that speed_in sets, and the \
     mesh phase integrates speed_in, so a speed that changes during a run keeps the phase \
     continuous; a change of speed applies no inertial torque. torque_in and torque_load act \
     on the pinion and the gear; when torque_load differs from the balanced value \
     torque_in r_bg / r_bp the difference accelerates the rigid-body (torsional) mode at \
     (T_p/r_bp - T_g/r_bg) / (I_p/r_bp^2 + I_g/r_bg^2) along the line of action: theta_p and \
     theta_g drift together and omega_p, omega_g, speed_pinion and speed_out change. There is \
     no speed controller inside the FMU.",
    "Co-Simulation: every fmi2DoStep integrates exactly to t + h with an adaptive integrator \
     that locates contact switches, so results do not depend on the communication step. \
     Parameters are fixed (set them before fmi2ExitInitializationMode). The FMU state can be \
     saved, restored and serialised. All values are SI; display units (rpm, mm, um, deg) are \
     declared in the model description.",
];

/// The FMU's `documentation/index.html`.
pub fn index_html() -> String {
    let mut h = String::with_capacity(48 * 1024);
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    h.push_str("<title>SpurGearPair FMU</title>\n<style>\n");
    h.push_str(
        "body{font-family:sans-serif;max-width:72em;margin:2em auto;padding:0 1em;line-height:1.4}\n\
         table{border-collapse:collapse;width:100%}th,td{border:1px solid #bbb;padding:.25em .5em;text-align:left;vertical-align:top}\n\
         th{background:#eee}code{font-family:monospace}\n",
    );
    h.push_str("</style>\n</head>\n<body>\n<h1>SpurGearPair</h1>\n");
    h.push_str(&format!(
        "<p>FMI 2.0 Co-Simulation FMU, version {}, GUID <code>{}</code>.</p>\n",
        env!("CARGO_PKG_VERSION"),
        escape(&xml::guid())
    ));
    h.push_str("<h2>Model</h2>\n");
    for p in SUMMARY {
        h.push_str(&format!("<p>{}</p>\n", escape(p)));
    }
    h.push_str(&format!(
        "<p>Default experiment: start {} s, stop {} s, step {} s.</p>\n",
        xml::DEFAULT_START_TIME,
        xml::DEFAULT_STOP_TIME,
        xml::DEFAULT_STEP_SIZE
    ));
    h.push_str("<h2>Variables</h2>\n<table>\n<tr><th>Name</th><th>Value reference</th><th>Causality</th><th>Type</th><th>Unit</th><th>Start</th><th>Description</th></tr>\n");
    for v in VARIABLES {
        h.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            escape(v.name),
            v.vr,
            v.causality().xml_name(),
            v.var_type().xml_name(),
            escape(&unit_text(v)),
            escape(&start_text(v)),
            escape(v.description)
        ));
    }
    h.push_str("</table>\n");
    h.push_str("<h2>Log categories</h2>\n<ul>\n");
    for (name, d) in xml::LOG_CATEGORIES {
        h.push_str(&format!("<li><code>{name}</code>: {}</li>\n", escape(d)));
    }
    h.push_str("</ul>\n</body>\n</html>\n");
    h
}

/// Marker lines around the generated table in `docs/fmu.md`.
pub const TABLE_BEGIN: &str = "<!-- BEGIN GENERATED VARIABLE TABLE -->";
pub const TABLE_END: &str = "<!-- END GENERATED VARIABLE TABLE -->";

/// The Markdown interface table (between [`TABLE_BEGIN`] and [`TABLE_END`] in docs/fmu.md).
pub fn markdown_table() -> String {
    let mut m = String::new();
    m.push_str("| name | vr | causality | type | unit | start | description |\n");
    m.push_str("| --- | --- | --- | --- | --- | --- | --- |\n");
    for v in VARIABLES {
        m.push_str(&format!(
            "| `{}` | {} | {} | {} | {} | {} | {} |\n",
            v.name,
            v.vr,
            v.causality().xml_name(),
            v.var_type().xml_name(),
            unit_text(v),
            start_text(v),
            v.description.replace('|', "\\|")
        ));
    }
    m
}

/// `text` with the region between the markers replaced by the current table; `None` when
/// the markers are missing.
pub fn with_current_table(text: &str) -> Option<String> {
    let b = text.find(TABLE_BEGIN)? + TABLE_BEGIN.len();
    let e = text[b..].find(TABLE_END)? + b;
    Some(format!(
        "{}\n{}{}",
        &text[..b],
        markdown_table(),
        &text[e..]
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn html_lists_every_variable_with_unit_and_causality() {
        let h = index_html();
        for v in VARIABLES {
            assert!(
                h.contains(&format!("<code>{}</code>", v.name)),
                "{}",
                v.name
            );
        }
        assert!(h.contains("rad/s (display rpm)"));
        assert!(h.contains("<td>parameter</td>") && h.contains("<td>output</td>"));
    }

    #[test]
    fn table_replacement_is_idempotent() {
        let doc = format!("intro\n{TABLE_BEGIN}\nold\n{TABLE_END}\nrest\n");
        let once = with_current_table(&doc).unwrap();
        assert!(!once.contains("old") && once.contains("`speed_in`"));
        assert_eq!(with_current_table(&once).unwrap(), once);
        assert!(with_current_table("no markers").is_none());
    }
}
