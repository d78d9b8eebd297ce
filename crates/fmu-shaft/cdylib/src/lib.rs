//! The `TorsionalShaft` FMU binary: the FMI 2.0 Co-Simulation functions of
//! `torsional_shaft_fmu::TorsionalShaft`, exported under the standard's names.
fmi_layer::fmi2_export!(torsional_shaft_fmu::TorsionalShaft);
