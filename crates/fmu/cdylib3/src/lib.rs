//! The `SpurGearPair-fmi3.fmu` binary: the FMI 3.0 Co-Simulation functions of the gear
//! pair's adapter (`gearpair_fmu::model::GearPair`), exported under the standard's names.
fmi_layer::fmi3_export!(gearpair_fmu::model::GearPair);
