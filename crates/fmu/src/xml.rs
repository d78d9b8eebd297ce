//! `modelDescription.xml` and the GUID of this model, rendered by the FMI layer from the
//! variable table.

pub use fmi_layer::xml::{escape, real_text};

/// The complete `modelDescription.xml` text.
pub fn model_description() -> String {
    fmi_layer::xml::model_description(crate::variables::info())
}

/// The GUID of this build's interface (a hash of the model description).
pub fn guid() -> String {
    crate::variables::info().guid().to_owned()
}

/// The FMI 3.0 `modelDescription.xml` text (`SpurGearPair-fmi3.fmu`).
pub fn model_description3() -> String {
    fmi_layer::fmi3::xml::model_description(crate::model3::fmi3_info())
}

/// The FMI 3.0 instantiation token of this build.
pub fn token() -> String {
    crate::model3::fmi3_info().token().to_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guid_is_deterministic_and_uuid_shaped() {
        let g = guid();
        assert_eq!(g, fmi_layer::xml::guid(crate::variables::info()));
        assert_eq!(g.len(), 38);
        assert!(g.starts_with('{') && g.ends_with('}'));
        let parts: Vec<&str> = g[1..37].split('-').collect();
        assert_eq!(
            parts.iter().map(|p| p.len()).collect::<Vec<_>>(),
            [8, 4, 4, 4, 12]
        );
        assert!(model_description().contains(&g));
    }

    #[test]
    fn html_lists_every_variable_with_unit_and_causality() {
        let h = crate::docs::index_html();
        for v in crate::variables::VARIABLES.iter() {
            assert!(
                h.contains(&format!("<code>{}</code>", v.name)),
                "{}",
                v.name
            );
        }
        assert!(h.contains("rad/s (display rpm)"));
        assert!(h.contains("<td>parameter</td>") && h.contains("<td>output</td>"));
    }

    #[test]
    fn table_replacement_is_idempotent() {
        use crate::docs::{TABLE_BEGIN, TABLE_END, with_current_table};
        let doc = format!("intro\n{TABLE_BEGIN}\nold\n{TABLE_END}\nrest\n");
        let once = with_current_table(&doc).unwrap();
        assert!(!once.contains("old") && once.contains("`pinion_speed`"));
        assert_eq!(with_current_table(&once).unwrap(), once);
        assert!(with_current_table("no markers").is_none());
    }
}
