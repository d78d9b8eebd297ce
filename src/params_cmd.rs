//! `gearpair params [--params FILE] [--json]`.

use crate::{CliError, format_number, inputs, print_stdout};
use clap::Args;
use gearpair_core::Params;
use gearpair_core::model::{Quantity, derived_quantities};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct ParamsArgs {
    /// Parameter file (TOML, or JSON by the .json extension); missing fields take defaults.
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Print JSON: {"inputs": [...], "derived": [...]}, each entry with name, value, unit
    /// and description.
    #[arg(long)]
    pub json: bool,
}

/// One input parameter as listed.
#[derive(Debug, Serialize)]
pub struct Input {
    pub name: String,
    pub value: serde_json::Value,
    pub unit: String,
    pub description: String,
}

#[derive(Debug, Serialize)]
struct Listing {
    inputs: Vec<Input>,
    derived: Vec<Quantity>,
}

/// Loads the parameter file, or the defaults.
pub fn load_params(path: Option<&std::path::Path>) -> Result<Params, CliError> {
    let p = match path {
        Some(path) => Params::from_file(path)?,
        None => Params::default(),
    };
    p.validate()?;
    Ok(p)
}

/// The fields of `p` in declaration order (serde_json's `preserve_order`), each with its
/// unit and description.
fn inputs_of(p: &Params) -> Result<Vec<Input>, CliError> {
    let value = serde_json::to_value(p)
        .map_err(|e| CliError::Runtime(format!("cannot list parameters: {e}")))?;
    let serde_json::Value::Object(fields) = value else {
        return Err(CliError::Runtime(
            "cannot list parameters: they do not serialise as a struct".into(),
        ));
    };
    Ok(fields
        .into_iter()
        .map(|(name, value)| {
            let (unit, description) = inputs::describe(&name).unwrap_or(("?", "(undocumented)"));
            Input {
                name,
                value,
                unit: unit.to_string(),
                description: description.to_string(),
            }
        })
        .collect())
}

/// A value as the text listing shows it: floats with six significant digits, integers,
/// booleans and model names as they are, `none` for an absent value (a balanced load).
fn value_text(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Number(n) if n.is_f64() => format_number(n.as_f64().unwrap_or(f64::NAN)),
        serde_json::Value::Number(n) => n.to_string(),
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Null => "none".into(),
        other => other.to_string(),
    }
}

pub fn run(args: &ParamsArgs) -> Result<(), CliError> {
    let p = load_params(args.params.as_deref())?;
    let inputs = inputs_of(&p)?;
    let derived = derived_quantities(&p)?;
    let text = if args.json {
        let listing = Listing { inputs, derived };
        let mut s = serde_json::to_string_pretty(&listing)
            .map_err(|e| CliError::Runtime(format!("cannot encode JSON: {e}")))?;
        s.push('\n');
        s
    } else {
        render_text(&p, &inputs, &derived, args.params.as_deref())
    };
    print_stdout(&text)
}

fn render_text(
    _p: &Params,
    inputs: &[Input],
    derived: &[Quantity],
    source: Option<&std::path::Path>,
) -> String {
    let width = inputs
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
    s.push_str(&format!("Inputs ({origin})\n"));
    for i in inputs {
        s.push_str(&format!(
            "  {:<width$}  {:>14}  {:<6}  {}\n",
            i.name,
            value_text(&i.value),
            i.unit,
            i.description
        ));
    }
    s.push_str("\nDerived quantities\n");
    for q in derived {
        s.push_str(&format!(
            "  {:<width$}  {:>14}  {:<6}  {}\n",
            q.name,
            format_number(q.value),
            q.unit,
            q.description
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_listing_has_every_input_and_quantity_with_units() {
        let p = Params::default();
        let inputs = inputs_of(&p).unwrap();
        let derived = derived_quantities(&p).unwrap();
        let text = render_text(&p, &inputs, &derived, None);
        for i in &inputs {
            let line = text
                .lines()
                .find(|l| l.split_whitespace().next() == Some(i.name.as_str()))
                .unwrap_or_else(|| panic!("no line for {}", i.name));
            assert!(line.contains(&i.unit), "{line}");
        }
        for q in &derived {
            assert!(text.contains(&q.name));
        }
        assert!(text.contains("teeth_pinion") && text.contains(" 27 "));
        // Declaration order, not alphabetical.
        assert_eq!(inputs[0].name, "teeth_pinion");
        assert_eq!(inputs[1].name, "teeth_gear");
        let shown = |name: &str| {
            let i = inputs.iter().find(|i| i.name == name).unwrap();
            value_text(&i.value)
        };
        assert_eq!(shown("load_torque"), "none");
        assert_eq!(shown("module"), "0.0025");
        assert_eq!(shown("bearings_locked"), "false");
        assert_eq!(shown("backlash_model"), "fixed");
    }
}
