//! `gearpair params [--params FILE] [--set NAME=VALUE …] [--json | --markdown]`: every
//! parameter by role with its value, unit and description, and every derived quantity —
//! all from the core's parameter table.

use crate::{CliError, format_number, print_stdout};
use clap::Args;
use gearpair_core::Params;
use gearpair_core::derived::{Quantity, derived_quantities};
use gearpair_core::params::{PARAMETERS, Role, Value, parse_assignment};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub(crate) struct ParamsArgs {
    /// Parameter file (TOML, or JSON by the .json extension); missing fields take defaults.
    #[arg(long, value_name = "FILE")]
    pub(crate) params: Option<PathBuf>,
    /// Sets a parameter, after the file (repeatable), as `simulate --set` does.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub(crate) set: Vec<String>,
    /// Print JSON: {"parameters": [...], "derived": [...]}; each parameter with name, role,
    /// value (SI), unit, display value and unit, allowed values and description.
    #[arg(long, conflicts_with = "markdown")]
    pub(crate) json: bool,
    /// Print the reference tables of every parameter and output in Markdown (the text of
    /// `docs/parameters.md`).
    #[arg(long)]
    pub(crate) markdown: bool,
}

/// One parameter as listed.
#[derive(Debug, Serialize)]
pub(crate) struct Listed {
    pub(crate) name: &'static str,
    pub(crate) role: &'static str,
    /// SI value; a switch by name, an absent load torque as `null`.
    pub(crate) value: serde_json::Value,
    pub(crate) unit: &'static str,
    /// The value in the display unit, as text with its unit (`"2.5 mm"`).
    pub(crate) display: String,
    pub(crate) allowed: String,
    pub(crate) description: &'static str,
}

#[derive(Debug, Serialize)]
struct Listing {
    parameters: Vec<Listed>,
    derived: Vec<Quantity>,
}

/// Loads the parameter file (or the defaults) and applies the `--set NAME=VALUE`
/// assignments in order; notes on former names go to standard error.
pub(crate) fn load_params(
    path: Option<&std::path::Path>,
    sets: &[String],
) -> Result<Params, CliError> {
    let mut p = match path {
        Some(path) => {
            let (p, notes) = Params::from_file_with_notes(path)?;
            for note in notes {
                eprintln!("gearpair: note: {}: {note}", path.display());
            }
            p
        }
        None => Params::default(),
    };
    for assignment in sets {
        let (name, value) =
            parse_assignment(assignment).map_err(|e| CliError::Usage(format!("--set: {e}")))?;
        if let Some(note) = p
            .set_from_text(&name, &value)
            .map_err(|e| CliError::Usage(format!("--set {assignment}: {e}")))?
        {
            eprintln!("gearpair: note: --set: {note}");
        }
    }
    p.validate()?;
    Ok(p)
}

fn listed(params: &Params) -> Vec<Listed> {
    PARAMETERS
        .iter()
        .map(|p| {
            let v = (p.get)(params);
            let value = match v {
                Value::Real(x) => serde_json::json!(x),
                Value::Integer(i) => match p.choice_name(i) {
                    Some(name) => serde_json::json!(name),
                    None => serde_json::json!(i),
                },
                Value::Boolean(b) => serde_json::json!(b),
                Value::Absent => serde_json::Value::Null,
            };
            Listed {
                name: p.name,
                role: p.role.section(),
                value,
                unit: p.unit_symbol(),
                display: p.display_text(v),
                allowed: p.allowed(),
                description: p.description,
            }
        })
        .collect()
}

pub(crate) fn run(args: &ParamsArgs) -> Result<(), CliError> {
    if args.markdown {
        return print_stdout(&gearpair_core::reference::markdown());
    }
    let p = load_params(args.params.as_deref(), &args.set)?;
    let parameters = listed(&p);
    let derived = derived_quantities(&p)?;
    let text = if args.json {
        let listing = Listing {
            parameters,
            derived,
        };
        let mut s = serde_json::to_string_pretty(&listing)
            .map_err(|e| CliError::Runtime(format!("cannot encode JSON: {e}")))?;
        s.push('\n');
        s
    } else {
        render_text(&parameters, &derived, args.params.as_deref())
    };
    print_stdout(&text)
}

fn render_text(
    parameters: &[Listed],
    derived: &[Quantity],
    source: Option<&std::path::Path>,
) -> String {
    let width = parameters
        .iter()
        .map(|i| i.name.len())
        .chain(derived.iter().map(|q| q.name.len()))
        .max()
        .unwrap_or(10);
    let mut s = String::new();
    let origin = match source {
        Some(path) => format!("from {} (defaults for missing fields)", path.display()),
        None => "defaults".to_string(),
    };
    s.push_str(&format!("Parameters ({origin})\n"));
    for role in Role::ALL {
        s.push_str(&format!("\n  {} [{}]\n", role.title(), role.section()));
        for i in parameters.iter().filter(|i| i.role == role.section()) {
            s.push_str(&format!(
                "  {:<width$}  {:>16}  {}\n",
                i.name, i.display, i.description
            ));
        }
    }
    s.push_str("\nDerived quantities\n");
    for q in derived {
        s.push_str(&format!(
            "  {:<width$}  {:>16}  {}\n",
            q.name,
            format!("{} {}", format_number(q.value), q.unit),
            q.description
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_listing_has_every_parameter_by_role_with_display_units() {
        let p = Params::default();
        let parameters = listed(&p);
        let derived = derived_quantities(&p).unwrap();
        let text = render_text(&parameters, &derived, None);
        for i in &parameters {
            let line = text
                .lines()
                .find(|l| l.split_whitespace().next() == Some(i.name))
                .unwrap_or_else(|| panic!("no line for {}", i.name));
            assert!(line.contains(&i.display), "{line}");
        }
        for q in &derived {
            assert!(text.contains(&q.name));
        }
        // Table order, roles as headings.
        assert_eq!(parameters[0].name, "teeth_pinion");
        let design = text.find("Design [design]").unwrap();
        let operating = text.find("Operating point [operating_point]").unwrap();
        assert!(design < operating && operating < text.find("  pinion_speed").unwrap());
        let shown = |name: &str| {
            parameters
                .iter()
                .find(|i| i.name == name)
                .unwrap()
                .display
                .clone()
        };
        assert_eq!(shown("load_torque"), "balanced");
        assert_eq!(shown("module"), "2.5 mm");
        assert_eq!(shown("pinion_speed"), "1500 rpm");
        assert_eq!(shown("pressure_angle_nominal"), "20 deg");
        assert_eq!(shown("bearings_locked"), "false");
        assert_eq!(shown("backlash_model"), "fixed");
    }
}
