<?xml version="1.0" encoding="UTF-8"?>
<!--
  Two-stage spur gear reducer: two SpurGearPair FMUs, run with libcosim (OSP).
  docs/workflows.md explains the coupling scheme and gives the commands.

  stage1: the default pair (paper Table 1: 27/41 teeth, module 2.5 mm) at 1500 rpm, driven by a
          simple motor (linear torque-speed characteristic, the function "motor").
  stage2: 23/47 teeth, module 3 mm, face width 15 mm; its pinion sits on stage 1's gear shaft.

  The intermediate shaft (gear 1 + pinion 2) is ONE rigid body. Its rotation is computed in
  stage1, whose gear carries the inertia of gear 1 plus pinion 2 (inertia_gear below). Stage 2's
  pinion follows that shaft kinematically: its nominal speed is stage 1's gear speed
  (gear_shaft_speed -> pinion_speed), and its own vibratory rotation is frozen by a very large
  inertia_pinion, so it cannot drift relative to the shaft. The torque of mesh 2 on the shaft
  comes back as stage 1's load (torque_reaction -> load_torque); the same torque is fed to stage
  2's pinion as its drive (the shaft holds the pinion: torque_reaction -> drive_torque), so the
  frozen rotation stays at rest whatever the load.

  The FMU path is relative to this file: build the FMU first (docs/workflows.md).
  Parameters are identical to ssp/stage1.ssv and ssp/stage2.ssv (a test checks it).
-->
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
  <StartTime>0.0</StartTime>
  <BaseStepSize>1e-4</BaseStepSize>
  <Algorithm>fixedStep</Algorithm>
  <Simulators>
    <Simulator name="stage1" source="../../target/fmu/SpurGearPair.fmu">
      <InitialValues>
        <!-- operating point: 1500 rpm, rated motor torque 10 N.m -->
        <InitialValue variable="pinion_speed"><Real value="157.07963267948966"/></InitialValue>
        <InitialValue variable="drive_torque"><Real value="10.0"/></InitialValue>
        <!-- overwritten by stage2.torque_reaction; start at the balanced value 10 * 41/27 -->
        <InitialValue variable="load_torque"><Real value="15.185185185185185"/></InitialValue>
        <!-- gear 1 (8.19075e-4) + pinion 2 (2.44686e-4): the intermediate shaft's rotor [kg m2] -->
        <InitialValue variable="inertia_gear"><Real value="1.063761e-3"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="stage2" source="../../target/fmu/SpurGearPair.fmu">
      <InitialValues>
        <InitialValue variable="teeth_pinion"><Integer value="23"/></InitialValue>
        <InitialValue variable="teeth_gear"><Integer value="47"/></InitialValue>
        <InitialValue variable="module"><Real value="0.003"/></InitialValue>
        <InitialValue variable="face_width"><Real value="0.015"/></InitialValue>
        <InitialValue variable="bore_diameter_pinion"><Real value="0.035"/></InitialValue>
        <InitialValue variable="bore_diameter_gear"><Real value="0.06"/></InitialValue>
        <!-- pinion 2 rides on the shaft of stage 1: its own rotation is frozen [kg m2] -->
        <InitialValue variable="inertia_pinion"><Real value="1000.0"/></InitialValue>
        <!-- overwritten by stage1.gear_shaft_speed: start at 1500 rpm * 27/41 -->
        <InitialValue variable="pinion_speed"><Real value="103.44268493527369"/></InitialValue>
        <!-- overwritten by stage2.torque_reaction: start at the balanced value -->
        <InitialValue variable="drive_torque"><Real value="15.185185185185185"/></InitialValue>
        <!-- the load: balanced for the rated motor torque, 10 * 41/27 * 47/23 [N m] -->
        <InitialValue variable="load_torque"><Real value="31.030595813204517"/></InitialValue>
      </InitialValues>
    </Simulator>
  </Simulators>
  <Functions>
    <!-- Motor: T = 10 N.m + 0.3 N.m.s/rad * (157.07963267948966 rad/s - speed), i.e.
         offset = 10 + 0.3 * 157.07963267948966, factor = -0.3 (on the pinion's total speed). -->
    <LinearTransformation name="motor" factor="-0.3" offset="57.1238898038469"/>
  </Functions>
  <Connections>
    <VariableConnection>
      <Variable simulator="stage1" name="gear_shaft_speed"/>
      <Variable simulator="stage2" name="pinion_speed"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="stage2" name="torque_reaction"/>
      <Variable simulator="stage1" name="load_torque"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="stage2" name="torque_reaction"/>
      <Variable simulator="stage2" name="drive_torque"/>
    </VariableConnection>
    <SignalConnection>
      <Variable simulator="stage1" name="pinion_shaft_speed"/>
      <Signal function="motor" name="in"/>
    </SignalConnection>
    <SignalConnection>
      <Signal function="motor" name="out"/>
      <Variable simulator="stage1" name="drive_torque"/>
    </SignalConnection>
  </Connections>
</OspSystemStructure>
