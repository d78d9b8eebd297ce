//! The enumeration table of an FMI 3.0 FMU's docs page, written from [`Fmi3Info`] so that
//! the page cannot disagree with the model description.

use super::Fmi3Info;

/// Marker lines around the generated table (in `docs/fmu3.md`).
pub const TABLE_BEGIN: &str = "<!-- BEGIN GENERATED ENUMERATION TABLE -->";
pub const TABLE_END: &str = "<!-- END GENERATED ENUMERATION TABLE -->";

/// The Markdown table of the enumerations: variable, type, items with values.
pub fn markdown_table(info: &Fmi3Info) -> String {
    let mut m = String::from("| variable | vr | type | items (value name: description) |\n");
    m.push_str("| --- | --- | --- | --- |\n");
    for e in &info.enumerations {
        let name = info.base.by_vr(e.vr).map_or("", |v| v.name);
        let items: Vec<String> = e
            .items
            .iter()
            .map(|i| {
                format!(
                    "{} `{}`: {}",
                    i.value,
                    i.name,
                    i.description.replace('|', "\\|")
                )
            })
            .collect();
        m.push_str(&format!(
            "| `{name}` | {} | `{}` | {} |\n",
            e.vr,
            e.type_name,
            items.join("; ")
        ));
    }
    m
}

/// `text` with the region between the markers replaced by the current table; `None` when
/// the markers are missing.
pub fn with_current_table(info: &Fmi3Info, text: &str) -> Option<String> {
    let b = text.find(TABLE_BEGIN)? + TABLE_BEGIN.len();
    let e = text[b..].find(TABLE_END)? + b;
    Some(format!(
        "{}\n{}{}",
        &text[..b],
        markdown_table(info),
        &text[e..]
    ))
}
