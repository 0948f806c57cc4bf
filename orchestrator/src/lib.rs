//! The orchestrator: case files, process launch, the staggered loop (docs/MODEL.md section 3),
//! the MCAP record, replay, inspection and the outputs of a run.

pub mod access;
pub mod case;
pub mod checkpoint;
pub mod export;
pub mod failure_map;
pub mod foxglove;
pub mod hydrograph;
pub mod inspect;
pub mod launch;
pub mod log_codec;
pub mod logread;
pub mod master;
pub mod outputs;
pub mod plain;
pub mod plots;
pub mod progress;
pub mod recorder;
pub mod replay;
pub mod runner;
pub mod signals;
pub mod study;
pub mod summary;
pub mod table;
pub mod vtk;
