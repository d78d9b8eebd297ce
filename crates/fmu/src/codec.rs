//! The exact, field-by-field encoding of [`Params`] in serialised FMU states (f64 as raw
//! bits, so a restored state has bit-identical parameters; text formats such as JSON do not
//! promise that), on the FMI layer's byte codec.

use fmi_layer::codec::{CodecError, Reader, Writer};
use gearpair_core::params::{BacklashModel, InitialState, Params, StiffnessModel};

/// Visits every field of [`Params`] by name; the one list used to encode, decode and (in
/// the tests) to prove that no field is left out.
trait Visit {
    fn f64(&mut self, name: &'static str, v: &mut f64);
    fn u32(&mut self, name: &'static str, v: &mut u32);
    fn bool(&mut self, name: &'static str, v: &mut bool);
    fn opt_f64(&mut self, name: &'static str, v: &mut Option<f64>);
    /// Enum fields travel as their integer code; `false` = unknown code.
    fn code(&mut self, name: &'static str, v: &mut i32);
}

fn visit(p: &mut Params, v: &mut impl Visit) -> Result<(), CodecError> {
    v.u32("teeth_pinion", &mut p.teeth_pinion);
    v.u32("teeth_gear", &mut p.teeth_gear);
    v.f64("module", &mut p.module);
    v.f64("face_width", &mut p.face_width);
    v.f64("pressure_angle_deg", &mut p.pressure_angle_deg);
    v.f64("bore_diameter_pinion", &mut p.bore_diameter_pinion);
    v.f64("bore_diameter_gear", &mut p.bore_diameter_gear);
    v.f64("youngs_modulus", &mut p.youngs_modulus);
    v.f64("poisson_ratio", &mut p.poisson_ratio);
    v.f64("density", &mut p.density);
    v.f64("mass_pinion", &mut p.mass_pinion);
    v.f64("mass_gear", &mut p.mass_gear);
    v.f64("inertia_pinion", &mut p.inertia_pinion);
    v.f64("inertia_gear", &mut p.inertia_gear);
    v.f64(
        "bearing_stiffness_pinion_x",
        &mut p.bearing_stiffness_pinion_x,
    );
    v.f64(
        "bearing_stiffness_pinion_y",
        &mut p.bearing_stiffness_pinion_y,
    );
    v.f64("bearing_stiffness_gear_x", &mut p.bearing_stiffness_gear_x);
    v.f64("bearing_stiffness_gear_y", &mut p.bearing_stiffness_gear_y);
    v.f64("bearing_damping_ratio", &mut p.bearing_damping_ratio);
    v.bool("bearings_locked", &mut p.bearings_locked);
    let mut c = p.stiffness_model.code();
    v.code("stiffness_model", &mut c);
    p.stiffness_model =
        StiffnessModel::from_code(c).ok_or_else(|| format!("invalid stiffness_model {c}"))?;
    v.f64("mesh_stiffness_mean", &mut p.mesh_stiffness_mean);
    v.f64(
        "mesh_stiffness_harmonic_ratio",
        &mut p.mesh_stiffness_harmonic_ratio,
    );
    v.f64("mesh_stiffness_single", &mut p.mesh_stiffness_single);
    v.f64("mesh_stiffness_double", &mut p.mesh_stiffness_double);
    v.f64("mesh_damping_ratio", &mut p.mesh_damping_ratio);
    let mut c = p.backlash_model.code();
    v.code("backlash_model", &mut c);
    p.backlash_model =
        BacklashModel::from_code(c).ok_or_else(|| format!("invalid backlash_model {c}"))?;
    v.f64("backlash", &mut p.backlash);
    v.f64(
        "transmission_error_amplitude",
        &mut p.transmission_error_amplitude,
    );
    v.f64("drive_torque", &mut p.drive_torque);
    v.opt_f64("load_torque", &mut p.load_torque);
    v.f64("speed_rpm", &mut p.speed_rpm);
    let mut c = p.initial_state.code();
    v.code("initial_state", &mut c);
    p.initial_state =
        InitialState::from_code(c).ok_or_else(|| format!("invalid initial_state {c}"))?;
    v.f64("rel_tol", &mut p.rel_tol);
    v.f64("abs_tol", &mut p.abs_tol);
    v.f64("max_step", &mut p.max_step);
    v.f64("fixed_step", &mut p.fixed_step);
    v.f64("event_tol", &mut p.event_tol);
    Ok(())
}

struct Enc<'a>(&'a mut Writer);

impl Visit for Enc<'_> {
    fn f64(&mut self, _: &'static str, v: &mut f64) {
        self.0.f64(*v);
    }
    fn u32(&mut self, _: &'static str, v: &mut u32) {
        self.0.u32(*v);
    }
    fn bool(&mut self, _: &'static str, v: &mut bool) {
        self.0.u8(*v as u8);
    }
    fn opt_f64(&mut self, _: &'static str, v: &mut Option<f64>) {
        self.0.u8(v.is_some() as u8);
        self.0.f64(v.unwrap_or(0.0));
    }
    fn code(&mut self, _: &'static str, v: &mut i32) {
        self.0.u32(*v as u32);
    }
}

/// Decodes into the visited fields; the first failure is kept and later reads are skipped.
struct Dec<'a, 'b> {
    r: &'a mut Reader<'b>,
    err: Option<CodecError>,
}

impl Dec<'_, '_> {
    fn run<T>(&mut self, f: impl FnOnce(&mut Reader) -> Result<T, CodecError>) -> Option<T> {
        if self.err.is_some() {
            return None;
        }
        match f(self.r) {
            Ok(v) => Some(v),
            Err(e) => {
                self.err = Some(e);
                None
            }
        }
    }
}

impl Visit for Dec<'_, '_> {
    fn f64(&mut self, _: &'static str, v: &mut f64) {
        if let Some(x) = self.run(|r| r.f64()) {
            *v = x;
        }
    }
    fn u32(&mut self, _: &'static str, v: &mut u32) {
        if let Some(x) = self.run(|r| r.u32()) {
            *v = x;
        }
    }
    fn bool(&mut self, _: &'static str, v: &mut bool) {
        if let Some(x) = self.run(|r| r.bool()) {
            *v = x;
        }
    }
    fn opt_f64(&mut self, name: &'static str, v: &mut Option<f64>) {
        if let Some((some, x)) = self.run(|r| Ok((r.bool()?, r.f64()?))) {
            *v = some.then_some(x);
        }
        let _ = name;
    }
    fn code(&mut self, _: &'static str, v: &mut i32) {
        if let Some(x) = self.run(|r| r.u32()) {
            *v = x as i32;
        }
    }
}

pub fn encode_params(p: &Params, w: &mut Writer) {
    let mut copy = p.clone();
    // Encoding cannot fail: the enum codes come from valid enums.
    let _ = visit(&mut copy, &mut Enc(w));
}

pub fn decode_params(r: &mut Reader) -> Result<Params, CodecError> {
    let mut p = Params::default();
    let mut dec = Dec { r, err: None };
    let enums = visit(&mut p, &mut dec);
    if let Some(e) = dec.err {
        return Err(e);
    }
    enums?;
    Ok(p)
}

/// Encodes each field on its own: (name, bytes) in visiting order.
struct Fields(Vec<(&'static str, Vec<u8>)>);

impl Fields {
    fn push(&mut self, name: &'static str, f: impl FnOnce(&mut Writer)) {
        let mut w = Writer::default();
        f(&mut w);
        self.0.push((name, w.buf));
    }
}

impl Visit for Fields {
    fn f64(&mut self, n: &'static str, v: &mut f64) {
        self.push(n, |w| w.f64(*v));
    }
    fn u32(&mut self, n: &'static str, v: &mut u32) {
        self.push(n, |w| w.u32(*v));
    }
    fn bool(&mut self, n: &'static str, v: &mut bool) {
        self.push(n, |w| w.u8(*v as u8));
    }
    fn opt_f64(&mut self, n: &'static str, v: &mut Option<f64>) {
        self.push(n, |w| {
            w.u8(v.is_some() as u8);
            w.f64(v.unwrap_or(0.0));
        });
    }
    fn code(&mut self, n: &'static str, v: &mut i32) {
        self.push(n, |w| w.u32(*v as u32));
    }
}

fn fields(p: &Params) -> Vec<(&'static str, Vec<u8>)> {
    let mut f = Fields(vec![]);
    let _ = visit(&mut p.clone(), &mut f);
    f.0
}

/// The names of the `Params` fields in which `a` and `b` differ (bitwise), in field
/// order, for error messages.
pub fn differences(a: &Params, b: &Params) -> Vec<&'static str> {
    fields(a)
        .into_iter()
        .zip(fields(b))
        .filter(|(x, y)| x.1 != y.1)
        .map(|(x, _)| x.0)
        .collect()
}

/// The first field in which `a` and `b` differ.
pub fn first_difference(a: &Params, b: &Params) -> Option<&'static str> {
    differences(a, b).first().copied()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    struct Names(BTreeSet<&'static str>);
    impl Visit for Names {
        fn f64(&mut self, n: &'static str, _: &mut f64) {
            assert!(self.0.insert(n), "{n} twice");
        }
        fn u32(&mut self, n: &'static str, _: &mut u32) {
            assert!(self.0.insert(n), "{n} twice");
        }
        fn bool(&mut self, n: &'static str, _: &mut bool) {
            assert!(self.0.insert(n), "{n} twice");
        }
        fn opt_f64(&mut self, n: &'static str, _: &mut Option<f64>) {
            assert!(self.0.insert(n), "{n} twice");
        }
        fn code(&mut self, n: &'static str, _: &mut i32) {
            assert!(self.0.insert(n), "{n} twice");
        }
    }

    #[test]
    fn every_field_is_encoded() {
        let mut names = Names(BTreeSet::new());
        visit(&mut Params::default(), &mut names).unwrap();
        let json = serde_json::to_value(Params::default()).unwrap();
        let fields: BTreeSet<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        assert_eq!(names.0, fields);
    }

    #[test]
    fn params_round_trip_bit_exactly() {
        let p = Params {
            teeth_pinion: 31,
            module: 1.0 / 3.0 * 1e-2,
            pressure_angle_deg: 20f64.to_radians().to_degrees(),
            bearings_locked: true,
            stiffness_model: StiffnessModel::Harmonic,
            backlash_model: BacklashModel::TimeVaryingConsistent,
            load_torque: Some(-3.25),
            initial_state: InitialState::Rest,
            event_tol: 1e-300,
            ..Params::default()
        };
        let mut w = Writer::default();
        encode_params(&p, &mut w);
        let mut r = Reader::new(&w.buf);
        let back = decode_params(&mut r).unwrap();
        r.finish().unwrap();
        assert_eq!(back, p);
        assert_eq!(back.module.to_bits(), p.module.to_bits());

        for n in 0..w.buf.len() {
            assert!(
                decode_params(&mut Reader::new(&w.buf[..n])).is_err(),
                "truncated at {n}"
            );
        }
    }

    #[test]
    fn first_difference_names_the_field() {
        let a = Params::default();
        assert_eq!(first_difference(&a, &a.clone()), None);
        let b = Params {
            backlash: 2e-5,
            module: 3e-3,
            ..Params::default()
        };
        assert_eq!(first_difference(&a, &b), Some("module"));
    }

    #[test]
    fn bad_enum_codes_are_rejected() {
        let mut w = Writer::default();
        encode_params(&Params::default(), &mut w);
        // Find the backlash_model code by encoding two params that differ only there.
        let mut w2 = Writer::default();
        encode_params(
            &Params {
                backlash_model: BacklashModel::TimeVarying,
                ..Params::default()
            },
            &mut w2,
        );
        let k = (0..w.buf.len()).find(|&i| w.buf[i] != w2.buf[i]).unwrap();
        let mut bad = w.buf.clone();
        bad[k] = 9;
        let err = decode_params(&mut Reader::new(&bad)).unwrap_err();
        assert!(err.contains("backlash_model"), "{err}");
    }
}
