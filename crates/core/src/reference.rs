//! The reference of every parameter and output as Markdown, generated from the parameter
//! and output tables: the text of `docs/parameters.md` (a test keeps the file current) and of
//! `gearpair params --markdown`.

use crate::outputs::OUTPUTS;
use crate::params::{Kind, PARAMETERS, Role};

/// A cell: `|` escaped, so that a description cannot break the table.
fn cell(s: &str) -> String {
    s.replace('|', "\\|")
}

/// The reference page.
pub fn markdown() -> String {
    let mut s = String::from(
        "# Parameters and outputs\n\n\
         Generated from the parameter and output tables of `gearpair-core` \
         (`crates/core/src/params/mod.rs`, `crates/core/src/outputs.rs`); regenerate with \
         `cargo run --release -- params --markdown > docs/parameters.md`.\n\n\
         Every value is stored in SI units. Each name is the same in the library (the field \
         of its group in `Params`), in parameter files, in `gearpair --set`, as an FMU \
         variable and as a CSV column. A parameter file may write a value in the SI unit or, \
         as text, in a display unit (`pinion_speed = \"1500 rpm\"`, `module = \"2.5 mm\"`), \
         flat or in sections named by role (`[design]`, `[operating_point]`, `[solver]`, \
         `[initial]`). Former names are still read, with a note.\n",
    );
    for role in Role::ALL {
        s.push_str(&format!(
            "\n## {} (`[{}]`)\n\n| name | default | unit | allowed | description |\n|---|---|---|---|---|\n",
            role.title(),
            role.section()
        ));
        for p in PARAMETERS.iter().filter(|p| p.role == role) {
            let unit = match (p.unit, p.display_unit) {
                (Some(u), Some(d)) => format!(
                    "{} (shown in {})",
                    u.symbol,
                    u.display_unit(d).map_or(d, |d| d.symbol)
                ),
                (Some(u), None) => u.symbol.to_string(),
                (None, _) => "–".to_string(),
            };
            let mut description = p.description.to_string();
            if let Kind::Choice(items) = p.kind {
                let values: Vec<String> = items
                    .iter()
                    .map(|i| format!("`{}` ({}): {}", i.name, i.code, i.description))
                    .collect();
                description.push_str(": ");
                description.push_str(&values.join("; "));
            }
            if !p.aliases.is_empty() {
                let former: Vec<String> = p
                    .aliases
                    .iter()
                    .map(|a| match a.unit {
                        Some(u) => format!("`{}` (in {u})", a.name),
                        None => format!("`{}`", a.name),
                    })
                    .collect();
                description.push_str(&format!(". Former name: {}", former.join(", ")));
            }
            if p.tunable {
                description.push_str(
                    ". **Tunable**: may change during a run (`Simulator::retune`, FMU \
                     variability `tunable`)",
                );
            }
            s.push_str(&format!(
                "| `{}` | {} | {} | {} | {} |\n",
                p.name,
                cell(&p.display_text(p.default_value())),
                cell(&unit),
                cell(&p.allowed()),
                cell(&description)
            ));
        }
    }
    s.push_str(
        "\n## Outputs\n\n`Simulator::outputs()`, the columns of `gearpair simulate`, the \
         response variables of `gearpair bifurcation --variable`, and (all but `time`) the \
         FMU's outputs.\n\n| name | unit | description |\n|---|---|---|\n",
    );
    for o in OUTPUTS {
        let unit = match (o.unit, o.display_unit) {
            (Some(u), Some(_)) => format!("{} (shown in {})", u.symbol, o.display().0),
            (Some(u), None) => u.symbol.to_string(),
            (None, _) => "–".to_string(),
        };
        s.push_str(&format!(
            "| `{}` | {} | {} |\n",
            o.name,
            cell(&unit),
            cell(o.description)
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    #[test]
    fn docs_parameters_md_is_current() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/parameters.md");
        let text = std::fs::read_to_string(path).unwrap_or_default();
        assert!(
            text == super::markdown(),
            "docs/parameters.md is out of date: run `cargo run --release -- params --markdown > docs/parameters.md`"
        );
    }
}
