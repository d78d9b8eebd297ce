//! The Motor behind the FMI calls: get/set by value reference, initialisation, one
//! communication step and its part of the serialised FMU state.

use crate::dynamics::{self, Inputs, Params, State};
use crate::variables::{Vr, info};
use fmi_layer::codec::{Reader, Writer, fnv1a_64};
use fmi_layer::{Context, Failure, Model, ModelInfo};

/// The motor: parameters, the inputs last set and the continuous states.
#[derive(Debug, Clone, PartialEq)]
pub struct Motor {
    pub(crate) params: Params,
    pub(crate) inputs: Inputs,
    pub(crate) state: State,
}

fn wrong_type(vr: u32, func: &str) -> Failure {
    // The layer checked the type against the table before calling.
    Failure::rejected(format!(
        "{func}: value reference {vr} is not a variable of this type"
    ))
}

impl Motor {
    fn params_bytes(&self) -> Writer {
        let p = &self.params;
        let mut w = Writer::default();
        w.u32(p.torque_law as u32);
        for x in [
            p.inertia,
            p.initial_angle,
            p.initial_speed,
            p.initial_current,
            p.droop_gain,
            p.torque_limit,
            p.resistance,
            p.inductance,
            p.torque_constant,
            p.back_emf_constant,
        ] {
            w.f64(x);
        }
        w
    }
}

impl Model for Motor {
    fn info() -> &'static ModelInfo {
        info()
    }

    fn new() -> Self {
        let params = Params::default();
        Motor {
            params,
            inputs: Inputs::default(),
            state: State::initial(&params),
        }
    }

    fn get_real(&mut self, vr: u32, _cx: &Context) -> Result<f64, Failure> {
        let (p, s, u) = (&self.params, &self.state, &self.inputs);
        let Some(v) = Vr::from_u32(vr) else {
            return Err(wrong_type(vr, "fmi2GetReal"));
        };
        Ok(match v {
            Vr::TorqueLaw => return Err(wrong_type(vr, "fmi2GetReal")),
            Vr::Inertia => p.inertia,
            Vr::InitialAngle => p.initial_angle,
            Vr::InitialSpeed => p.initial_speed,
            Vr::InitialCurrent => p.initial_current,
            Vr::DroopGain => p.droop_gain,
            Vr::TorqueLimit => p.torque_limit,
            Vr::Resistance => p.resistance,
            Vr::Inductance => p.inductance,
            Vr::TorqueConstant => p.torque_constant,
            Vr::BackEmfConstant => p.back_emf_constant,
            Vr::SpeedSetpoint => u.speed_setpoint,
            Vr::Voltage => u.voltage,
            Vr::ShaftTorque => u.shaft_torque,
            Vr::Angle => s.angle,
            Vr::Speed => s.speed,
            Vr::Acceleration => dynamics::acceleration(p, s, u),
            Vr::MotorTorque => dynamics::motor_torque(p, s, u),
            Vr::Power => dynamics::motor_torque(p, s, u) * s.speed,
            Vr::Current => dynamics::current(p, s, u),
        })
    }

    fn get_integer(&mut self, vr: u32, _cx: &Context) -> Result<i32, Failure> {
        match Vr::from_u32(vr) {
            Some(Vr::TorqueLaw) => Ok(self.params.torque_law),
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
            let u = &mut next.inputs;
            let slot = match Vr::from_u32(vr) {
                Some(Vr::Inertia) => &mut p.inertia,
                Some(Vr::InitialAngle) => &mut p.initial_angle,
                Some(Vr::InitialSpeed) => &mut p.initial_speed,
                Some(Vr::InitialCurrent) => &mut p.initial_current,
                Some(Vr::DroopGain) => &mut p.droop_gain,
                Some(Vr::TorqueLimit) => &mut p.torque_limit,
                Some(Vr::Resistance) => &mut p.resistance,
                Some(Vr::Inductance) => &mut p.inductance,
                Some(Vr::TorqueConstant) => &mut p.torque_constant,
                Some(Vr::BackEmfConstant) => &mut p.back_emf_constant,
                Some(Vr::SpeedSetpoint) => &mut u.speed_setpoint,
                Some(Vr::Voltage) => &mut u.voltage,
                Some(Vr::ShaftTorque) => &mut u.shaft_torque,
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
                Some(Vr::TorqueLaw) => next.params.torque_law = x,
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
        let next = dynamics::advance(&self.params, &self.state, &self.inputs, to - cx.time);
        if !next.is_finite() {
            // A rejected step changes nothing: the master may retry with other inputs.
            let u = &self.inputs;
            return Err(Failure::rejected(format!(
                "fmi2DoStep: the state would leave the finite range over this step (inputs speed_setpoint = {:e}, voltage = {:e}, shaft_torque = {:e}); nothing changed",
                u.speed_setpoint, u.voltage, u.shaft_torque
            )));
        }
        self.state = next;
        Ok(())
    }

    fn encode(&self, body: &mut Writer) -> u64 {
        let params = self.params_bytes();
        body.block(&params.buf);
        let (s, u) = (&self.state, &self.inputs);
        for x in [
            s.angle,
            s.speed,
            s.current,
            u.speed_setpoint,
            u.voltage,
            u.shaft_torque,
        ] {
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
        let torque_law = b.u32()? as i32;
        let mut f = [0.0; 10];
        for x in &mut f {
            *x = b.f64()?;
        }
        b.finish()?;
        let [
            inertia,
            initial_angle,
            initial_speed,
            initial_current,
            droop_gain,
            torque_limit,
            resistance,
            inductance,
            torque_constant,
            back_emf_constant,
        ] = f;
        let mut v = [0.0; 6];
        for x in &mut v {
            *x = r.f64()?;
        }
        let [angle, speed, current, speed_setpoint, voltage, shaft_torque] = v;
        Ok(Motor {
            params: Params {
                torque_law,
                inertia,
                initial_angle,
                initial_speed,
                initial_current,
                droop_gain,
                torque_limit,
                resistance,
                inductance,
                torque_constant,
                back_emf_constant,
            },
            inputs: Inputs {
                speed_setpoint,
                voltage,
                shaft_torque,
            },
            state: State {
                angle,
                speed,
                current,
            },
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
        let u = &restored.inputs;
        if !(restored.state.is_finite()
            && u.speed_setpoint.is_finite()
            && u.voltage.is_finite()
            && u.shaft_torque.is_finite())
        {
            return Err("serialised state holds non-finite states or inputs".into());
        }
        if !restored.params.current_is_state() && restored.state.current != 0.0 {
            return Err(
                "serialised state holds a current, but the current is no state of its parameters"
                    .into(),
            );
        }
        if params_fixed && restored.params_bytes().buf != self.params_bytes().buf {
            return Err("serialised state was made with other parameters; this instance's parameters are fixed since fmi2ExitInitializationMode: call fmi2Reset first".into());
        }
        Ok(())
    }
}

impl Motor {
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
