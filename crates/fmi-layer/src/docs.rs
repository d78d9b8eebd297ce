//! An FMU's `documentation/index.html` and the interface table of its page in `docs/`,
//! both written from the model's variable table so that they cannot disagree with the
//! binary.

use crate::description::{ModelInfo, Start, VarInfo};
use crate::logging::LOG_CATEGORIES;
use crate::xml::{self, escape};

fn start_text(v: &VarInfo) -> String {
    match v.start {
        None => String::new(),
        Some(Start::Real(x)) => xml::real_text(x),
        Some(Start::Integer(i)) => i.to_string(),
        Some(Start::Boolean(b)) => b.to_string(),
    }
}

fn unit_text(v: &VarInfo) -> String {
    match (v.unit, v.display_unit) {
        (Some(u), Some(d)) => format!("{u} (display {d})"),
        (Some(u), None) => u.to_string(),
        _ => String::new(),
    }
}

/// The FMU's `documentation/index.html`.
pub fn index_html(info: &ModelInfo) -> String {
    let id = escape(info.identifier);
    let mut h = String::with_capacity(48 * 1024);
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    h.push_str(&format!("<title>{id} FMU</title>\n<style>\n"));
    h.push_str(
        "body{font-family:sans-serif;max-width:72em;margin:2em auto;padding:0 1em;line-height:1.4}\n\
         table{border-collapse:collapse;width:100%}th,td{border:1px solid #bbb;padding:.25em .5em;text-align:left;vertical-align:top}\n\
         th{background:#eee}code{font-family:monospace}\n",
    );
    h.push_str(&format!("</style>\n</head>\n<body>\n<h1>{id}</h1>\n"));
    h.push_str(&format!(
        "<p>FMI 2.0 Co-Simulation FMU, version {}, GUID <code>{}</code>.</p>\n",
        escape(info.version),
        escape(info.guid())
    ));
    h.push_str("<h2>Model</h2>\n");
    for p in info.summary {
        h.push_str(&format!("<p>{}</p>\n", escape(p)));
    }
    h.push_str(&format!(
        "<p>Default experiment: start {} s, stop {} s, step {} s.</p>\n",
        info.default_experiment.0, info.default_experiment.1, info.default_experiment.2
    ));
    h.push_str("<h2>Variables</h2>\n<table>\n<tr><th>Name</th><th>Value reference</th><th>Causality</th><th>Type</th><th>Unit</th><th>Start</th><th>Description</th></tr>\n");
    for v in &info.variables {
        h.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            escape(v.name),
            v.vr,
            v.causality.xml_name(),
            v.var_type.xml_name(),
            escape(&unit_text(v)),
            escape(&start_text(v)),
            escape(v.description)
        ));
    }
    h.push_str("</table>\n");
    h.push_str("<h2>Log categories</h2>\n<ul>\n");
    for (name, d) in LOG_CATEGORIES {
        h.push_str(&format!("<li><code>{name}</code>: {}</li>\n", escape(d)));
    }
    h.push_str("</ul>\n</body>\n</html>\n");
    h
}

/// Marker lines around the generated table in `docs/fmu.md`.
pub const TABLE_BEGIN: &str = "<!-- BEGIN GENERATED VARIABLE TABLE -->";
pub const TABLE_END: &str = "<!-- END GENERATED VARIABLE TABLE -->";

/// The Markdown interface table (between [`TABLE_BEGIN`] and [`TABLE_END`] in docs/fmu.md).
pub fn markdown_table(info: &ModelInfo) -> String {
    let mut m = String::new();
    m.push_str("| name | vr | causality | type | unit | start | description |\n");
    m.push_str("| --- | --- | --- | --- | --- | --- | --- |\n");
    for v in &info.variables {
        m.push_str(&format!(
            "| `{}` | {} | {} | {} | {} | {} | {} |\n",
            v.name,
            v.vr,
            v.causality.xml_name(),
            v.var_type.xml_name(),
            unit_text(v),
            start_text(v),
            v.description.replace('|', "\\|")
        ));
    }
    m
}

/// `text` with the region between the markers replaced by the current table; `None` when
/// the markers are missing.
pub fn with_current_table(info: &ModelInfo, text: &str) -> Option<String> {
    let b = text.find(TABLE_BEGIN)? + TABLE_BEGIN.len();
    let e = text[b..].find(TABLE_END)? + b;
    Some(format!(
        "{}\n{}{}",
        &text[..b],
        markdown_table(info),
        &text[e..]
    ))
}

/// Rewrites a model's checked-in generated files under `root`: its `modelDescription.xml`
/// at `model_description` and the interface table (between [`TABLE_BEGIN`] and
/// [`TABLE_END`]) of its docs page at `docs_page`, if that page exists. Returns the paths
/// that changed.
pub fn write_generated_files(
    info: &ModelInfo,
    root: &std::path::Path,
    model_description: &str,
    docs_page: &str,
) -> std::io::Result<Vec<std::path::PathBuf>> {
    let mut changed = vec![];
    let md = root.join(model_description);
    let xml_text = xml::model_description(info);
    if std::fs::read_to_string(&md).ok().as_deref() != Some(xml_text.as_str()) {
        if let Some(dir) = md.parent() {
            std::fs::create_dir_all(dir)?;
        }
        std::fs::write(&md, xml_text)?;
        changed.push(md);
    }
    let doc = root.join(docs_page);
    if let Ok(text) = std::fs::read_to_string(&doc) {
        let new = with_current_table(info, &text).ok_or_else(|| {
            std::io::Error::other(format!(
                "{} lacks the markers {TABLE_BEGIN} / {TABLE_END}",
                doc.display()
            ))
        })?;
        if new != text {
            std::fs::write(&doc, new)?;
            changed.push(doc);
        }
    }
    Ok(changed)
}
