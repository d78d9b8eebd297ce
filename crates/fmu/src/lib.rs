//! FMI 2.0 Co-Simulation interface (C ABI) of the `SpurGearPair` FMU.
//!
//! - [`variables`]: the variable table, single source of truth for value references,
//!   get/set, the model description and the documentation;
//! - [`xml`]: `modelDescription.xml` and the GUID derived from it;
//! - [`docs`]: `documentation/index.html` and the table of `docs/fmu.md`;
//! - `instance`: one FMU instance (state machine, stepping, FMU states) in safe Rust;
//! - [`exports`]: the `fmi2*` functions exported from the cdylib.
//!
//! The FMU uses only the public [`gearpair_core::Simulator`] API. See `docs/fmu.md`.

mod codec;
pub mod docs;
pub mod exports;
pub mod fmi2_types;
mod instance;
mod registry;
mod uri;
pub mod variables;
pub mod xml;

pub use instance::{STATE_FILE_MAGIC, STATE_LAYOUT_VERSION};

/// Every function of FMI 2.0 common + Co-Simulation API; the cdylib exports all of them
/// (`fmu-build` checks the ELF symbol table against this list).
pub const FUNCTIONS: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

/// Generated files that are checked in, relative to the package root.
pub const MODEL_DESCRIPTION_PATH: &str = "modelDescription/modelDescription.xml";
pub const DOCS_PATH: &str = "docs/fmu.md";

/// Rewrites the checked-in generated files under `root` (the `gearpair` package
/// directory): `modelDescription/modelDescription.xml` and the table in `docs/fmu.md`.
/// Returns the paths that changed.
pub fn write_generated_files(root: &std::path::Path) -> std::io::Result<Vec<std::path::PathBuf>> {
    let mut changed = vec![];
    let md = root.join(MODEL_DESCRIPTION_PATH);
    let xml_text = xml::model_description();
    if std::fs::read_to_string(&md).ok().as_deref() != Some(xml_text.as_str()) {
        if let Some(dir) = md.parent() {
            std::fs::create_dir_all(dir)?;
        }
        std::fs::write(&md, xml_text)?;
        changed.push(md);
    }
    let doc = root.join(DOCS_PATH);
    if let Ok(text) = std::fs::read_to_string(&doc) {
        let new = docs::with_current_table(&text).ok_or_else(|| {
            std::io::Error::other(format!(
                "{} lacks the markers {} / {}",
                doc.display(),
                docs::TABLE_BEGIN,
                docs::TABLE_END
            ))
        })?;
        if new != text {
            std::fs::write(&doc, new)?;
            changed.push(doc);
        }
    }
    Ok(changed)
}
