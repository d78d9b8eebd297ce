<?xml version="1.0" encoding="UTF-8"?>
<!--
  Two-stage spur gear reducer built from drivetrain components, run with libcosim (OSP):

    motor -> input_shaft -> stage1 -> intermediate_shaft -> stage2 -> output_shaft -> load

  motor:   Motor.fmu, droop law T = 1 N.m.s/rad (167.08 rad/s - speed): 10 N.m at 1500 rpm;
           rotor 0.01 kg m2 (the FMU's default).
  stage1:  SpurGearPair.fmu in torque-driven mode, the default pair (27/41 teeth, module 2.5 mm).
  stage2:  SpurGearPair.fmu in torque-driven mode, 23/47 teeth, module 3 mm, face width 15 mm.
  load:    Load.fmu, fan law c2 speed^2 with c2 = 31.03 N.m / (50.62 rad/s)^2, i.e. the motor's
           10 N.m reflected through both ratios at 1500 rpm; 0.05 kg m2 (the FMU's default).
  shafts:  TorsionalShaft.fmu. input_shaft and output_shaft are flexible couplings (1000 N.m/rad,
           0.5 N.m.s/rad); intermediate_shaft is a solid steel shaft, 20 mm x 0.2 m (6283 N.m/rad,
           the FMU's default, 1 N.m.s/rad).
  Every body is its own: each gear pair carries its own pinion and gear inertia, the shafts
  are massless springs between them. docs/workflows.md explains the choices, in particular the
  communication step: 5e-5 s against the highest torsional mode of the chain (539 Hz).

  Start: the set-point's steady state at 1500 rpm. The couplings start wound up by their
  steady torque (motor initial_angle = 10 N.m / 1000 N.m/rad, load initial_angle =
  -31.03 N.m / 1000 N.m/rad); the intermediate shaft starts untwisted (the gear pair has no
  initial-angle parameter), which makes a start transient that is over after ~0.08 s.

  In each VariableConnection the first Variable is the output. The FMU paths are relative to
  this file: build the FMUs first (docs/workflows.md, Setup). build_ssp.py generates
  the SSP package from this file.
-->
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
  <StartTime>0.0</StartTime>
  <BaseStepSize>5e-05</BaseStepSize>
  <Algorithm>fixedStep</Algorithm>
  <Simulators>
    <Simulator name="motor" source="../../target/fmu/Motor.fmu">
      <InitialValues>
        <InitialValue variable="droop_gain"><Real value="1.0"/></InitialValue>
        <InitialValue variable="speed_setpoint"><Real value="167.07963267948966"/></InitialValue>
        <InitialValue variable="initial_speed"><Real value="157.07963267948966"/></InitialValue>
        <InitialValue variable="initial_angle"><Real value="0.01"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="input_shaft" source="../../target/fmu/TorsionalShaft.fmu">
      <InitialValues>
        <InitialValue variable="stiffness"><Real value="1000.0"/></InitialValue>
        <InitialValue variable="damping"><Real value="0.5"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="stage1" source="../../target/fmu/SpurGearPair.fmu">
      <InitialValues>
        <InitialValue variable="drive_mode"><Integer value="1"/></InitialValue>
        <InitialValue variable="pinion_speed"><Real value="157.07963267948966"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="intermediate_shaft" source="../../target/fmu/TorsionalShaft.fmu">
      <InitialValues>
        <InitialValue variable="stiffness"><Real value="6283.185307179586"/></InitialValue>
        <InitialValue variable="damping"><Real value="1.0"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="stage2" source="../../target/fmu/SpurGearPair.fmu">
      <InitialValues>
        <InitialValue variable="drive_mode"><Integer value="1"/></InitialValue>
        <InitialValue variable="teeth_pinion"><Integer value="23"/></InitialValue>
        <InitialValue variable="teeth_gear"><Integer value="47"/></InitialValue>
        <InitialValue variable="module"><Real value="0.003"/></InitialValue>
        <InitialValue variable="face_width"><Real value="0.015"/></InitialValue>
        <InitialValue variable="bore_diameter_pinion"><Real value="0.035"/></InitialValue>
        <InitialValue variable="bore_diameter_gear"><Real value="0.06"/></InitialValue>
        <InitialValue variable="pinion_speed"><Real value="103.44268493527369"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="output_shaft" source="../../target/fmu/TorsionalShaft.fmu">
      <InitialValues>
        <InitialValue variable="stiffness"><Real value="1000.0"/></InitialValue>
        <InitialValue variable="damping"><Real value="0.5"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="load" source="../../target/fmu/Load.fmu">
      <InitialValues>
        <InitialValue variable="load_law"><Integer value="2"/></InitialValue>
        <InitialValue variable="quadratic_coefficient"><Real value="0.012109622068525295"/></InitialValue>
        <InitialValue variable="initial_speed"><Real value="50.62088837258074"/></InitialValue>
        <InitialValue variable="initial_angle"><Real value="-0.03103059581320451"/></InitialValue>
      </InitialValues>
    </Simulator>
  </Simulators>
  <Connections>
    <VariableConnection>
      <Variable simulator="motor" name="angle"/>
      <Variable simulator="input_shaft" name="angle_a"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="motor" name="speed"/>
      <Variable simulator="input_shaft" name="speed_a"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="input_shaft" name="torque_a"/>
      <Variable simulator="motor" name="shaft_torque"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="stage1" name="pinion_shaft_angle"/>
      <Variable simulator="input_shaft" name="angle_b"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="stage1" name="pinion_shaft_speed"/>
      <Variable simulator="input_shaft" name="speed_b"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="input_shaft" name="torque_b"/>
      <Variable simulator="stage1" name="drive_torque"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="stage1" name="gear_shaft_angle"/>
      <Variable simulator="intermediate_shaft" name="angle_a"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="stage1" name="gear_shaft_speed"/>
      <Variable simulator="intermediate_shaft" name="speed_a"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="intermediate_shaft" name="torque_b"/>
      <Variable simulator="stage1" name="load_torque"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="stage2" name="pinion_shaft_angle"/>
      <Variable simulator="intermediate_shaft" name="angle_b"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="stage2" name="pinion_shaft_speed"/>
      <Variable simulator="intermediate_shaft" name="speed_b"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="intermediate_shaft" name="torque_b"/>
      <Variable simulator="stage2" name="drive_torque"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="stage2" name="gear_shaft_angle"/>
      <Variable simulator="output_shaft" name="angle_a"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="stage2" name="gear_shaft_speed"/>
      <Variable simulator="output_shaft" name="speed_a"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="output_shaft" name="torque_b"/>
      <Variable simulator="stage2" name="load_torque"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="load" name="angle"/>
      <Variable simulator="output_shaft" name="angle_b"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="load" name="speed"/>
      <Variable simulator="output_shaft" name="speed_b"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="output_shaft" name="torque_b"/>
      <Variable simulator="load" name="shaft_torque"/>
    </VariableConnection>
  </Connections>
</OspSystemStructure>
