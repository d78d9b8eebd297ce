//! The `SpurGearPair` FMU: the gear pair's adapter on the model-agnostic FMI layer
//! (`fmi-layer`); `cdylib/` builds it into the binary that `fmu-build` packages.
//!
//! - [`variables`]: the variable table, single source of truth for value references,
//!   get/set, the model description and the documentation;
//! - [`model`]: the adapter — parameters and inputs, the simulator (whose `advance_to`
//!   enforces the work limit of a communication step), this model's part of the FMU state;
//! - [`xml`], [`docs`]: `modelDescription.xml`, the GUID, `documentation/index.html` and the
//!   table of `docs/fmu.md`, rendered by the layer from the table;
//! - [`functions`]: the `fmi2*` functions for in-process use; the FMU binary itself is the
//!   `spur-gear-pair-cdylib` crate in `cdylib/`, which exports them under the standard's
//!   names.
//!
//! The FMU uses only the public [`gearpair_core::Simulator`] API. See `docs/fmu.md`.

mod codec;
mod directional;
pub mod docs;
mod exchange;
pub mod model;
pub mod model3;
pub mod variables;
pub mod xml;

pub use variables::{STATE_FILE_MAGIC, STATE_LAYOUT_VERSION};

/// The FMI 2.0 functions of this model with ordinary (mangled) names, for programs that link
/// it in process (the fuzzer, the memory check, the call-sequence tests). The exported
/// symbols of the FMU binary are made by the `spur-gear-pair-cdylib` crate (`cdylib/`).
pub mod functions {
    fmi_layer::fmi2_functions!(crate::model::GearPair; model_exchange);
}

/// The FMI 3.0 functions of this model with ordinary names (in-process tests); the exported
/// symbols of `SpurGearPair-fmi3.fmu`'s binary are made by `cdylib3/`.
pub mod functions3 {
    fmi_layer::fmi3_functions!(crate::model::GearPair);
}

pub use fmi_layer::{FUNCTIONS, FUNCTIONS_ME};

/// The functions the FMU binary exports: the common and Co-Simulation ones and those of
/// Model Exchange.
pub fn exported_functions() -> Vec<&'static str> {
    fmi_layer::exported_functions(variables::info())
}

/// Generated files that are checked in, relative to the package root.
pub const MODEL_DESCRIPTION_PATH: &str = "modelDescription/modelDescription.xml";
pub const DOCS_PATH: &str = "docs/fmu.md";
/// The FMI 3.0 model description (`SpurGearPair-fmi3.fmu`).
pub const MODEL_DESCRIPTION3_PATH: &str = "modelDescription/SpurGearPair-fmi3.xml";
/// The FMI 3.0 FMU's page (its enumeration table is generated).
pub const DOCS3_PATH: &str = "docs/fmu3.md";

/// Rewrites the checked-in generated files under `root` (the `gearpair` package
/// directory): `modelDescription/modelDescription.xml` and the table in `docs/fmu.md`.
/// Returns the paths that changed.
pub fn write_generated_files(root: &std::path::Path) -> std::io::Result<Vec<std::path::PathBuf>> {
    fmi_layer::docs::write_generated_files(
        variables::info(),
        root,
        MODEL_DESCRIPTION_PATH,
        DOCS_PATH,
    )
}

/// Rewrites the checked-in FMI 3.0 files under `root` if they are stale: the model
/// description and the enumeration table of `docs/fmu3.md`. Returns the paths that changed.
pub fn write_generated_files3(root: &std::path::Path) -> std::io::Result<Vec<std::path::PathBuf>> {
    let mut changed = vec![];
    let path = root.join(MODEL_DESCRIPTION3_PATH);
    let text = xml::model_description3();
    if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
        std::fs::write(&path, text)?;
        changed.push(path);
    }
    let doc = root.join(DOCS3_PATH);
    if let Ok(text) = std::fs::read_to_string(&doc) {
        let new = fmi_layer::fmi3::docs::with_current_table(model3::fmi3_info(), &text)
            .ok_or_else(|| {
                std::io::Error::other(format!("{DOCS3_PATH} lacks the table markers"))
            })?;
        if new != text {
            std::fs::write(&doc, new)?;
            changed.push(doc);
        }
    }
    Ok(changed)
}
