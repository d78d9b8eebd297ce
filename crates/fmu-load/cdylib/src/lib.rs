//! The `Load` FMU binary: the FMI 2.0 Co-Simulation functions of `load_fmu::Load`,
//! exported under the standard's names.
fmi_layer::fmi2_export!(load_fmu::Load);
