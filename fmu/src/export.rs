//! Writing `ROLE.fmu`.

use crate::layout::{Layout, Probe};
use crate::{archive, ffi, xml, FmuError, Hosted, Resource, RESOURCE_FILE};
use schemas::{Call, Location, Value};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// What an FMU is exported for.
pub struct ExportRequest<'a> {
    pub role: &'a str,
    /// The component's parameters: what the orchestrator would send to its `instantiate`.
    pub params: serde_json::Value,
    /// start, stop \[s\] of the case and the role's step (the DefaultExperiment).
    pub experiment: (f64, f64, f64),
    /// Entries of the locations the model leaves open until its inputs come (the mapper's
    /// solid mesh): the counts the case's solid starts with.
    pub open_entries: HashMap<Location, usize>,
    /// The cdylib of this crate (`libdam_fmu.so`), the FMU's binary.
    pub library: &'a Path,
    pub out_dir: &'a Path,
}

struct ModelProbe<'a> {
    comp: &'a mut dyn Hosted,
    open: &'a HashMap<Location, usize>,
}

impl Probe for ModelProbe<'_> {
    fn entries(&self, location: Location) -> Option<usize> {
        self.comp
            .entries(location)
            .or_else(|| self.open.get(&location).copied())
    }
    fn components(&self, name: &str) -> Option<u32> {
        self.comp.components(name)
    }
    fn input_start(&mut self, name: &str) -> Option<Vec<f64>> {
        match self.comp.peek(name).ok()? {
            Value::Field(f) => Some(f.data),
            Value::F64 { value } => Some(vec![value]),
            Value::I64 { value } => Some(vec![value as f64]),
            Value::Indices(f) => Some(f.data.into_iter().map(f64::from).collect()),
            _ => None,
        }
    }
}

/// The entries a role's model has at each location once instantiated with `params`.
pub fn entries_of(
    role: &str,
    params: &serde_json::Value,
) -> Result<HashMap<Location, usize>, FmuError> {
    let mut comp = crate::component(role)?;
    comp.call(Call::Instantiate {
        params: params.clone(),
    })?;
    Ok(crate::layout::ALL_LOCATIONS
        .iter()
        .filter_map(|l| comp.entries(*l).map(|n| (*l, n)))
        .collect())
}

/// Write `<out_dir>/<role>.fmu`; returns its path.
pub fn export_fmu(req: &ExportRequest) -> Result<PathBuf, FmuError> {
    let mut comp = crate::component(req.role)?;
    let info = comp.info().clone();
    comp.call(Call::Instantiate {
        params: req.params.clone(),
    })?;
    let (start, stop, step) = req.experiment;
    comp.call(Call::EnterInitialization {
        start_time: start,
        stop_time: stop,
    })?;
    let params_json = req.params.to_string();
    let layout = Layout::new(
        &info,
        &mut ModelProbe {
            comp: comp.as_mut(),
            open: &req.open_entries,
        },
        &params_json,
    );
    let layout_json =
        serde_json::to_string(&layout).map_err(|e| FmuError::Invalid(format!("layout: {e}")))?;
    let token = crate::instantiation_token(req.role, &info.version, &layout_json, &params_json);
    let resource = Resource {
        role: req.role.to_string(),
        instantiation_token: token.clone(),
        params: req.params.clone(),
        layout,
    };
    let description = xml::model_description(
        &xml::Header {
            model_name: &info.name,
            model_identifier: req.role,
            instantiation_token: &token,
            description: &format!(
                "the rockfill-dam co-simulation's {} component ({}), in-process",
                req.role, info.name
            ),
            version: &info.version,
            can_get_and_set_state: info.can_get_and_set_state,
            variable_step: !info.needs_fixed_step,
            experiment: Some((start, stop, step)),
        },
        &resource.layout,
    );
    let library = std::fs::read(req.library).map_err(|e| FmuError::io(req.library, e))?;
    let resource_json = serde_json::to_vec_pretty(&resource)
        .map_err(|e| FmuError::Invalid(format!("resource: {e}")))?;
    let entries = vec![
        ("modelDescription.xml".to_string(), description.into_bytes()),
        (
            format!(
                "binaries/{}/{}{}",
                ffi::platform_tuple(),
                req.role,
                ffi::library_extension()
            ),
            library,
        ),
        (format!("resources/{RESOURCE_FILE}"), resource_json),
    ];
    let zip = archive::write_zip(&entries)?;
    std::fs::create_dir_all(req.out_dir).map_err(|e| FmuError::io(req.out_dir, e))?;
    let path = req.out_dir.join(format!("{}.fmu", req.role));
    std::fs::write(&path, zip).map_err(|e| FmuError::io(&path, e))?;
    Ok(path)
}

/// The FMU binary beside a program: `libdam_fmu.so` in its folder or its `deps` folder
/// (where cargo puts it when it is built as a dependency of the program), the newer of the
/// two: one left by an earlier `cargo build -p dam-fmu` would run older models.
pub fn find_library(exe: &Path) -> Option<PathBuf> {
    let name = format!(
        "{}dam_fmu{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    let dir = exe.parent()?;
    [dir.join(&name), dir.join("deps").join(&name)]
        .into_iter()
        .filter_map(|p| Some((std::fs::metadata(&p).ok()?.modified().ok()?, p)))
        .max_by_key(|(t, _)| *t)
        .map(|(_, p)| p)
}
