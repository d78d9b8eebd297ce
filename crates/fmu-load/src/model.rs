//! The Load behind the FMI calls: get/set by value reference, initialisation, one
//! communication step and its part of the serialised FMU state.

use crate::dynamics::{self, Params, State};
use crate::variables::{Vr, info};
use fmi_layer::codec::{Reader, Writer, fnv1a_64};
use fmi_layer::{Context, Failure, Model, ModelInfo};

/// The load: parameters, the input last set and the continuous states.
#[derive(Debug, Clone, PartialEq)]
pub struct Load {
    pub(crate) params: Params,
    /// Torque of the connected shaft on the load T_s (N·m).
    pub(crate) shaft_torque: f64,
    pub(crate) state: State,
}

fn wrong_type(vr: u32, func: &str) -> Failure {
    // The layer checked the type against the table before calling.
    Failure::rejected(format!(
        "{func}: value reference {vr} is not a variable of this type"
    ))
}

impl Load {
    fn params_bytes(&self) -> Writer {
        let p = &self.params;
        let mut w = Writer::default();
        w.u32(p.load_law as u32);
        for x in [
            p.inertia,
            p.initial_angle,
            p.initial_speed,
            p.constant_torque,
            p.linear_coefficient,
            p.quadratic_coefficient,
        ] {
            w.f64(x);
        }
        w
    }

    /// Finishes a set on a copy of the model: checks the parameters and, before
    /// initialisation, moves the states to the (possibly new) initial values, so that the
    /// outputs read in initialisation mode are those of the start.
    fn settle(&mut self, cx: &Context, func: &str) -> Result<(), Failure> {
        self.params
            .check()
            .map_err(|m| Failure::rejected(format!("{func}: {m}")))?;
        if cx.before_init() {
            self.state = State::initial(&self.params);
        }
        Ok(())
    }
}

impl Model for Load {
    fn info() -> &'static ModelInfo {
        info()
    }

    fn new() -> Self {
        let params = Params::default();
        Load {
            params,
            shaft_torque: 0.0,
            state: State::initial(&params),
        }
    }

    fn get_real(&mut self, vr: u32, _cx: &Context) -> Result<f64, Failure> {
        let (p, s, t_s) = (&self.params, &self.state, self.shaft_torque);
        let Some(v) = Vr::from_u32(vr) else {
            return Err(wrong_type(vr, "fmi2GetReal"));
        };
        Ok(match v {
            Vr::LoadLaw => return Err(wrong_type(vr, "fmi2GetReal")),
            Vr::Inertia => p.inertia,
            Vr::InitialAngle => p.initial_angle,
            Vr::InitialSpeed => p.initial_speed,
            Vr::ConstantTorque => p.constant_torque,
            Vr::LinearCoefficient => p.linear_coefficient,
            Vr::QuadraticCoefficient => p.quadratic_coefficient,
            Vr::ShaftTorque => t_s,
            Vr::Angle => s.angle,
            Vr::Speed => s.speed,
            Vr::Acceleration => dynamics::acceleration(p, s.speed, t_s),
            Vr::LoadTorque => dynamics::load_torque(p, s.speed, t_s),
            Vr::Power => dynamics::load_torque(p, s.speed, t_s) * s.speed,
        })
    }

    fn get_integer(&mut self, vr: u32, _cx: &Context) -> Result<i32, Failure> {
        match Vr::from_u32(vr) {
            Some(Vr::LoadLaw) => Ok(self.params.load_law),
            _ => Err(wrong_type(vr, "fmi2GetInteger")),
        }
    }

    fn get_boolean(&mut self, vr: u32, _cx: &Context) -> Result<bool, Failure> {
        Err(wrong_type(vr, "fmi2GetBoolean"))
    }

    fn set_real(&mut self, values: &[(u32, f64)], cx: &Context) -> Result<(), Failure> {
        // Atomic: every value goes into a copy, which replaces the model only when all are
        // taken and the parameters are valid.
        let mut next = self.clone();
        for &(vr, x) in values {
            let p = &mut next.params;
            let slot = match Vr::from_u32(vr) {
                Some(Vr::Inertia) => &mut p.inertia,
                Some(Vr::InitialAngle) => &mut p.initial_angle,
                Some(Vr::InitialSpeed) => &mut p.initial_speed,
                Some(Vr::ConstantTorque) => &mut p.constant_torque,
                Some(Vr::LinearCoefficient) => &mut p.linear_coefficient,
                Some(Vr::QuadraticCoefficient) => &mut p.quadratic_coefficient,
                Some(Vr::ShaftTorque) => &mut next.shaft_torque,
                _ => return Err(wrong_type(vr, "fmi2SetReal")),
            };
            *slot = x;
        }
        next.settle(cx, "fmi2SetReal")?;
        *self = next;
        Ok(())
    }

    fn set_integer(&mut self, values: &[(u32, i32)], cx: &Context) -> Result<(), Failure> {
        let mut next = self.clone();
        for &(vr, x) in values {
            match Vr::from_u32(vr) {
                Some(Vr::LoadLaw) => next.params.load_law = x,
                _ => return Err(wrong_type(vr, "fmi2SetInteger")),
            }
        }
        next.settle(cx, "fmi2SetInteger")?;
        *self = next;
        Ok(())
    }

    fn set_boolean(&mut self, values: &[(u32, bool)], _cx: &Context) -> Result<(), Failure> {
        match values.first() {
            None => Ok(()),
            Some(&(vr, _)) => Err(wrong_type(vr, "fmi2SetBoolean")),
        }
    }

    fn exit_initialization_mode(&mut self, _cx: &Context) -> Result<(), Failure> {
        self.params
            .check()
            .map_err(|m| Failure::rejected(format!("fmi2ExitInitializationMode: {m}")))?;
        self.state = State::initial(&self.params);
        Ok(())
    }

    fn do_step(&mut self, to: f64, cx: &Context) -> Result<(), Failure> {
        // A refused step changes nothing: the master may retry with another input.
        let next = dynamics::advance(&self.params, &self.state, self.shaft_torque, to - cx.time)
            .map_err(|m| {
                Failure::rejected(format!(
                    "fmi2DoStep: {m} with input shaft_torque = {:e}; nothing changed",
                    self.shaft_torque
                ))
            })?;
        self.state = next;
        Ok(())
    }

    fn encode(&self, body: &mut Writer) -> u64 {
        let params = self.params_bytes();
        body.block(&params.buf);
        for x in [self.state.angle, self.state.speed, self.shaft_torque] {
            body.f64(x);
        }
        fnv1a_64(&params.buf)
    }

    fn decode(&self, r: &mut Reader, fingerprint: u64, _cx: &Context) -> Result<Self, String> {
        let block = r.block()?;
        if fnv1a_64(block) != fingerprint {
            return Err("serialised state: parameter fingerprint mismatch".into());
        }
        let mut b = Reader::new(block);
        let load_law = b.u32()? as i32;
        let mut f = [0.0; 6];
        for x in &mut f {
            *x = b.f64()?;
        }
        b.finish()?;
        let [
            inertia,
            initial_angle,
            initial_speed,
            constant_torque,
            linear_coefficient,
            quadratic_coefficient,
        ] = f;
        let (angle, speed, shaft_torque) = (r.f64()?, r.f64()?, r.f64()?);
        Ok(Load {
            params: Params {
                load_law,
                inertia,
                initial_angle,
                initial_speed,
                constant_torque,
                linear_coefficient,
                quadratic_coefficient,
            },
            shaft_torque,
            state: State { angle, speed },
        })
    }

    fn check_restored(
        &self,
        restored: &Self,
        _cx: &Context,
        params_fixed: bool,
    ) -> Result<(), String> {
        restored
            .params
            .check()
            .map_err(|m| format!("serialised state holds an invalid {m}"))?;
        let s = &restored.state;
        if !(s.angle.is_finite() && s.speed.is_finite() && restored.shaft_torque.is_finite()) {
            return Err("serialised state holds non-finite states or inputs".into());
        }
        if params_fixed && restored.params_bytes().buf != self.params_bytes().buf {
            return Err("serialised state was made with other parameters; this instance's parameters are fixed since fmi2ExitInitializationMode: call fmi2Reset first".into());
        }
        Ok(())
    }
}
