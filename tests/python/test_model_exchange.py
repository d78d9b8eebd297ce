"""Model Exchange of SpurGearPair.fmu against its Co-Simulation, and the directional
derivatives of both interfaces against central differences.

The two interfaces integrate the same equations with different integrators (fmpy's CVode
with the FMU's event indicators; the core's Dormand-Prince with its own event location), so
what they share is the model, not the code path: agreement in DTE and in the located
contact-switch times is a check of the Model Exchange equations, events and discrete-state
updates."""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

from fmu_support import FMI2_ERROR, LOG, MODEL_IDENTIFIER, R_BP, Z_P

RPM = math.pi / 30
B0 = 1e-4  # backlash_nominal start value (m)
STATES = ["x_p", "y_p", "theta_p", "x_g", "y_g", "theta_g",
          "vx_p", "vy_p", "omega_p", "vx_g", "vy_g", "omega_g",
          "mesh_phase", "work_torques", "energy_dissipated"]
DERIVATIVES = ["vx_p", "vy_p", "omega_p", "vx_g", "vy_g", "omega_g",
               "ax_p", "ay_p", "alpha_p", "ax_g", "ay_g", "alpha_g",
               "mesh_phase_rate", "power_torques", "power_dissipated"]
INPUT_NAMES = ["pinion_speed", "drive_torque", "load_torque"]
# 4000 rpm lies in the separation band of the first mode: the teeth lose contact tens of
# times per 0.02 s (asserted).
CONTACT_LOSS = {"pinion_speed": 4000 * RPM}


def simulate(fmu_path, fmi_type, stop, start_values=None, output=("dte", "contact", "contact_losses"),
             rtol=1e-10, **kwargs):
    from fmpy import simulate_fmu

    extra = {"solver": "CVode", "relative_tolerance": rtol} if fmi_type == "ModelExchange" else {}
    return simulate_fmu(fmu_path, fmi_type=fmi_type, stop_time=stop, output_interval=1e-4,
                        start_values=start_values or {}, output=list(output), **extra, **kwargs)


def on_grid(me, cs):
    """The Model Exchange rows at the Co-Simulation output times (fmpy adds a row before and
    after every event; the output grid rows are the last of each time)."""
    t = np.round(me["time"], 12)
    grid = np.round(cs["time"], 12)
    last = np.r_[t[1:] != t[:-1], True]
    rows = me[last & np.isin(t, grid)]
    assert len(rows) == len(cs), (len(rows), len(cs))
    return rows


def me_switch_times(me):
    """(time, from, to) of the contact switches fmpy's CVode located: rows of equal time
    around an event, with the contact mode before and after the event update."""
    t, c = me["time"], me["contact"]
    return [(t[i], int(c[i - 1]), int(c[i])) for i in range(1, len(t))
            if t[i] == t[i - 1] and c[i] != c[i - 1]]


def test_both_interfaces_are_described(model_description):
    md = model_description
    assert md.modelExchange is not None and md.coSimulation is not None
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == MODEL_IDENTIFIER
    assert md.modelExchange.providesDirectionalDerivative
    assert md.coSimulation.providesDirectionalDerivative
    assert md.numberOfEventIndicators == 3
    # The state vector's order is that of ModelStructure/Derivatives.
    assert [d.variable.name for d in md.derivatives] == DERIVATIVES
    assert [d.variable.derivative.name for d in md.derivatives] == STATES
    deps = {d.variable.name: {v.name for v in d.dependencies} for d in md.derivatives}
    assert deps["mesh_phase_rate"] == {"pinion_speed"}
    assert deps["alpha_p"] >= {"drive_torque", "mesh_phase", "pinion_speed", "theta_p"}
    assert "drive_torque" not in deps["ax_p"]


def test_model_exchange_agrees_with_co_simulation_in_steady_mesh(fmu_path):
    me = simulate(fmu_path, "ModelExchange", 0.1)
    cs = simulate(fmu_path, "CoSimulation", 0.1)
    rows = on_grid(me, cs)
    diff = np.max(np.abs(rows["dte"] - cs["dte"]))
    assert diff < 1e-3 * B0, f"max |DTE_ME - DTE_CS| = {diff:.3e} m"
    assert np.all(cs["contact"] == 1) and np.all(me["contact"] == 1)
    # Only zone events happened: two per mesh period (the double/single-contact boundaries).
    events = np.count_nonzero(me["time"][1:] == me["time"][:-1])
    periods = 0.1 * 1500 / 60 * Z_P
    assert abs(events - 2 * periods) <= 2, (events, periods)


def cs_switch_times(fmu_dir, model_description, start_values, windows):
    """The core's located switch times: for each window (t0, t1) that contains one switch,
    bisect the contact output of a Co-Simulation instance, restoring its FMU state before each
    trial step. Results do not depend on where the steps end (the core's invariant), so the
    output at t says which side of the core's switch time t lies on."""
    from fmpy.fmi2 import FMU2Slave

    fmu = FMU2Slave(guid=model_description.guid, unzipDirectory=fmu_dir,
                    modelIdentifier=MODEL_IDENTIFIER, instanceName="cs_switches")
    fmu.instantiate(callbacks=LOG.callbacks())
    vrs = {v.name: v.valueReference for v in model_description.modelVariables}
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    for name, value in start_values.items():
        fmu.setReal([vrs[name]], [value])
    fmu.exitInitializationMode()
    contact = lambda: fmu.getInteger([vrs["contact"]])[0]  # noqa: E731
    now, found = 0.0, []
    try:
        for t0, t1 in windows:
            fmu.doStep(now, t0 - now)
            now = t0
            before = contact()
            state = fmu.getFMUstate()
            lo, hi = t0, t1
            while hi - lo > 1e-13:
                mid = 0.5 * (lo + hi)
                fmu.setFMUstate(state)
                fmu.doStep(t0, mid - t0)
                (lo, hi) = (mid, hi) if contact() == before else (lo, mid)
            fmu.setFMUstate(state)
            fmu.doStep(t0, hi - t0)
            found.append((hi, before, contact()))
            fmu.setFMUstate(state)
            fmu.freeFMUstate(state)
    finally:
        fmu.terminate()
        fmu.freeInstance()
    return found


def test_model_exchange_agrees_with_co_simulation_through_contact_loss(fmu_path, fmu_dir, model_description):
    stop = 0.1
    me = simulate(fmu_path, "ModelExchange", stop, CONTACT_LOSS)
    cs = simulate(fmu_path, "CoSimulation", stop, CONTACT_LOSS)
    rows = on_grid(me, cs)
    diff = np.max(np.abs(rows["dte"] - cs["dte"]))
    assert diff < 1e-3 * B0, f"max |DTE_ME - DTE_CS| = {diff:.3e} m"
    assert cs["contact_losses"][-1] > 50, "the scenario must lose contact often"
    assert me["contact_losses"][-1] == cs["contact_losses"][-1]

    # The switch times of the first 20 ms: each ME switch against the core's, found by
    # bisection in a window of ±2 µs around it (switches are ≥ 4 µs apart here). Both
    # integrators at tight tolerances (the core's defaults place the switches within ~3e-8 s),
    # so that what is compared is the model and the event location, not the error control.
    switches = [s for s in me_switch_times(me) if s[0] < 0.02]
    assert len(switches) >= 30, len(switches)
    gaps = np.diff([s[0] for s in switches])
    assert gaps.min() > 4e-6, gaps.min()
    tight = {**CONTACT_LOSS, "rel_tol": 1e-10, "abs_tol": 1e-14}
    core = cs_switch_times(fmu_dir, model_description, tight,
                           [(t - 2e-6, t + 2e-6) for t, _, _ in switches])
    worst = 0.0
    for (t_me, a, b), (t_cs, c, d) in zip(switches, core):
        assert (a, b) == (c, d), f"switch at {t_me}: ME {a}->{b}, CS {c}->{d}"
        worst = max(worst, abs(t_me - t_cs))
    assert worst < 1e-9, f"largest difference of the switch times {worst:.3e} s"


def ramp_input(t_end=0.05, n=501):
    t = np.linspace(0.0, t_end, n)
    speed = (1500 + 500 * t / t_end) * RPM
    return np.array(list(zip(t, speed)), dtype=[("time", np.float64), ("pinion_speed", np.float64)])


def test_a_speed_ramp_input_works_in_both(fmu_path):
    """pinion_speed ramps 1500 -> 2000 rpm: the phase rate follows the input in both
    interfaces, and the two agree in DTE to the difference of their input signals (fmpy
    interpolates the input for Model Exchange, holds it over each step in Co-Simulation).
    CVode at 1e-8: fmpy applies the input once per output interval, and at 1e-10 the restarts
    at those small jumps exceed CVode's 500 steps per interval."""
    stop = 0.05
    ramp = ramp_input(stop)
    out = ("dte", "contact", "mesh_phase_rate", "mesh_phase")
    me = simulate(fmu_path, "ModelExchange", stop, input=ramp, output=out, rtol=1e-8)
    cs = simulate(fmu_path, "CoSimulation", stop, input=ramp, output=out)
    rows = on_grid(me, cs)
    for res in (rows, cs):
        expected = Z_P * np.interp(res["time"], ramp["time"], ramp["pinion_speed"]) / (2 * math.pi)
        assert np.max(np.abs(res["mesh_phase_rate"] - expected)) < 1e-3 * expected.max()
        assert res["mesh_phase"].min() >= 0.0 and res["mesh_phase"].max() <= 1.0
    assert rows["mesh_phase_rate"][-1] > 1.3 * rows["mesh_phase_rate"][0]
    diff = np.max(np.abs(rows["dte"] - cs["dte"]))
    assert diff < 1e-2 * B0, f"max |DTE_ME - DTE_CS| = {diff:.3e} m"


# ---------------------------------------------------------------------------------------------
# A small Model Exchange driver on fmpy's FMU2Model.


class Model:
    def __init__(self, fmu_dir, md, name, start_values=None):
        from fmpy.fmi2 import FMU2Model

        self.md = md
        self.name = name
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Model(guid=md.guid, unzipDirectory=fmu_dir, modelIdentifier=MODEL_IDENTIFIER,
                             instanceName=name)
        self.fmu.instantiate(callbacks=LOG.callbacks())
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for k, v in (start_values or {}).items():
            if isinstance(v, int):
                self.fmu.setInteger([self.vr[k]], [v])
            else:
                self.fmu.setReal([self.vr[k]], [v])
        self.fmu.exitInitializationMode()
        self.fmu.newDiscreteStates()
        self.fmu.enterContinuousTimeMode()

    def states(self):
        x = (ctypes.c_double * 15)()
        self.fmu.getContinuousStates(x, 15)
        return np.array(x)

    def set_states(self, x):
        self.fmu.setContinuousStates((ctypes.c_double * 15)(*x), 15)

    def nominals(self):
        x = (ctypes.c_double * 15)()
        self.fmu.getNominalsOfContinuousStates(x, 15)
        return np.array(x)

    def settle(self):
        """Event mode and back: the discrete states follow the continuous ones."""
        self.fmu.enterEventMode()
        self.fmu.newDiscreteStates()
        self.fmu.enterContinuousTimeMode()

    def derivatives(self):
        dx = (ctypes.c_double * 15)()
        self.fmu.getDerivatives(dx, 15)
        return np.array(dx)

    def errors(self):
        return LOG.messages(self.name, min_status=FMI2_ERROR)

    def free(self):
        self.fmu.freeInstance()


@pytest.fixture
def model_factory(fmu_dir, model_description):
    made = []

    def make(name, start_values=None):
        m = Model(fmu_dir, model_description, name, start_values)
        made.append(m)
        return m

    yield make
    for m in made:
        m.free()


def check_columns(analytic, fd, what):
    """Each column (one known) agrees to 1e-6 relative to its largest entry."""
    scale = np.maximum(np.max(np.abs(fd), axis=0), 1e-300)
    rel = np.max(np.abs(analytic - fd), axis=0) / scale
    assert np.all(rel < 1e-6), f"{what}: worst column error {rel.max():.2e} (column {int(np.argmax(rel))})"


@pytest.mark.parametrize("scenario", ["drive_contact", "separated", "time_varying_backlash",
                                      "consistent_backlash"])
def test_model_exchange_directional_derivatives_equal_central_differences(model_factory, scenario):
    start = {"time_varying_backlash": {"backlash_model": 1},
             "consistent_backlash": {"backlash_model": 2}}.get(scenario, {})
    m = model_factory(f"dd_{scenario}", start)
    m.fmu.setTime(1e-3)
    x = m.states()
    # Inside a stiffness zone (the double-contact zone is [0, 0.6) at the defaults), with
    # some velocity in every component.
    x[12] = 0.5  # sin 2πφ = 0: the transmission error is as at φ = 0
    x[6:12] += 1e-3 * m.nominals()[6:12] * np.arange(1, 7)
    if scenario == "separated":
        # Pull the pinion back inside the backlash (δ ≈ 0): the mesh force vanishes, the
        # bearings and the inputs remain.
        x[2] -= 1.5 * B0 / R_BP
    m.set_states(x)
    m.settle()
    assert m.fmu.getInteger([m.vr["contact"]])[0] == (0 if scenario == "separated" else 1)
    unknowns = DERIVATIVES + ["mesh_force", "pinion_shaft_acceleration", "gear_mesh_torque", "dte", "backlash"]
    knowns = STATES[:13] + INPUT_NAMES
    analytic = np.array([m.fmu.getDirectionalDerivative([m.vr[u] for u in unknowns], [m.vr[k]], [1.0])
                         for k in knowns]).T
    nominal = np.maximum(np.abs(x), m.nominals())[:13]
    fd = np.zeros_like(analytic)
    inputs = np.array(m.fmu.getReal([m.vr[n] for n in INPUT_NAMES]))

    def values():
        return np.concatenate([m.derivatives(),
                               m.fmu.getReal([m.vr[u] for u in unknowns[15:]])])

    for j, k in enumerate(knowns):
        if j < 13:
            h = 1e-5 * nominal[j]
            xs = [x.copy(), x.copy()]
            xs[0][j] += h
            xs[1][j] -= h
            plus_minus = []
            for xi in xs:
                m.set_states(xi)
                plus_minus.append(values())
            m.set_states(x)
        else:
            i = j - 13
            h = 1e-6 * max(abs(inputs[i]), 1.0)
            plus_minus = []
            for sign in (1, -1):
                m.fmu.setReal([m.vr[k]], [inputs[i] + sign * h])
                plus_minus.append(values())
            m.fmu.setReal([m.vr[k]], [inputs[i]])
        fd[:, j] = (plus_minus[0] - plus_minus[1]) / (2 * h)
    check_columns(analytic, fd, f"Model Exchange, {scenario}")


def test_co_simulation_directional_derivatives_equal_central_differences(slave_factory):
    """FMI 2.0 Co-Simulation: outputs with respect to inputs at the current communication
    point (states held): set an input, read the outputs, no step."""
    s = slave_factory(instance_name="dd_cs")
    s.initialize(**CONTACT_LOSS)
    for _ in range(37):
        s.step(1e-4)
    unknowns = ["mesh_force", "torque_reaction", "pinion_mesh_torque", "gear_mesh_torque",
                "pinion_shaft_acceleration", "gear_shaft_acceleration", "pinion_shaft_speed",
                "gear_shaft_speed", "ax_p", "alpha_g", "mesh_phase_rate", "power_torques", "x_p"]
    vr = [s.vr(u) for u in unknowns]
    inputs = np.array(s.fmu.getReal([s.vr(n) for n in INPUT_NAMES]))
    analytic = np.array([s.fmu.getDirectionalDerivative(vr, [s.vr(k)], [1.0]) for k in INPUT_NAMES]).T
    fd = np.zeros_like(analytic)
    for j, k in enumerate(INPUT_NAMES):
        h = 1e-6 * max(abs(inputs[j]), 1.0)
        pm = []
        for sign in (1, -1):
            s.fmu.setReal([s.vr(k)], [inputs[j] + sign * h])
            pm.append(np.array(s.fmu.getReal(vr)))
        s.fmu.setReal([s.vr(k)], [inputs[j]])
        fd[:, j] = (pm[0] - pm[1]) / (2 * h)
    check_columns(analytic, fd, "Co-Simulation")
    assert analytic[unknowns.index("x_p")].tolist() == [0.0, 0.0, 0.0], "a state does not jump"
    assert analytic[unknowns.index("pinion_shaft_speed"), 0] == 1.0


def test_bad_calls_are_errors_with_a_message(model_factory, fmu_dir, model_description):
    from fmpy.fmi2 import FMU2Model
    from fmpy.fmi1 import FMICallException

    # Wrong order: continuous-time calls before initialisation.
    fmu = FMU2Model(guid=model_description.guid, unzipDirectory=fmu_dir,
                    modelIdentifier=MODEL_IDENTIFIER, instanceName="bad_order")
    fmu.instantiate(callbacks=LOG.callbacks())
    x = (ctypes.c_double * 15)()
    with pytest.raises(FMICallException):
        fmu.getDerivatives(x, 15)
    with pytest.raises(FMICallException):
        fmu.enterContinuousTimeMode()
    assert any("Illegal call sequence" in msg for msg in LOG.messages("bad_order", FMI2_ERROR))
    fmu.freeInstance()

    m = model_factory("bad_args")
    x0 = m.states()
    # Wrong nx and ni.
    with pytest.raises(FMICallException):
        m.fmu.getDerivatives((ctypes.c_double * 14)(), 14)
    with pytest.raises(FMICallException):
        m.fmu.getEventIndicators((ctypes.c_double * 2)(), 2)
    assert any("nx = 14" in e for e in m.errors()), m.errors()
    assert any("ni = 2" in e for e in m.errors()), m.errors()
    # A NaN state is refused and changes nothing.
    bad = x0.copy()
    bad[3] = float("nan")
    with pytest.raises(FMICallException):
        m.set_states(bad)
    assert any("x[3] (`x_g`)" in e for e in m.errors()), m.errors()
    assert np.array_equal(m.states(), x0)
    # Co-Simulation's step on a Model Exchange instance.
    do_step = m.fmu.dll.fmi2DoStep
    do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    do_step.restype = ctypes.c_int
    assert do_step(m.fmu.component, 0.0, 1e-4, 1) == FMI2_ERROR
    assert any(e.startswith("fmi2DoStep: Illegal call sequence") for e in m.errors()), m.errors()
    # The instance still works.
    assert np.all(np.isfinite(m.derivatives()))


def test_model_exchange_fmu_state_round_trip(model_factory):
    m = model_factory("me_state")
    m.fmu.setTime(2e-3)
    x = m.states()
    x[0] += 1e-7
    m.set_states(x)
    state = m.fmu.getFMUstate()
    blob = m.fmu.serializeFMUstate(state)
    m.set_states(x * 0.5)
    restored = m.fmu.deSerializeFMUstate(blob)
    m.fmu.setFMUstate(restored)
    assert np.array_equal(m.states(), x)
    m.fmu.freeFMUstate(state)
    m.fmu.freeFMUstate(restored)


def test_tunable_parameters_change_in_event_mode_only(model_factory):
    from fmpy.fmi1 import FMICallException

    m = model_factory("tune_me")
    vr = m.vr["mesh_damping_ratio"]
    # Off the equilibrium (where δ̇ = 0 and no damping force acts): the pinion vibrates.
    x = m.states()
    x[8] += 1.0  # θ̇_p, rad/s
    m.set_states(x)
    before = m.derivatives()
    # Continuous-time mode: refused, nothing changed.
    with pytest.raises(FMICallException):
        m.fmu.setReal([vr], [0.05])
    assert any("event mode" in e for e in m.errors()), m.errors()
    assert m.fmu.getReal([vr])[0] == 0.25
    assert np.array_equal(m.derivatives(), before)
    # Event mode: taken; the derivatives follow the new damping, the states do not move.
    x = m.states()
    m.fmu.enterEventMode()
    m.fmu.setReal([vr], [0.05])
    m.fmu.newDiscreteStates()
    m.fmu.enterContinuousTimeMode()
    assert m.fmu.getReal([vr])[0] == 0.05
    assert np.array_equal(m.states(), x)
    after = m.derivatives()
    assert np.array_equal(after[:6], before[:6]), "positions' rates are the velocities"
    assert not np.array_equal(after[6:12], before[6:12]), "the mesh damping force changed"
