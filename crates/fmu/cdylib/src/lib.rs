//! The `SpurGearPair` FMU binary: the FMI 2.0 Co-Simulation and Model Exchange functions of
//! the gear pair's adapter (`gearpair_fmu::model::GearPair`), exported under the standard's
//! names.
fmi_layer::fmi2_export!(gearpair_fmu::model::GearPair; model_exchange);
