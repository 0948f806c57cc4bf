//! Any FMI 3.0 Co-Simulation FMU as a [`schemas::Model`], so that the bus serves it as a
//! role (`[components.ROLE] fmu = "X.fmu"`).
//!
//! How FMI variables become the contract's:
//! - a Float64 scalar is an `f64`, an Int64 or UInt64 scalar an `i64`, a Boolean a `bool`, a
//!   String `text`; a Float64 array a field, a UInt32 array an index field; other types are
//!   left out of the component's variables;
//! - an array's first dimension, when it is a structural parameter named `n_<location>`
//!   (as this project's FMUs have them), gives the field's location; otherwise the field is
//!   `free`. Its further fixed dimensions are the components per entry;
//! - a field at a solid location carries the FMU's `mesh_version` output as its mesh version
//!   (0 elsewhere), and an input field's version is handed to the FMU's
//!   `<location>_mesh_version` input where it has one;
//! - the role's variable names map to the FMU's through `variables` of the case;
//! - the role's parameters go to a String parameter `parameters` (JSON) when the FMU has one,
//!   otherwise key by key to the FMU's parameters of the same (mapped) names, and to the
//!   start values an importer may choose (`initial` exact or approx, such as an ODE's
//!   initial state).

mod api;
mod description;
mod model;
mod parameters;
mod variables;

use crate::ffi::{self, Instance};
use crate::FmuError;
use api::Api;
use description::{parse_description, Description};
use schemas::ComponentInfo;
use std::collections::BTreeMap;
use std::path::Path;

/// An FMU loaded from its archive, as a model.
pub struct FmuModel {
    // The instance and the functions point into the library: dropped before it (fields
    // drop in order; `Drop` frees the instance first).
    inst: Instance,
    api: Api,
    _lib: libloading::Library,
    dir: tempfile::TempDir,
    md: Description,
    info: ComponentInfo,
    role: String,
    /// Role variable name -> FMU variable name, where they differ.
    to_fmu: BTreeMap<String, String>,
}

// SAFETY: the instance is used by one thread at a time (every call takes &mut self), which
// is what FMI 3.0 asks of an importer.
unsafe impl Send for FmuModel {}

impl Drop for FmuModel {
    fn drop(&mut self) {
        if !self.inst.is_null() {
            // SAFETY: made by this library's fmi3InstantiateCoSimulation, freed once.
            unsafe { (self.api.free)(self.inst) };
            self.inst = std::ptr::null_mut();
        }
    }
}

impl FmuModel {
    /// Unpack `path` into a private folder, read its description and load its binary.
    /// `to_fmu` maps the role's variable names to the FMU's.
    pub fn load(
        path: &Path,
        role: &str,
        to_fmu: BTreeMap<String, String>,
    ) -> Result<FmuModel, FmuError> {
        let bytes = std::fs::read(path).map_err(|e| FmuError::io(path, e))?;
        let dir = tempfile::Builder::new()
            .prefix("dam-fmu-")
            .tempdir()
            .map_err(|e| FmuError::io(Path::new("a temporary folder"), e))?;
        crate::archive::unpack(&bytes, dir.path())?;
        let md_path = dir.path().join("modelDescription.xml");
        let text = std::fs::read_to_string(&md_path)
            .map_err(|e| FmuError::Archive(format!("modelDescription.xml: {e}")))?;
        let md = parse_description(&text)?;
        let lib_path = dir
            .path()
            .join("binaries")
            .join(ffi::platform_tuple())
            .join(format!("{}{}", md.identifier, ffi::library_extension()));
        if !lib_path.is_file() {
            return Err(FmuError::Archive(format!(
                "no binary for this platform ({}) in {}",
                lib_path
                    .strip_prefix(dir.path())
                    .unwrap_or(&lib_path)
                    .display(),
                path.display()
            )));
        }
        // SAFETY: loading the FMU's binary runs its initialisers, as any FMI importer does.
        let lib = unsafe { libloading::Library::new(&lib_path) }
            .map_err(|e| FmuError::Invalid(format!("{}: {e}", lib_path.display())))?;
        let api = Api::load(&lib)?;
        for fmu_name in to_fmu.values() {
            if !md.vars.iter().any(|v| &v.name == fmu_name) {
                let names: Vec<&str> = md.vars.iter().map(|v| v.name.as_str()).collect();
                let near = schemas::nearest(fmu_name, &names)
                    .map(|n| format!(" (did you mean `{n}`?)"))
                    .unwrap_or_default();
                return Err(FmuError::Invalid(format!(
                    "variables: the FMU has no variable `{fmu_name}`{near}"
                )));
            }
        }
        let mut model = FmuModel {
            inst: std::ptr::null_mut(),
            api,
            _lib: lib,
            dir,
            info: ComponentInfo {
                name: String::new(),
                version: String::new(),
                role: role.to_string(),
                variables: vec![],
                can_get_and_set_state: false,
                needs_fixed_step: false,
                batch: false,
            },
            md,
            role: role.to_string(),
            to_fmu,
        };
        model.info = model.describe_fmu();
        Ok(model)
    }
}
