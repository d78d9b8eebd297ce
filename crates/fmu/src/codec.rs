//! The exact encoding of [`Params`] in serialised FMU states, row by row of the core's
//! parameter table (f64 as raw bits, so a restored state has bit-identical parameters; text
//! formats such as JSON do not promise that), on the FMI layer's byte codec.

use fmi_layer::codec::{CodecError, Reader, Writer};
use gearpair_core::params::{Kind, PARAMETERS, Parameter, Params, Value};

fn encode_value(row: &Parameter, v: Value, w: &mut Writer) {
    match (row.kind, v) {
        (Kind::OptionalReal, v) => {
            w.u8(matches!(v, Value::Real(_)) as u8);
            w.f64(match v {
                Value::Real(x) => x,
                _ => 0.0,
            });
        }
        (_, Value::Real(x)) => w.f64(x),
        // Counts and switch codes: u32 (a code is small and non-negative, teeth positive).
        (_, Value::Integer(i)) => w.u32(i as u32),
        (_, Value::Boolean(b)) => w.u8(b as u8),
        (_, Value::Absent) => {}
    }
}

fn decode_value(row: &Parameter, r: &mut Reader) -> Result<Value, CodecError> {
    Ok(match row.kind {
        Kind::Real => Value::Real(r.f64()?),
        Kind::OptionalReal => {
            let some = r.bool()?;
            let x = r.f64()?;
            if some { Value::Real(x) } else { Value::Absent }
        }
        Kind::Integer => Value::Integer(i64::from(r.u32()?)),
        // Codes were written as the u32 of an i32.
        Kind::Choice(_) => Value::Integer(i64::from(r.u32()? as i32)),
        Kind::Boolean => Value::Boolean(r.bool()?),
    })
}

pub(crate) fn encode_params(p: &Params, w: &mut Writer) {
    for row in PARAMETERS {
        encode_value(row, (row.get)(p), w);
    }
}

pub(crate) fn decode_params(r: &mut Reader) -> Result<Params, CodecError> {
    let mut p = Params::default();
    for row in PARAMETERS {
        let v = decode_value(row, r)?;
        (row.set)(&mut p, v).map_err(|e| format!("invalid {}: {e}", row.name))?;
    }
    Ok(p)
}

/// Whether two values are the same bits (so that -0.0 and 0.0 differ, and NaN equals NaN).
fn same(a: Value, b: Value) -> bool {
    match (a, b) {
        (Value::Real(x), Value::Real(y)) => x.to_bits() == y.to_bits(),
        _ => a == b,
    }
}

/// The names of the parameters in which `a` and `b` differ (bitwise), in table order, for
/// error messages.
pub(crate) fn differences(a: &Params, b: &Params) -> Vec<&'static str> {
    PARAMETERS
        .iter()
        .filter(|row| !same((row.get)(a), (row.get)(b)))
        .map(|row| row.name)
        .collect()
}

/// The first fixed (not tunable) parameter in which `a` and `b` differ.
pub(crate) fn first_fixed_difference(a: &Params, b: &Params) -> Option<&'static str> {
    PARAMETERS
        .iter()
        .filter(|row| !row.tunable)
        .find(|row| !same((row.get)(a), (row.get)(b)))
        .map(|row| row.name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use gearpair_core::params::{BacklashModel, InitialState, StiffnessModel};

    #[test]
    fn params_round_trip_bit_exactly() {
        let mut p = Params::default();
        p.design.teeth_pinion = 31;
        p.design.module = 1.0 / 3.0 * 1e-2;
        p.design.bearings_locked = true;
        p.design.stiffness_model = StiffnessModel::Harmonic;
        p.design.backlash_model = BacklashModel::TimeVaryingConsistent;
        p.operating_point.load_torque = Some(-3.25);
        p.initial.initial_state = InitialState::Rest;
        p.solver.event_tol = 1e-300;
        let mut w = Writer::default();
        encode_params(&p, &mut w);
        let mut r = Reader::new(&w.buf);
        let back = decode_params(&mut r).unwrap();
        r.finish().unwrap();
        assert_eq!(back, p);
        assert_eq!(back.design.module.to_bits(), p.design.module.to_bits());

        for n in 0..w.buf.len() {
            assert!(
                decode_params(&mut Reader::new(&w.buf[..n])).is_err(),
                "truncated at {n}"
            );
        }
    }

    #[test]
    fn first_fixed_difference_names_the_parameter() {
        let a = Params::default();
        assert_eq!(first_fixed_difference(&a, &a.clone()), None);
        let mut b = Params::default();
        b.design.backlash_nominal = 2e-5; // tunable: not a difference of the fixed ones
        assert_eq!(first_fixed_difference(&a, &b), None);
        b.design.module = 3e-3;
        b.design.teeth_gear = 40;
        assert_eq!(first_fixed_difference(&a, &b), Some("teeth_gear"));
        assert_eq!(
            differences(&a, &b),
            ["teeth_gear", "module", "backlash_nominal"]
        );
    }

    #[test]
    fn bad_switch_codes_are_rejected() {
        let mut w = Writer::default();
        encode_params(&Params::default(), &mut w);
        // Find the backlash_model code by encoding two params that differ only there.
        let mut other = Params::default();
        other.design.backlash_model = BacklashModel::TimeVarying;
        let mut w2 = Writer::default();
        encode_params(&other, &mut w2);
        let k = (0..w.buf.len()).find(|&i| w.buf[i] != w2.buf[i]).unwrap();
        let mut bad = w.buf.clone();
        bad[k] = 9;
        let err = decode_params(&mut Reader::new(&bad)).unwrap_err();
        assert!(err.contains("backlash_model"), "{err}");
    }
}
