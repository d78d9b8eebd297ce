//! Flattens a struct of scalars (`Params`, `Outputs`) into its fields *in declaration order*
//! through serde, so that the CSV header and the `params` listing follow the structs
//! without a hand-kept list of names (serde_json's map would sort them alphabetically).

use serde::Serialize;
use serde::ser::{self, Impossible, SerializeStruct};
use std::fmt;

/// One scalar field value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Float(f64),
    Int(i64),
    UInt(u64),
    Bool(bool),
    /// Unit enum variant, by its serialised name (e.g. `time_varying`).
    Variant(&'static str),
    Str(String),
    /// `None` of an `Option`.
    Null,
}

impl Value {
    pub fn to_json(&self) -> serde_json::Value {
        match self {
            Value::Float(v) => serde_json::Number::from_f64(*v)
                .map(serde_json::Value::Number)
                .unwrap_or(serde_json::Value::Null),
            Value::Int(v) => (*v).into(),
            Value::UInt(v) => (*v).into(),
            Value::Bool(v) => (*v).into(),
            Value::Variant(v) => (*v).into(),
            Value::Str(v) => v.clone().into(),
            Value::Null => serde_json::Value::Null,
        }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Float(v) => write!(f, "{}", crate::format_number(*v)),
            Value::Int(v) => write!(f, "{v}"),
            Value::UInt(v) => write!(f, "{v}"),
            Value::Bool(v) => write!(f, "{v}"),
            Value::Variant(v) => write!(f, "{v}"),
            Value::Str(v) => write!(f, "{v}"),
            Value::Null => write!(f, "none"),
        }
    }
}

#[derive(Debug)]
pub struct FieldError(String);

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for FieldError {}
impl ser::Error for FieldError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        FieldError(msg.to_string())
    }
}

/// The fields of `value`, which must serialise as a struct of scalars.
pub fn fields<T: Serialize>(value: &T) -> Result<Vec<(&'static str, Value)>, FieldError> {
    value.serialize(StructCollector)
}

fn unsupported<T>(what: &str) -> Result<T, FieldError> {
    Err(FieldError(format!(
        "only structs of scalar fields can be flattened ({what} found)"
    )))
}

/// Serialises a top-level struct.
struct StructCollector;
/// Serialises one field value.
struct ScalarCollector;

struct Fields(Vec<(&'static str, Value)>);

impl SerializeStruct for Fields {
    type Ok = Vec<(&'static str, Value)>;
    type Error = FieldError;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), FieldError> {
        let v = value.serialize(ScalarCollector)?;
        self.0.push((key, v));
        Ok(())
    }
    fn end(self) -> Result<Self::Ok, FieldError> {
        Ok(self.0)
    }
}

macro_rules! reject {
    ($($name:ident($($arg:ty),*)),* $(,)?) => {
        $(fn $name(self, $(_: $arg),*) -> Result<Self::Ok, FieldError> { unsupported(stringify!($name)) })*
    };
}

impl ser::Serializer for StructCollector {
    type Ok = Vec<(&'static str, Value)>;
    type Error = FieldError;
    type SerializeSeq = Impossible<Self::Ok, FieldError>;
    type SerializeTuple = Impossible<Self::Ok, FieldError>;
    type SerializeTupleStruct = Impossible<Self::Ok, FieldError>;
    type SerializeTupleVariant = Impossible<Self::Ok, FieldError>;
    type SerializeMap = Impossible<Self::Ok, FieldError>;
    type SerializeStruct = Fields;
    type SerializeStructVariant = Impossible<Self::Ok, FieldError>;

    fn serialize_struct(self, _: &'static str, len: usize) -> Result<Fields, FieldError> {
        Ok(Fields(Vec::with_capacity(len)))
    }
    reject!(
        serialize_bool(bool),
        serialize_i8(i8),
        serialize_i16(i16),
        serialize_i32(i32),
        serialize_i64(i64),
        serialize_u8(u8),
        serialize_u16(u16),
        serialize_u32(u32),
        serialize_u64(u64),
        serialize_f32(f32),
        serialize_f64(f64),
        serialize_char(char),
        serialize_str(&str),
        serialize_bytes(&[u8]),
        serialize_none(),
        serialize_unit(),
        serialize_unit_struct(&'static str),
        serialize_unit_variant(&'static str, u32, &'static str),
    );
    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<Self::Ok, FieldError> {
        unsupported("option")
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: &T,
    ) -> Result<Self::Ok, FieldError> {
        unsupported("newtype")
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<Self::Ok, FieldError> {
        unsupported("newtype variant")
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, FieldError> {
        unsupported("sequence")
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, FieldError> {
        unsupported("tuple")
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, FieldError> {
        unsupported("tuple struct")
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, FieldError> {
        unsupported("tuple variant")
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, FieldError> {
        unsupported("map")
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, FieldError> {
        unsupported("struct variant")
    }
}

impl ser::Serializer for ScalarCollector {
    type Ok = Value;
    type Error = FieldError;
    type SerializeSeq = Impossible<Value, FieldError>;
    type SerializeTuple = Impossible<Value, FieldError>;
    type SerializeTupleStruct = Impossible<Value, FieldError>;
    type SerializeTupleVariant = Impossible<Value, FieldError>;
    type SerializeMap = Impossible<Value, FieldError>;
    type SerializeStruct = Impossible<Value, FieldError>;
    type SerializeStructVariant = Impossible<Value, FieldError>;

    fn serialize_bool(self, v: bool) -> Result<Value, FieldError> {
        Ok(Value::Bool(v))
    }
    fn serialize_i8(self, v: i8) -> Result<Value, FieldError> {
        Ok(Value::Int(v.into()))
    }
    fn serialize_i16(self, v: i16) -> Result<Value, FieldError> {
        Ok(Value::Int(v.into()))
    }
    fn serialize_i32(self, v: i32) -> Result<Value, FieldError> {
        Ok(Value::Int(v.into()))
    }
    fn serialize_i64(self, v: i64) -> Result<Value, FieldError> {
        Ok(Value::Int(v))
    }
    fn serialize_u8(self, v: u8) -> Result<Value, FieldError> {
        Ok(Value::UInt(v.into()))
    }
    fn serialize_u16(self, v: u16) -> Result<Value, FieldError> {
        Ok(Value::UInt(v.into()))
    }
    fn serialize_u32(self, v: u32) -> Result<Value, FieldError> {
        Ok(Value::UInt(v.into()))
    }
    fn serialize_u64(self, v: u64) -> Result<Value, FieldError> {
        Ok(Value::UInt(v))
    }
    fn serialize_f32(self, v: f32) -> Result<Value, FieldError> {
        Ok(Value::Float(v.into()))
    }
    fn serialize_f64(self, v: f64) -> Result<Value, FieldError> {
        Ok(Value::Float(v))
    }
    fn serialize_char(self, v: char) -> Result<Value, FieldError> {
        Ok(Value::Str(v.to_string()))
    }
    fn serialize_str(self, v: &str) -> Result<Value, FieldError> {
        Ok(Value::Str(v.to_string()))
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<Value, FieldError> {
        unsupported("bytes")
    }
    fn serialize_none(self) -> Result<Value, FieldError> {
        Ok(Value::Null)
    }
    fn serialize_some<T: ?Sized + Serialize>(self, v: &T) -> Result<Value, FieldError> {
        v.serialize(self)
    }
    fn serialize_unit(self) -> Result<Value, FieldError> {
        Ok(Value::Null)
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<Value, FieldError> {
        Ok(Value::Null)
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
    ) -> Result<Value, FieldError> {
        Ok(Value::Variant(variant))
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        v: &T,
    ) -> Result<Value, FieldError> {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<Value, FieldError> {
        unsupported("newtype variant")
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, FieldError> {
        unsupported("sequence")
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, FieldError> {
        unsupported("tuple")
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, FieldError> {
        unsupported("tuple struct")
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, FieldError> {
        unsupported("tuple variant")
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, FieldError> {
        unsupported("map")
    }
    fn serialize_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStruct, FieldError> {
        unsupported("nested struct")
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, FieldError> {
        unsupported("struct variant")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize)]
    #[serde(rename_all = "snake_case")]
    enum Mode {
        TimeVarying,
    }

    #[derive(Serialize)]
    struct S {
        zeta: f64,
        alpha: u32,
        mode: Mode,
        opt: Option<f64>,
        none: Option<f64>,
        flag: bool,
    }

    #[test]
    fn fields_keep_declaration_order_and_types() {
        let s = S {
            zeta: 1.5,
            alpha: 3,
            mode: Mode::TimeVarying,
            opt: Some(2.0),
            none: None,
            flag: true,
        };
        let f = fields(&s).unwrap();
        let names: Vec<&str> = f.iter().map(|(n, _)| *n).collect();
        assert_eq!(names, ["zeta", "alpha", "mode", "opt", "none", "flag"]);
        assert_eq!(f[0].1, Value::Float(1.5));
        assert_eq!(f[1].1, Value::UInt(3));
        assert_eq!(f[2].1, Value::Variant("time_varying"));
        assert_eq!(f[3].1, Value::Float(2.0));
        assert_eq!(f[4].1, Value::Null);
        assert_eq!(f[5].1, Value::Bool(true));
        assert!(fields(&1.0).is_err());
        assert!(fields(&vec![1.0]).is_err());
    }

    #[test]
    fn params_and_outputs_flatten() {
        let p = fields(&gearpair_core::Params::default()).unwrap();
        assert_eq!(p[0].0, "teeth_pinion");
        assert!(
            p.iter()
                .any(|(n, v)| *n == "load_torque" && *v == Value::Null)
        );
    }
}
