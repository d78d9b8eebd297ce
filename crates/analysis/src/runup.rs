//! Run-up and run-down through resonance on the torque-driven model: a motor whose
//! torque–speed law is a linear droop about a speed set-point that ramps up and back down,
//! driving the pinion against a constant load torque. The speed is an output of the
//! simulation, so the jump into contact loss, and its hysteresis on the way down, show in
//! the transient as they would on a test rig; and the DTE's spectrum against the speed (a
//! Campbell diagram) shows the mesh orders and the resonance they cross.
//!
//! The motor law is evaluated once per control interval `dt` and held over it (as a
//! drive's controller would, and as a co-simulation master holds an input):
//!
//! ```text
//! T_p = T_0 + k_d (Ω_set(t) − ω̄_p),    ω̄_p = (θ_p(t) − θ_p(t − dt)) / dt
//! ```
//!
//! with ω̄_p the pinion's mean speed over the last interval (the motor feels the shaft's
//! rotation, not the mesh vibration within an interval), T_0 the drive torque of the
//! parameters and the load torque the parameters' (balanced by default), so that at a
//! steady set-point the mesh carries T_0 on average.

use gearpair_core::{DriveMode, Params, SimError, Simulator, rad_s_to_rpm};

/// What the run-up does; speeds in rad/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunUpPlan {
    /// Set-point at the start and at the end.
    pub speed_low: f64,
    /// Set-point at the top of the ramp.
    pub speed_high: f64,
    /// Duration of the ramp up and of the ramp down, each (s).
    pub ramp_time: f64,
    /// Dwell at the top between the ramps (s).
    pub dwell: f64,
    /// Control interval and sampling step (s).
    pub dt: f64,
    /// Droop k_d of the motor law (N·m·s/rad); `None`: 100 rad/s × the pair's rigid-body
    /// inertia I_p + I_g (r_bp / r_bg)², a speed loop of 100 rad/s bandwidth.
    pub droop: Option<f64>,
}

/// One sample per control interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunUpSample {
    pub time: f64,
    /// Speed set-point Ω_set (rad/s).
    pub speed_setpoint: f64,
    /// Pinion speed at the sample (rad/s).
    pub pinion_speed: f64,
    /// Mean pinion speed over the last interval (rad/s).
    pub pinion_speed_mean: f64,
    /// Drive torque applied over the next interval (N·m).
    pub drive_torque: f64,
    pub dte: f64,
    pub mesh_force: f64,
    /// Contact code 1 / 0 / −1.
    pub contact: i32,
    pub contact_losses: u64,
    /// +1 on the ramp up (and the dwell), −1 on the ramp down.
    pub direction: i8,
}

/// The result: the samples and the droop used.
#[derive(Debug, Clone, PartialEq)]
pub struct RunUp {
    pub samples: Vec<RunUpSample>,
    pub droop: f64,
    /// Teeth of the pinion (mesh orders of the Campbell diagram).
    pub teeth_pinion: u32,
}

/// Why a run-up cannot be done.
#[derive(Debug, thiserror::Error)]
pub enum RunUpError {
    #[error("{0}")]
    Params(#[from] gearpair_core::ParamError),
    #[error("`{name}` = {value} is invalid: {reason}")]
    Plan {
        name: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error("the simulation failed at t = {time} s: {error}")]
    Simulation { time: f64, error: SimError },
    #[error("the motor law gave an invalid drive torque at t = {time} s: {error}")]
    Input {
        time: f64,
        error: gearpair_core::InputError,
    },
}

impl RunUpPlan {
    fn check(&self) -> Result<(), RunUpError> {
        let bad = |name, value, reason| {
            Err(RunUpError::Plan {
                name,
                value,
                reason,
            })
        };
        if !(self.speed_low.is_finite() && self.speed_low >= 0.0) {
            return bad("speed_low", self.speed_low, "must be finite and >= 0");
        }
        if !(self.speed_high.is_finite() && self.speed_high > self.speed_low) {
            return bad(
                "speed_high",
                self.speed_high,
                "must be finite and above the low speed",
            );
        }
        if !(self.ramp_time.is_finite() && self.ramp_time > 0.0) {
            return bad("ramp_time", self.ramp_time, "must be finite and > 0");
        }
        if !(self.dwell.is_finite() && self.dwell >= 0.0) {
            return bad("dwell", self.dwell, "must be finite and >= 0");
        }
        if !(self.dt.is_finite() && self.dt > 0.0 && self.dt <= 0.01 * self.ramp_time) {
            return bad(
                "dt",
                self.dt,
                "must be > 0 and at most 1/100 of the ramp time",
            );
        }
        if let Some(k) = self.droop
            && !(k.is_finite() && k > 0.0)
        {
            return bad("droop", k, "must be finite and > 0");
        }
        Ok(())
    }

    /// Total duration (s).
    pub fn duration(&self) -> f64 {
        2.0 * self.ramp_time + self.dwell
    }

    /// Set-point at time t and the direction of the ramp.
    pub fn setpoint(&self, t: f64) -> (f64, i8) {
        let span = self.speed_high - self.speed_low;
        if t <= self.ramp_time {
            (self.speed_low + span * t / self.ramp_time, 1)
        } else if t <= self.ramp_time + self.dwell {
            (self.speed_high, 1)
        } else {
            let down = ((t - self.ramp_time - self.dwell) / self.ramp_time).min(1.0);
            (self.speed_high - span * down, -1)
        }
    }
}

/// Runs the plan on the torque-driven model of `params` (its `drive_mode` is set to
/// torque; the pinion starts at the low set-point, in static equilibrium unless the
/// parameters ask otherwise). `progress` gets the fraction done now and then.
pub fn run_up(
    params: &Params,
    plan: &RunUpPlan,
    mut progress: impl FnMut(f64),
) -> Result<RunUp, RunUpError> {
    plan.check()?;
    let mut p = params.clone();
    p.design.drive_mode = DriveMode::Torque;
    p.operating_point.pinion_speed = plan.speed_low;
    let mut sim = Simulator::new(p.clone())?;
    // The run's length is the user's choice: no per-call work limit.
    sim.set_max_steps_per_call(None);
    let m = sim.model();
    let ratio = m.geom.r_bp / m.geom.r_bg;
    let rigid_inertia = m.inertia_p + m.inertia_g * ratio * ratio;
    let droop = plan.droop.unwrap_or(100.0 * rigid_inertia);
    let base_torque = p.operating_point.drive_torque;
    let load = sim.inputs().load_torque;
    let steps = (plan.duration() / plan.dt).round() as usize;
    let mut samples = Vec::with_capacity(steps + 1);
    let mut previous_angle = sim.outputs().pinion_shaft_angle;
    let mut mean_speed = plan.speed_low;
    for i in 0..=steps {
        let t = i as f64 * plan.dt;
        if i > 0 {
            sim.advance_to(t)
                .map_err(|error| RunUpError::Simulation { time: t, error })?;
        }
        let o = sim.outputs();
        if i > 0 {
            mean_speed = (o.pinion_shaft_angle - previous_angle) / plan.dt;
        }
        previous_angle = o.pinion_shaft_angle;
        let (setpoint, direction) = plan.setpoint(t);
        let torque = base_torque + droop * (setpoint - mean_speed);
        sim.set_inputs(plan.speed_low, torque, load)
            .map_err(|error| RunUpError::Input { time: t, error })?;
        samples.push(RunUpSample {
            time: t,
            speed_setpoint: setpoint,
            pinion_speed: o.pinion_shaft_speed,
            pinion_speed_mean: mean_speed,
            drive_torque: torque,
            dte: o.dte,
            mesh_force: o.mesh_force,
            contact: o.contact.code(),
            contact_losses: o.contact_losses,
            direction,
        });
        if i % 1000 == 0 {
            progress(i as f64 / steps.max(1) as f64);
        }
    }
    progress(1.0);
    Ok(RunUp {
        samples,
        droop,
        teeth_pinion: p.design.teeth_pinion,
    })
}

impl RunUp {
    /// The mean speed (rad/s) at the first contact loss of the ramp in `direction` (+1 up,
    /// −1 down) after which the teeth keep separating — at least `persist` losses within
    /// the following `window` samples — or `None` if the ramp never loses contact so. On
    /// the way down, the speed at which the separations *stop* is the interesting one: see
    /// [`RunUp::last_loss_speed`].
    pub fn first_loss_speed(&self, direction: i8, window: usize, persist: u64) -> Option<f64> {
        let s = &self.samples;
        (1..s.len())
            .filter(|&i| s[i].direction == direction)
            .find(|&i| {
                s[i].contact_losses > s[i - 1].contact_losses && {
                    let end = (i + window).min(s.len() - 1);
                    s[end].contact_losses - s[i - 1].contact_losses >= persist
                }
            })
            .map(|i| s[i].pinion_speed_mean)
    }

    /// The mean speed (rad/s) at the last contact loss of the ramp in `direction`.
    pub fn last_loss_speed(&self, direction: i8) -> Option<f64> {
        let s = &self.samples;
        (1..s.len())
            .rev()
            .filter(|&i| s[i].direction == direction)
            .find(|&i| s[i].contact_losses > s[i - 1].contact_losses)
            .map(|i| s[i].pinion_speed_mean)
    }

    /// The DTE's amplitude spectrum over windows of `window` samples (hop `window / 2`),
    /// for a Campbell diagram: per window the mean pinion speed (rpm), the direction, and
    /// the amplitudes at the frequencies `k / (window dt)`.
    pub fn campbell(&self, window: usize) -> Result<Campbell, crate::AnalysisError> {
        let s = &self.samples;
        if window < 16 || s.len() < window {
            return Err(crate::AnalysisError::TooShort {
                got: s.len(),
                needed: window.max(16),
            });
        }
        let dt = s[1].time - s[0].time;
        let mut columns = Vec::new();
        let mut start = 0;
        let mut frequencies = Vec::new();
        while start + window <= s.len() {
            let part = &s[start..start + window];
            let dte: Vec<f64> = part.iter().map(|x| x.dte).collect();
            let spectrum = crate::amplitude_spectrum(&dte, dt)?;
            let speed = part.iter().map(|x| x.pinion_speed_mean).sum::<f64>() / window as f64;
            frequencies = spectrum.frequencies;
            columns.push(CampbellColumn {
                speed_rpm: rad_s_to_rpm(speed),
                direction: part[window / 2].direction,
                amplitudes: spectrum.amplitudes,
            });
            start += window / 2;
        }
        Ok(Campbell {
            frequencies,
            columns,
            teeth_pinion: self.teeth_pinion,
        })
    }
}

/// DTE spectra against speed.
#[derive(Debug, Clone, PartialEq)]
pub struct Campbell {
    /// Frequencies of the rows (Hz).
    pub frequencies: Vec<f64>,
    pub columns: Vec<CampbellColumn>,
    pub teeth_pinion: u32,
}

/// One window of a [`Campbell`] diagram.
#[derive(Debug, Clone, PartialEq)]
pub struct CampbellColumn {
    pub speed_rpm: f64,
    pub direction: i8,
    /// DTE amplitude (m) at each frequency.
    pub amplitudes: Vec<f64>,
}

impl Campbell {
    /// Frequency (Hz) of mesh order `k` (k z_p per revolution) at `speed_rpm`.
    pub fn order_frequency(&self, k: f64, speed_rpm: f64) -> f64 {
        k * self.teeth_pinion as f64 * speed_rpm / 60.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gearpair_core::rpm_to_rad_s;

    fn plan() -> RunUpPlan {
        RunUpPlan {
            speed_low: rpm_to_rad_s(1000.0),
            speed_high: rpm_to_rad_s(1500.0),
            ramp_time: 0.2,
            dwell: 0.0,
            dt: 1e-4,
            droop: None,
        }
    }

    #[test]
    fn the_speed_follows_the_set_point_and_the_spectrum_the_mesh_order() {
        let run = run_up(&Params::default(), &plan(), |_| {}).unwrap();
        // The droop motor holds the speed near the ramp: the lag of a first-order loop
        // of 100 rad/s on a ramp is (ramp rate) / 100 rad/s.
        let rate = (plan().speed_high - plan().speed_low) / plan().ramp_time;
        for s in run.samples.iter().filter(|s| s.time > 0.05) {
            assert!(
                (s.pinion_speed_mean - s.speed_setpoint).abs() < 0.05 * s.speed_setpoint,
                "t = {}: {} vs {}",
                s.time,
                s.pinion_speed_mean,
                s.speed_setpoint
            );
        }
        let mid = &run.samples[run.samples.len() / 4];
        let lag = mid.speed_setpoint - mid.pinion_speed_mean;
        assert!(
            (lag - rate / 100.0).abs() < 0.3 * rate / 100.0,
            "lag {lag} rad/s, first-order loop {}",
            rate / 100.0
        );
        // The DTE's strongest line is the mesh frequency z_p n / 60.
        let campbell = run.campbell(256).unwrap();
        for c in &campbell.columns {
            let peak = c
                .amplitudes
                .iter()
                .enumerate()
                .skip(1)
                .max_by(|a, b| a.1.total_cmp(b.1))
                .unwrap()
                .0;
            let f = campbell.frequencies[peak];
            let mesh = campbell.order_frequency(1.0, c.speed_rpm);
            let df = campbell.frequencies[1];
            assert!((f - mesh).abs() <= 1.5 * df, "{f} Hz vs mesh {mesh} Hz");
        }
    }

    #[test]
    fn bad_plans_are_refused_by_name() {
        for (plan, name) in [
            (
                RunUpPlan {
                    speed_high: 0.0,
                    ..plan()
                },
                "speed_high",
            ),
            (
                RunUpPlan {
                    ramp_time: f64::NAN,
                    ..plan()
                },
                "ramp_time",
            ),
            (RunUpPlan { dt: 0.1, ..plan() }, "dt"),
            (
                RunUpPlan {
                    droop: Some(-1.0),
                    ..plan()
                },
                "droop",
            ),
            (
                RunUpPlan {
                    speed_low: -1.0,
                    ..plan()
                },
                "speed_low",
            ),
        ] {
            let err = run_up(&Params::default(), &plan, |_| {}).unwrap_err();
            assert!(err.to_string().contains(name), "{err}");
        }
    }
}
