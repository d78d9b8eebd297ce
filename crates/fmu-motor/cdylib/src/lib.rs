//! The `Motor` FMU binary: the FMI 2.0 Co-Simulation functions of `motor_fmu::Motor`,
//! exported under the standard's names.
fmi_layer::fmi2_export!(motor_fmu::Motor);
