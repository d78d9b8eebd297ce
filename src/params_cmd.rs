//! `gearpair params [--params FILE] [--json]`.

use crate::fields::{Value, fields};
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

fn inputs_of(p: &Params) -> Result<Vec<(Input, Value)>, CliError> {
    let f = fields(p).map_err(|e| CliError::Runtime(format!("cannot list parameters: {e}")))?;
    Ok(f.into_iter()
        .map(|(name, value)| {
            let (unit, description) = inputs::describe(name).unwrap_or(("?", "(undocumented)"));
            (
                Input {
                    name: name.to_string(),
                    value: value.to_json(),
                    unit: unit.to_string(),
                    description: description.to_string(),
                },
                value,
            )
        })
        .collect())
}

pub fn run(args: &ParamsArgs) -> Result<(), CliError> {
    let p = load_params(args.params.as_deref())?;
    let inputs = inputs_of(&p)?;
    let derived = derived_quantities(&p)?;
    let text = if args.json {
        let listing = Listing {
            inputs: inputs.into_iter().map(|(i, _)| i).collect(),
            derived,
        };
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
    inputs: &[(Input, Value)],
    derived: &[Quantity],
    source: Option<&std::path::Path>,
) -> String {
    let width = inputs
        .iter()
        .map(|(i, _)| i.name.len())
        .chain(derived.iter().map(|q| q.name.len()))
        .max()
        .unwrap_or(10);
    let mut s = String::new();
    let origin = match source {
        Some(path) => format!("from {} (defaults for missing fields)", path.display()),
        None => "defaults".to_string(),
    };
    s.push_str(&format!("Inputs ({origin})\n"));
    for (i, v) in inputs {
        s.push_str(&format!(
            "  {:<width$}  {:>14}  {:<6}  {}\n",
            i.name,
            v.to_string(),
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
        for (i, _) in &inputs {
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
    }
}
