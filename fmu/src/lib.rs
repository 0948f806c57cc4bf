//! FMI 3.0 Co-Simulation for the components (docs/FMI.md).
//!
//! - Export: [`export::export_fmu`] writes `ROLE.fmu`, whose binary is this crate's cdylib:
//!   the C API of [`capi`] runs the role's model in-process, wrapped in the contract's state
//!   machine ([`schemas::Component`]), no bus. modelDescription.xml comes from the model's
//!   `describe` and its sizes once instantiated with the case's parameters ([`layout`]).
//! - Import: [`host::FmuModel`] loads any FMI 3.0 Co-Simulation FMU and is a
//!   [`schemas::Model`], so that the bus can serve it as a role.

pub mod archive;
pub mod capi;
pub mod export;
pub mod ffi;
pub mod host;
pub mod layout;
pub mod xml;

use schemas::{Component, ComponentInfo, Location, Model, ModelError, ReplyData};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("FMU archive: {0}")]
    Archive(String),
    #[error("modelDescription.xml: {0}")]
    Description(String),
    #[error("{0}")]
    Model(#[from] ModelError),
    #[error("{0}")]
    Invalid(String),
}

impl FmuError {
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        FmuError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// The FMU's resource file (`resources/dam-fmu.json`): which model the binary runs, with
/// which parameters by default, and the variables' layout that modelDescription.xml shows.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Resource {
    pub role: String,
    pub instantiation_token: String,
    pub params: serde_json::Value,
    pub layout: layout::Layout,
}

pub const RESOURCE_FILE: &str = "dam-fmu.json";

/// A contract component of any model, as the FMU binary drives it.
pub trait Hosted: Send {
    fn call(&mut self, call: schemas::Call) -> Result<ReplyData, ModelError>;
    fn info(&self) -> &ComponentInfo;
    fn entries(&self, location: Location) -> Option<usize>;
    fn components(&self, name: &str) -> Option<u32>;
    /// A variable read from the model itself, inputs too (an input's value before it is set).
    fn peek(&mut self, name: &str) -> Result<schemas::Value, ModelError>;
}

impl<M: Model> Hosted for Component<M> {
    fn call(&mut self, call: schemas::Call) -> Result<ReplyData, ModelError> {
        Component::call(self, call)
    }
    fn info(&self) -> &ComponentInfo {
        Component::info(self)
    }
    fn entries(&self, location: Location) -> Option<usize> {
        self.model().entries(location)
    }
    fn components(&self, name: &str) -> Option<u32> {
        self.model().components(name)
    }
    fn peek(&mut self, name: &str) -> Result<schemas::Value, ModelError> {
        self.model_mut().get(name)
    }
}

/// The built-in component of a role, fresh.
pub fn component(role: &str) -> Result<Box<dyn Hosted>, FmuError> {
    use schemas::roles::{FLUID, MAPPER, SOLID};
    Ok(match role {
        FLUID => Box::new(Component::new(fluid_node::FluidModel::new())),
        SOLID => Box::new(Component::new(solid_node::SolidModel::new())),
        MAPPER => Box::new(Component::new(mapper_node::Mapper::new())),
        other => {
            return Err(FmuError::Invalid(format!(
                "`{other}`: no built-in component of this name (roles: {})",
                schemas::roles::ALL.join(", ")
            )))
        }
    })
}

/// The instantiation token of an FMU: its role, its model's version and a digest of the
/// layout and parameters (FNV-1a, 64 bits), so that a binary refuses a description it was
/// not exported with.
pub fn instantiation_token(role: &str, version: &str, layout: &str, params: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in layout.bytes().chain([0u8]).chain(params.bytes()) {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("dam-{role}-{version}-{h:016x}")
}
