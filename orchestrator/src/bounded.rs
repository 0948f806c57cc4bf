//! Reading an input file bounded: it must be a regular file (a FIFO, a device such as
//! /dev/zero or a folder is refused before it is opened, so nothing blocks or grows without
//! end), and no larger than a cap that a real input of its kind never reaches.

use std::io::Read;
use std::path::{Path, PathBuf};

/// Largest case file read \[bytes\]: 16 MiB. The largest case of the project (a 3D case
/// with 48 sensors) is under 10 kB; a hydrograph of a million rows would still fit.
pub const CASE_FILE_LIMIT: u64 = 16 << 20;

/// Largest checkpoint read \[bytes\]: 4 GiB. A checkpoint holds every component's state:
/// A2.1's is about 2 MB, a fine 3D fluid's a few hundred MB.
pub const CHECKPOINT_LIMIT: u64 = 4 << 30;

/// Largest `summary.json` read by `table --from-existing` \[bytes\]: 64 MiB (a summary is
/// a few kB).
pub const SUMMARY_LIMIT: u64 = 64 << 20;

#[derive(Debug, thiserror::Error)]
pub enum BoundedError {
    // `cause`, not `source`: a source would be printed a second time by the error chain.
    #[error("{path}: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{path} is not a regular file (it is {kind}); give the file itself")]
    NotRegular { path: PathBuf, kind: &'static str },
    #[error("{path} is {size} bytes, more than the {limit} bytes a {what} may have")]
    TooLarge {
        path: PathBuf,
        size: u64,
        limit: u64,
        what: &'static str,
    },
}

/// What a file that is not a regular file is, in words.
fn kind_of(meta: &std::fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = meta.file_type();
    if t.is_dir() {
        "a folder"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// Refuse `path` unless it is a regular file (symbolic links followed) of at most `limit`
/// bytes; returns its size.
pub fn check_regular(path: &Path, limit: u64, what: &'static str) -> Result<u64, BoundedError> {
    let meta = std::fs::metadata(path).map_err(|cause| BoundedError::Io {
        path: path.to_path_buf(),
        cause,
    })?;
    if !meta.is_file() {
        return Err(BoundedError::NotRegular {
            path: path.to_path_buf(),
            kind: kind_of(&meta),
        });
    }
    if meta.len() > limit {
        return Err(BoundedError::TooLarge {
            path: path.to_path_buf(),
            size: meta.len(),
            limit,
            what,
        });
    }
    Ok(meta.len())
}

/// The bytes of `path`, a regular file of at most `limit` bytes (`what` it is, for the
/// message). A file that grows while it is read is cut at the cap and refused.
pub fn read(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>, BoundedError> {
    let size = check_regular(path, limit, what)?;
    let io = |cause| BoundedError::Io {
        path: path.to_path_buf(),
        cause,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    // The file opened may not be the one checked (replaced in between): check it again.
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(BoundedError::NotRegular {
            path: path.to_path_buf(),
            kind: kind_of(&meta),
        });
    }
    let mut bytes = Vec::with_capacity(size.min(limit) as usize);
    file.take(limit + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(BoundedError::TooLarge {
            path: path.to_path_buf(),
            size: bytes.len() as u64,
            limit,
            what,
        });
    }
    Ok(bytes)
}

/// [`read`] as UTF-8 text.
pub fn read_text(path: &Path, limit: u64, what: &'static str) -> Result<String, BoundedError> {
    let bytes = read(path, limit, what)?;
    String::from_utf8(bytes).map_err(|e| BoundedError::Io {
        path: path.to_path_buf(),
        cause: std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_fifos_folders_and_large_files_are_refused() {
        let e = read(Path::new("/dev/zero"), 100, "case file").unwrap_err();
        assert!(e.to_string().contains("a character device"), "{e}");
        let e = read(Path::new("/tmp"), 100, "case file").unwrap_err();
        assert!(e.to_string().contains("a folder"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let big = dir.path().join("big.toml");
        std::fs::File::create(&big).unwrap().set_len(101).unwrap();
        let e = read(&big, 100, "case file").unwrap_err().to_string();
        assert!(
            e.contains("101 bytes") && e.contains("100 bytes a case file"),
            "{e}"
        );
        std::fs::write(&big, "x = 1").unwrap();
        assert_eq!(read_text(&big, 100, "case file").unwrap(), "x = 1");
    }
}
