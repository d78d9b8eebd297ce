//! The one description of every parameter: the `parameters!` macro declares each field
//! once — its type, default, limits, unit, display unit, description and former spellings —
//! and generates from that the group structs, their defaults and the [`PARAMETERS`] table.
//! Validation, parameter files, `gearpair params`, the FMU's variables and
//! `modelDescription.xml`, the FMU's documentation and `docs/parameters.md` all read the
//! table; none keeps a list of its own.
//!
//! [`PARAMETERS`]: super::PARAMETERS

use super::Params;
use crate::units::Unit;

/// What a parameter is for; the groups of [`Params`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The gear pair as built: geometry, material, bodies, bearings, mesh, backlash.
    Design,
    /// Where it runs: pinion speed and the torques (the FMU's inputs).
    OperatingPoint,
    /// How accurately it is integrated.
    Solver,
    /// Where a simulation starts.
    Initial,
}

impl Role {
    pub const ALL: [Role; 4] = [
        Role::Design,
        Role::OperatingPoint,
        Role::Solver,
        Role::Initial,
    ];

    /// The group's field of [`Params`] and its section name in parameter files.
    pub fn section(self) -> &'static str {
        match self {
            Role::Design => "design",
            Role::OperatingPoint => "operating_point",
            Role::Solver => "solver",
            Role::Initial => "initial",
        }
    }

    pub fn title(self) -> &'static str {
        match self {
            Role::Design => "Design",
            Role::OperatingPoint => "Operating point",
            Role::Solver => "Solver settings",
            Role::Initial => "Initial state",
        }
    }
}

/// One named value of a switch (an enum parameter): its name in files and on the command
/// line, its integer code in the FMU, what it means, and other names a file may use.
#[derive(Debug)]
pub struct ChoiceItem {
    pub name: &'static str,
    pub code: i32,
    pub description: &'static str,
    pub also: &'static [&'static str],
}

/// The value type of a parameter.
#[derive(Debug, Clone, Copy)]
pub enum Kind {
    Real,
    /// A real that may be absent (the load torque: absent = balanced).
    OptionalReal,
    Integer,
    Boolean,
    /// One of a fixed set of named values, travelling as their codes.
    Choice(&'static [ChoiceItem]),
}

/// A parameter value, independent of the field's Rust type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i64),
    Boolean(bool),
    /// An [`Kind::OptionalReal`] that is not given.
    Absent,
}

/// The values a parameter may take (checked by `Params::validate`); conditions between
/// parameters are checked there too, by hand.
#[derive(Debug, Clone, Copy)]
pub enum Limits {
    /// Any value of the type (switches, booleans).
    Any,
    /// Finite.
    Finite,
    Positive,
    NonNegative,
    /// lo < x < hi.
    Open(f64, f64),
    /// lo ≤ x ≤ hi.
    Closed(f64, f64),
    /// lo ≤ x < hi.
    ClosedOpen(f64, f64),
    /// |x| < bound.
    AbsBelow(f64),
    /// |x| ≤ bound.
    AbsAtMost(f64),
    /// An integer in [min, max].
    Integer(i64, i64),
}

impl Limits {
    /// Whether `v` is allowed (NaN and infinities never are).
    pub(crate) fn allows(self, v: Value) -> bool {
        match v {
            Value::Real(x) => {
                x.is_finite()
                    && match self {
                        Limits::Any | Limits::Finite => true,
                        Limits::Positive => x > 0.0,
                        Limits::NonNegative => x >= 0.0,
                        Limits::Open(lo, hi) => lo < x && x < hi,
                        Limits::Closed(lo, hi) => (lo..=hi).contains(&x),
                        Limits::ClosedOpen(lo, hi) => (lo..hi).contains(&x),
                        Limits::AbsBelow(b) => x.abs() < b,
                        Limits::AbsAtMost(b) => x.abs() <= b,
                        Limits::Integer(..) => false,
                    }
            }
            Value::Integer(i) => match self {
                Limits::Integer(lo, hi) => (lo..=hi).contains(&i),
                Limits::NonNegative => i >= 0,
                _ => true,
            },
            Value::Boolean(_) | Value::Absent => true,
        }
    }

    /// The allowed values in words, bounds in `unit`'s display unit `display` when given
    /// (`"in (0, 45) deg"`, `"finite, |x| <= 1e6 rpm"`).
    pub(crate) fn describe(self, unit: Option<&Unit>, display: Option<&str>) -> String {
        let shown = unit.map(|u| match display.and_then(|d| u.display_unit(d)) {
            Some(d) => (d.factor, d.symbol),
            None => (1.0, u.symbol),
        });
        let (factor, symbol) = shown.unwrap_or((1.0, ""));
        let b = |x: f64| round_for_text(x * factor);
        let suffix = if symbol.is_empty() {
            String::new()
        } else {
            format!(" {symbol}")
        };
        match self {
            Limits::Any => "any value".into(),
            Limits::Finite => "finite".into(),
            Limits::Positive => "finite and > 0".into(),
            Limits::NonNegative => "finite and >= 0".into(),
            Limits::Open(lo, hi) => format!("in ({}, {}){suffix}", b(lo), b(hi)),
            Limits::Closed(lo, hi) => format!("in [{}, {}]{suffix}", b(lo), b(hi)),
            Limits::ClosedOpen(lo, hi) => format!("in [{}, {}){suffix}", b(lo), b(hi)),
            Limits::AbsBelow(x) => format!("finite, |x| < {}{suffix}", b(x)),
            Limits::AbsAtMost(x) => format!("finite, |x| <= {}{suffix}", b(x)),
            Limits::Integer(lo, hi) => format!("an integer in [{lo}, {hi}]"),
        }
    }
}

/// A bound converted to a display unit, rounded to 12 significant digits so that 1e6 rpm
/// stored as 104719.755… rad/s prints as `1e6`, not `1000000.0000000001`.
fn round_for_text(x: f64) -> crate::params::Compact {
    let rounded = format!("{x:.11e}").parse().unwrap_or(x);
    crate::params::Compact(rounded)
}

/// A former name of a parameter, still read from files with a deprecation note. `unit` is
/// the unit its values were written in when it is not the SI unit (`speed_rpm`: rpm).
#[derive(Debug)]
pub struct Alias {
    pub name: &'static str,
    pub unit: Option<&'static str>,
}

/// The description of one parameter: a row of [`PARAMETERS`](super::PARAMETERS).
pub struct Parameter {
    /// The one spelling: field of its group struct, key in files, FMU variable, CSV column.
    pub name: &'static str,
    pub role: Role,
    pub kind: Kind,
    /// SI unit; `None` for dimensionless values, counts and switches.
    pub unit: Option<&'static Unit>,
    /// The display unit (a display unit of `unit`) the value is usually shown in.
    pub display_unit: Option<&'static str>,
    /// One sentence, as the FMU, the CLI and the docs show it.
    pub description: &'static str,
    pub limits: Limits,
    pub aliases: &'static [Alias],
    /// May change during a run (the FMU's `tunable` variability, [`crate::Simulator::retune`]):
    /// a property of the physics, not of the interface — damping, the transmission error's
    /// amplitude and the nominal backlash can change in service (temperature, wear) without
    /// changing what the model is; every other parameter defines the pair or the run and is
    /// fixed once it starts (`docs/parameters.md` gives the reason for each tunable one).
    pub tunable: bool,
    pub get: fn(&Params) -> Value,
    /// Stores `v`; refuses (with the reason, `p` unchanged) a value the field's type cannot
    /// hold. Limits are checked by `Params::validate`, not here.
    pub set: fn(&mut Params, Value) -> Result<(), String>,
}

impl std::fmt::Debug for Parameter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Parameter")
            .field("name", &self.name)
            .field("role", &self.role)
            .finish_non_exhaustive()
    }
}

impl Parameter {
    /// The default value (the value in `Params::default()`).
    pub fn default_value(&self) -> Value {
        (self.get)(&Params::default())
    }

    /// The unit as people read it (`N·m`); empty for dimensionless values.
    pub fn unit_symbol(&self) -> &'static str {
        self.unit.map_or("", |u| u.symbol)
    }

    /// The allowed values in words.
    pub fn allowed(&self) -> String {
        match self.kind {
            Kind::Choice(items) => {
                let names: Vec<&str> = items.iter().map(|i| i.name).collect();
                format!("one of {}", names.join(", "))
            }
            Kind::Boolean => "true or false".into(),
            _ => self.limits.describe(self.unit, self.display_unit),
        }
    }

    /// The named value of a switch with code `code`.
    pub fn choice_name(&self, code: i64) -> Option<&'static str> {
        match self.kind {
            Kind::Choice(items) => items
                .iter()
                .find(|i| i64::from(i.code) == code)
                .map(|i| i.name),
            _ => None,
        }
    }

    /// `v` in the display unit, with its symbol (`2.5 mm`, `1500 rpm`, `20 deg`; `27`,
    /// `fixed`, `balanced`), rounded to 12 significant digits (`1500 rpm` rather than the
    /// `1500.0000000000002` that the conversion from rad/s gives).
    pub fn display_text(&self, v: Value) -> String {
        match (v, self.unit) {
            (Value::Real(x), Some(u)) => {
                let (factor, symbol) = self
                    .display_unit
                    .and_then(|d| u.display_unit(d))
                    .map_or((1.0, u.symbol), |d| (d.factor, d.symbol));
                format!("{} {symbol}", round_for_text(x * factor))
            }
            _ => self.value_text(v),
        }
    }

    /// A value as text: numbers shortest round-trip, switches by name, `balanced` for an
    /// absent load torque.
    pub fn value_text(&self, v: Value) -> String {
        match v {
            Value::Real(x) => crate::params::Compact(x).to_string(),
            Value::Integer(i) => self.choice_name(i).map_or(i.to_string(), str::to_owned),
            Value::Boolean(b) => b.to_string(),
            Value::Absent => "balanced".into(),
        }
    }
}

/// Conversion between a field's Rust type and [`Value`].
pub trait ParamType: Sized {
    const KIND: Kind;
    fn to_value(&self) -> Value;
    /// The field's value for `v`, or why `v` does not fit.
    fn from_value(v: Value) -> Result<Self, String>;
}

fn expected(what: &str, v: Value) -> String {
    let got = match v {
        Value::Real(x) => format!("the number {}", crate::params::Compact(x)),
        Value::Integer(i) => format!("the integer {i}"),
        Value::Boolean(b) => format!("the boolean {b}"),
        Value::Absent => "nothing".into(),
    };
    format!("expected {what}, got {got}")
}

impl ParamType for f64 {
    const KIND: Kind = Kind::Real;
    fn to_value(&self) -> Value {
        Value::Real(*self)
    }
    fn from_value(v: Value) -> Result<f64, String> {
        match v {
            Value::Real(x) => Ok(x),
            // An integer in a file (`drive_torque = 20`) is the number it reads as.
            Value::Integer(i) if i.unsigned_abs() < (1 << 53) => Ok(i as f64),
            _ => Err(expected("a number", v)),
        }
    }
}

impl ParamType for Option<f64> {
    const KIND: Kind = Kind::OptionalReal;
    fn to_value(&self) -> Value {
        self.map_or(Value::Absent, Value::Real)
    }
    fn from_value(v: Value) -> Result<Option<f64>, String> {
        match v {
            Value::Absent => Ok(None),
            _ => f64::from_value(v).map(Some),
        }
    }
}

impl ParamType for u32 {
    const KIND: Kind = Kind::Integer;
    fn to_value(&self) -> Value {
        Value::Integer(i64::from(*self))
    }
    fn from_value(v: Value) -> Result<u32, String> {
        match v {
            Value::Integer(i) => u32::try_from(i).map_err(|_| "must be >= 0".to_string()),
            _ => Err(expected("an integer", v)),
        }
    }
}

impl ParamType for bool {
    const KIND: Kind = Kind::Boolean;
    fn to_value(&self) -> Value {
        Value::Boolean(*self)
    }
    fn from_value(v: Value) -> Result<bool, String> {
        match v {
            Value::Boolean(b) => Ok(b),
            _ => Err(expected("true or false", v)),
        }
    }
}

/// Declares a switch: an enum whose variants are [`ChoiceItem`]s, with its codes, names,
/// parsing and [`ParamType`].
macro_rules! choice {
    (
        $(#[$meta:meta])*
        pub enum $name:ident {
            $(
                $(#[$vmeta:meta])*
                $variant:ident = $code:literal, $text:literal $(| $also:literal)*, $doc:literal;
            )+
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
        pub enum $name {
            $(#[doc = $doc] $(#[$vmeta])* $variant,)+
        }

        impl $name {
            pub const ALL: &'static [$name] = &[$($name::$variant,)+];

            /// Name, code and meaning of every value.
            pub const ITEMS: &'static [$crate::params::ChoiceItem] = &[$(
                $crate::params::ChoiceItem {
                    name: $text,
                    code: $code,
                    description: $doc,
                    also: &[$($also),*],
                },
            )+];

            /// The integer code of the FMU variable.
            pub fn code(self) -> i32 {
                match self { $($name::$variant => $code,)+ }
            }

            pub fn from_code(code: i32) -> Option<Self> {
                match code { $($code => Some($name::$variant),)+ _ => None }
            }

            /// The name in files and on the command line.
            pub fn name(self) -> &'static str {
                match self { $($name::$variant => $text,)+ }
            }

            /// Parses a name (case-insensitive, `-` for `_`) or one of its other names.
            pub fn parse(s: &str) -> Option<Self> {
                let s = s.trim().to_ascii_lowercase().replace('-', "_");
                $(
                    if s == $text $(|| s == $also)* {
                        return Some($name::$variant);
                    }
                )+
                None
            }
        }

        impl $crate::params::ParamType for $name {
            const KIND: $crate::params::Kind = $crate::params::Kind::Choice($name::ITEMS);
            fn to_value(&self) -> $crate::params::Value {
                $crate::params::Value::Integer(i64::from(self.code()))
            }
            fn from_value(v: $crate::params::Value) -> Result<Self, String> {
                let n = $name::ITEMS.len();
                match v {
                    $crate::params::Value::Integer(i) => i32::try_from(i)
                        .ok()
                        .and_then($name::from_code)
                        .ok_or_else(|| format!("must be an integer in [0, {}]", n - 1)),
                    _ => Err(format!("expected one of {}", $name::ITEMS
                        .iter()
                        .map(|i| i.name)
                        .collect::<Vec<_>>()
                        .join(", "))),
                }
            }
        }

        impl serde::Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.name())
            }
        }
    };
}
pub(crate) use choice;

/// Declares the parameter groups: for each group a struct with its fields and defaults, and
/// for each field a row of `PARAMETERS`, in declaration order.
macro_rules! parameters {
    (
        $(
            $(#[$gmeta:meta])*
            $group:ident in $gfield:ident, $role:expr => {
                $(
                    $field:ident : $ty:ty = $default:expr => {
                        $desc:literal,
                        unit: $unit:expr,
                        display: $display:expr,
                        limits: $limits:expr,
                        aliases: [$($alias:expr),* $(,)?]
                        $(, tunable: $tunable:expr)? $(,)?
                    }
                ),+ $(,)?
            }
        )+
    ) => {
        $(
            $(#[$gmeta])*
            #[derive(Debug, Clone, PartialEq)]
            pub struct $group {
                $(#[doc = $desc] pub $field: $ty,)+
            }

            impl Default for $group {
                fn default() -> Self {
                    $group { $($field: $default,)+ }
                }
            }
        )+

        /// Every parameter, by group in declaration order.
        pub static PARAMETERS: &[$crate::params::Parameter] = &[
            $($(
                $crate::params::Parameter {
                    name: stringify!($field),
                    role: $role,
                    kind: <$ty as $crate::params::ParamType>::KIND,
                    unit: $unit,
                    display_unit: $display,
                    description: $desc,
                    limits: $limits,
                    aliases: &[$($alias),*],
                    tunable: false $(|| $tunable)?,
                    get: |p: &Params| $crate::params::ParamType::to_value(&p.$gfield.$field),
                    set: |p: &mut Params, v| {
                        p.$gfield.$field = $crate::params::ParamType::from_value(v)?;
                        Ok(())
                    },
                },
            )+)+
        ];
    };
}
pub(crate) use parameters;
