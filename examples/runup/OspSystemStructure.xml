<?xml version="1.0" encoding="UTF-8"?>
<!--
  Co-simulated run-up through the first mesh resonance (docs/workflows.md, "Run-up"):

    motor -> input_shaft -> pair -> output_shaft -> load

  motor:  Motor.fmu, droop law T_m = k_d (w_set - w) with k_d = 0.58457 N.m.s/rad: a 100 rad/s
          speed loop on the drivetrain's rigid-body inertia referred to the pinion (0.0058457
          kg m2: motor 0.001, pair 1.5374e-4 + 8.1908e-4 (27/41)^2, load 0.01 (27/41)^2), the
          rule `gearpair runup` uses for its droop. run_runup.py ramps the set-point
          w_set(t) = W(t) + T_0 / k_d, so that T_m = T_0 + k_d (W(t) - w): the native run-up's law
          with T_0 = 10 N.m. The start values below are for W = 3000 rpm; run_runup.py
          overrides them for its low set-point.
  pair:   SpurGearPair.fmu in torque-driven mode, the default pair (27/41 teeth) with the
          lighter mesh damping ratio 0.1 (the jump's hysteresis shows).
  load:   Load.fmu, constant law T_0 z_g / z_p = 15.185 N.m (balanced), 0.01 kg m2.
  shafts: TorsionalShaft.fmu, soft elastomer couplings: 200 N.m/rad, lightly damped
          (0.03 N.m.s/rad), starting wound up by their steady torques. Their damper acts on the
          pinion's and the gear's vibration too; with 0.5 N.m.s/rad (half the pair's own torsional
          mesh damping at ratio 0.1) it damped the resonance and moved the onset of contact loss up
          by 6 % (docs/workflows.md). Torsional modes with a rigid mesh: 40.2 Hz (damping ratio
          0.019) and 135.0 Hz (0.064), so w h = 0.042 at the 5e-5 s step.
  In each VariableConnection the first Variable is the output.
-->
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
  <StartTime>0.0</StartTime>
  <BaseStepSize>5e-05</BaseStepSize>
  <Algorithm>fixedStep</Algorithm>
  <Simulators>
    <Simulator name="motor" source="../../target/fmu/Motor.fmu">
      <InitialValues>
        <InitialValue variable="inertia"><Real value="0.001"/></InitialValue>
        <InitialValue variable="droop_gain"><Real value="0.5845657605982046"/></InitialValue>
        <InitialValue variable="speed_setpoint"><Real value="331.26598058938674"/></InitialValue>
        <InitialValue variable="initial_speed"><Real value="314.1592653589793"/></InitialValue>
        <InitialValue variable="initial_angle"><Real value="0.05"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="input_shaft" source="../../target/fmu/TorsionalShaft.fmu">
      <InitialValues>
        <InitialValue variable="stiffness"><Real value="200.0"/></InitialValue>
        <InitialValue variable="damping"><Real value="0.03"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="pair" source="../../target/fmu/SpurGearPair.fmu">
      <InitialValues>
        <InitialValue variable="drive_mode"><Integer value="1"/></InitialValue>
        <InitialValue variable="mesh_damping_ratio"><Real value="0.1"/></InitialValue>
        <InitialValue variable="pinion_speed"><Real value="314.1592653589793"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="output_shaft" source="../../target/fmu/TorsionalShaft.fmu">
      <InitialValues>
        <InitialValue variable="stiffness"><Real value="200.0"/></InitialValue>
        <InitialValue variable="damping"><Real value="0.03"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="load" source="../../target/fmu/Load.fmu">
      <InitialValues>
        <InitialValue variable="load_law"><Integer value="0"/></InitialValue>
        <InitialValue variable="constant_torque"><Real value="15.185185185185185"/></InitialValue>
        <InitialValue variable="inertia"><Real value="0.01"/></InitialValue>
        <InitialValue variable="initial_speed"><Real value="206.88536987054738"/></InitialValue>
        <InitialValue variable="initial_angle"><Real value="-0.07592592592592592"/></InitialValue>
      </InitialValues>
    </Simulator>
  </Simulators>
  <Connections>
    <VariableConnection><Variable simulator="motor" name="angle"/><Variable simulator="input_shaft" name="angle_a"/></VariableConnection>
    <VariableConnection><Variable simulator="motor" name="speed"/><Variable simulator="input_shaft" name="speed_a"/></VariableConnection>
    <VariableConnection><Variable simulator="input_shaft" name="torque_a"/><Variable simulator="motor" name="shaft_torque"/></VariableConnection>
    <VariableConnection><Variable simulator="pair" name="pinion_shaft_angle"/><Variable simulator="input_shaft" name="angle_b"/></VariableConnection>
    <VariableConnection><Variable simulator="pair" name="pinion_shaft_speed"/><Variable simulator="input_shaft" name="speed_b"/></VariableConnection>
    <VariableConnection><Variable simulator="input_shaft" name="torque_b"/><Variable simulator="pair" name="drive_torque"/></VariableConnection>
    <VariableConnection><Variable simulator="pair" name="gear_shaft_angle"/><Variable simulator="output_shaft" name="angle_a"/></VariableConnection>
    <VariableConnection><Variable simulator="pair" name="gear_shaft_speed"/><Variable simulator="output_shaft" name="speed_a"/></VariableConnection>
    <VariableConnection><Variable simulator="output_shaft" name="torque_b"/><Variable simulator="pair" name="load_torque"/></VariableConnection>
    <VariableConnection><Variable simulator="load" name="angle"/><Variable simulator="output_shaft" name="angle_b"/></VariableConnection>
    <VariableConnection><Variable simulator="load" name="speed"/><Variable simulator="output_shaft" name="speed_b"/></VariableConnection>
    <VariableConnection><Variable simulator="output_shaft" name="torque_b"/><Variable simulator="load" name="shaft_torque"/></VariableConnection>
  </Connections>
</OspSystemStructure>
