//! What can be wrong with a case: a file that cannot be read or parsed, a `--set` that
//! cannot apply, a value that cannot run, each naming its file, argument or key.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum CaseError {
    // `cause`, not `source`: a source would be printed a second time by the binary's
    // error chain.
    #[error("cannot read case file: {0}")]
    Read(crate::bounded::BoundedError),
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("--set {arg}: {message}")]
    Override { arg: String, message: String },
    #[error("case key `{key}`: {message}")]
    Invalid { key: String, message: String },
}
