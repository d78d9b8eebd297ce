//! Parameter files (TOML, or JSON by the `.json` extension) and `name=value` assignments,
//! read through the parameter table.
//!
//! A file is a flat table of parameters (`module = 2.5e-3`) or the same grouped in sections
//! named by role (`[design]`, `[operating_point]`, `[solver]`, `[initial]`). Values are SI
//! numbers, or text with a unit — the SI unit or a display unit of the parameter
//! (`pinion_speed = "1500 rpm"`, `module = "2.5 mm"`); switches by name
//! (`backlash_model = "time_varying"`); an absent load torque is `"balanced"` (or JSON
//! `null`). A former name is read and noted; an unknown name is refused with the closest real
//! one.

use super::{Kind, ParamError, Parameter, Params, Role, Value, parameter_or_alias, suggest_field};
use std::path::Path;

/// Deprecation notes for the former names a file used, one line each.
pub type FileNotes = Vec<String>;

impl Params {
    /// [`Params::from_file`], with a note for every former name the file used.
    pub fn from_file_with_notes(path: &Path) -> Result<(Params, FileNotes), ParamError> {
        let file_err = |message: String| ParamError::File {
            path: path.display().to_string(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| file_err(e.to_string()))?;
        let is_json = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"));
        let tree: serde_json::Value = if is_json {
            serde_json::from_str(&text).map_err(|e| file_err(e.to_string()))?
        } else {
            toml::from_str(&text).map_err(|e| file_err(e.to_string()))?
        };
        let serde_json::Value::Object(map) = tree else {
            return Err(file_err("expected a table of parameters".into()));
        };
        let mut params = Params::default();
        let mut notes = FileNotes::new();
        let mut seen = Vec::new();
        apply_table(&mut params, &map, None, &mut seen, &mut notes).map_err(file_err)?;
        params.validate()?;
        Ok((params, notes))
    }

    /// Sets the parameter `name` (or a former name of one) from text as a file would write
    /// it: a number, a number with a unit (`1500 rpm`), a switch's name, `true`/`false`, or
    /// `balanced` for the load torque. Returns a deprecation note for a former name. Limits
    /// are checked by [`Params::validate`].
    pub fn set_from_text(&mut self, name: &str, text: &str) -> Result<Option<String>, String> {
        let (p, alias) = lookup(name)?;
        let value = parse_text(p, alias.and_then(|a| a.unit), text.trim())?;
        (p.set)(self, value).map_err(|e| format!("`{name}` = {text}: {e}"))?;
        Ok(alias.map(|_| deprecation(name, p)))
    }
}

/// Splits `name=value` (the CLI's `--set`).
pub fn parse_assignment(s: &str) -> Result<(String, String), String> {
    match s.split_once('=') {
        Some((name, value)) if !name.trim().is_empty() && !value.trim().is_empty() => {
            Ok((name.trim().to_string(), value.trim().to_string()))
        }
        _ => Err(format!("expected NAME=VALUE, got `{s}`")),
    }
}

fn lookup(name: &str) -> Result<(&'static Parameter, Option<&'static super::Alias>), String> {
    parameter_or_alias(name).ok_or_else(|| match suggest_field(name) {
        Some(best) => format!("unknown parameter `{name}` (did you mean `{best}`?)"),
        None => format!("unknown parameter `{name}`; `gearpair params` lists them all"),
    })
}

fn deprecation(old: &str, p: &Parameter) -> String {
    let unit = match (p.unit, p.display_unit) {
        (Some(u), Some(d)) => format!(
            " (in {}, or with a unit: \"… {}\")",
            u.symbol,
            u.display_unit(d).map_or(d, |d| d.symbol)
        ),
        (Some(u), None) => format!(" (in {})", u.symbol),
        _ => String::new(),
    };
    format!("`{old}` is a former name: write `{}`{unit}", p.name)
}

fn apply_table(
    params: &mut Params,
    map: &serde_json::Map<String, serde_json::Value>,
    section: Option<Role>,
    seen: &mut Vec<&'static str>,
    notes: &mut FileNotes,
) -> Result<(), String> {
    for (key, value) in map {
        if section.is_none()
            && let Some(role) = Role::ALL.into_iter().find(|r| r.section() == key)
        {
            let serde_json::Value::Object(inner) = value else {
                return Err(format!("`{key}` must be a section of parameters"));
            };
            apply_table(params, inner, Some(role), seen, notes)?;
            continue;
        }
        let (p, alias) = lookup(key)?;
        if let Some(role) = section.filter(|r| *r != p.role) {
            return Err(format!(
                "`{key}` belongs in [{}], not in [{}]",
                p.role.section(),
                role.section()
            ));
        }
        if seen.contains(&p.name) {
            return Err(format!("`{}` is given twice", p.name));
        }
        seen.push(p.name);
        let v = json_value(p, alias.and_then(|a| a.unit), value)
            .map_err(|e| format!("`{key}`: {e}"))?;
        (p.set)(params, v).map_err(|e| format!("`{key}`: {e}"))?;
        if alias.is_some() {
            notes.push(deprecation(key, p));
        }
    }
    Ok(())
}

/// A file's value for `p`; `alias_unit` is the unit a former name's numbers are in.
fn json_value(
    p: &Parameter,
    alias_unit: Option<&str>,
    v: &serde_json::Value,
) -> Result<Value, String> {
    use serde_json::Value as J;
    let number = |x: f64| -> Result<Value, String> {
        match (alias_unit, p.unit) {
            (Some(unit), Some(u)) => u
                .to_si(x, unit)
                .map(Value::Real)
                .ok_or_else(|| format!("internal: unit {unit} of a former name")),
            _ => Ok(Value::Real(x)),
        }
    };
    match (p.kind, v) {
        (Kind::Boolean, J::Bool(b)) => Ok(Value::Boolean(*b)),
        (Kind::Integer, J::Number(n)) => integer(n),
        (Kind::Real | Kind::OptionalReal, J::Number(n)) => match n.as_i64() {
            Some(i) if alias_unit.is_none() => Ok(Value::Integer(i)),
            _ => number(n.as_f64().unwrap_or(f64::NAN)),
        },
        (Kind::OptionalReal, J::Null) => Ok(Value::Absent),
        (_, J::String(s)) => parse_text(p, alias_unit, s),
        (_, other) => Err(format!("expected {}, got {other}", expected_form(p))),
    }
}

fn integer(n: &serde_json::Number) -> Result<Value, String> {
    if let Some(i) = n.as_i64() {
        return Ok(Value::Integer(i));
    }
    match n.as_f64() {
        Some(x) if x.fract() == 0.0 && x.abs() < 9e15 => Ok(Value::Integer(x as i64)),
        _ => Err(format!("expected an integer, got {n}")),
    }
}

fn expected_form(p: &Parameter) -> String {
    match p.kind {
        Kind::Boolean => "true or false".into(),
        Kind::Integer => "an integer".into(),
        Kind::Choice(_) => p.allowed(),
        Kind::Real => "a number, or a number with a unit".into(),
        Kind::OptionalReal => "a number, a number with a unit, or \"balanced\"".into(),
    }
}

/// Text as a value of `p`: `"1500 rpm"`, `"2.5e-3"`, `"time_varying"`, `"true"`,
/// `"balanced"`.
fn parse_text(p: &Parameter, alias_unit: Option<&str>, s: &str) -> Result<Value, String> {
    match p.kind {
        Kind::Choice(items) => {
            let key = s.to_ascii_lowercase().replace('-', "_");
            items
                .iter()
                .find(|i| i.name == key || i.also.contains(&key.as_str()))
                .map(|i| Value::Integer(i64::from(i.code)))
                .ok_or_else(|| format!("`{s}` is not {}", p.allowed()))
        }
        Kind::Boolean => match s {
            "true" => Ok(Value::Boolean(true)),
            "false" => Ok(Value::Boolean(false)),
            _ => Err(format!("`{s}` is not true or false")),
        },
        Kind::Integer => s
            .parse::<i64>()
            .map(Value::Integer)
            .map_err(|_| format!("`{s}` is not an integer")),
        Kind::OptionalReal if s.eq_ignore_ascii_case("balanced") => Ok(Value::Absent),
        Kind::Real | Kind::OptionalReal => {
            let (number, unit) = match s.find(|c: char| c.is_whitespace()) {
                Some(i) => (&s[..i], Some(s[i..].trim())),
                None => (s, None),
            };
            let x: f64 = number
                .parse()
                .map_err(|_| format!("`{s}` is not {}", expected_form(p)))?;
            match (unit.or(alias_unit), p.unit) {
                (None, _) => Ok(Value::Real(x)),
                (Some(unit), Some(u)) => u.to_si(x, unit).map(Value::Real).ok_or_else(|| {
                    let mut known = vec![u.symbol];
                    known.extend(u.display.iter().map(|d| d.symbol));
                    format!(
                        "unknown unit `{unit}` for `{}`; use {}",
                        p.name,
                        known.join(", ")
                    )
                }),
                (Some(unit), None) => Err(format!(
                    "`{}` is dimensionless; `{unit}` is not a unit it has",
                    p.name
                )),
            }
        }
    }
}
