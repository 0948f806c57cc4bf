//! The FMU archive: a zip file. Written with stored entries (the binary is most of it);
//! read with stored and deflated entries (what other tools write). No zip64, no encryption.

use crate::FmuError;
use std::path::{Component, Path, PathBuf};

const LOCAL: u32 = 0x0403_4b50;
const CENTRAL: u32 = 0x0201_4b50;
const END: u32 = 0x0605_4b50;
/// 1980-01-01 00:00: the same bytes for the same content.
const DOS_DATE: u16 = (1 << 5) | 1;

fn too_large(what: &str) -> FmuError {
    FmuError::Archive(format!("{what} is too large for a zip without zip64"))
}

/// A zip archive of `entries` (path inside the archive, content), stored, in this order.
pub fn write_zip(entries: &[(String, Vec<u8>)]) -> Result<Vec<u8>, FmuError> {
    let mut out: Vec<u8> = Vec::new();
    let mut central: Vec<u8> = Vec::new();
    for (name, data) in entries {
        let offset = u32::try_from(out.len()).map_err(|_| too_large("the archive"))?;
        let size = u32::try_from(data.len()).map_err(|_| too_large(name))?;
        let name_len = u16::try_from(name.len()).map_err(|_| too_large(name))?;
        let crc = crc32fast::hash(data);
        let mut common = Vec::new();
        common.extend(20u16.to_le_bytes()); // version needed: 2.0
        common.extend(0u16.to_le_bytes()); // flags
        common.extend(0u16.to_le_bytes()); // stored
        common.extend(0u16.to_le_bytes()); // time
        common.extend(DOS_DATE.to_le_bytes());
        common.extend(crc.to_le_bytes());
        common.extend(size.to_le_bytes());
        common.extend(size.to_le_bytes());
        common.extend(name_len.to_le_bytes());
        common.extend(0u16.to_le_bytes()); // extra
        out.extend(LOCAL.to_le_bytes());
        out.extend(&common);
        out.extend(name.as_bytes());
        out.extend(data);
        central.extend(CENTRAL.to_le_bytes());
        central.extend((3u16 << 8 | 20).to_le_bytes()); // made by: Unix, 2.0
        central.extend(&common);
        central.extend(0u16.to_le_bytes()); // comment
        central.extend(0u16.to_le_bytes()); // disk
        central.extend(0u16.to_le_bytes()); // internal attributes
        let mode: u32 = if name.ends_with(".so") {
            0o100755
        } else {
            0o100644
        };
        central.extend((mode << 16).to_le_bytes());
        central.extend(offset.to_le_bytes());
        central.extend(name.as_bytes());
    }
    let cd_offset = u32::try_from(out.len()).map_err(|_| too_large("the archive"))?;
    let cd_size = u32::try_from(central.len()).map_err(|_| too_large("the directory"))?;
    let n = u16::try_from(entries.len()).map_err(|_| too_large("the entry count"))?;
    out.extend(central);
    out.extend(END.to_le_bytes());
    out.extend(0u16.to_le_bytes());
    out.extend(0u16.to_le_bytes());
    out.extend(n.to_le_bytes());
    out.extend(n.to_le_bytes());
    out.extend(cd_size.to_le_bytes());
    out.extend(cd_offset.to_le_bytes());
    out.extend(0u16.to_le_bytes());
    Ok(out)
}

fn u16_at(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes(b.get(at..at + 2)?.try_into().ok()?))
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

/// The entries of a zip archive: (path, content), directories left out.
pub fn read_zip(bytes: &[u8]) -> Result<Vec<(String, Vec<u8>)>, FmuError> {
    let bad = |m: &str| FmuError::Archive(m.to_string());
    let min = 22;
    if bytes.len() < min {
        return Err(bad("too short for a zip archive"));
    }
    let lowest = bytes.len().saturating_sub(min + 65_535);
    let end = (lowest..=bytes.len() - min)
        .rev()
        .find(|&i| u32_at(bytes, i) == Some(END))
        .ok_or_else(|| bad("no end-of-directory record: not a zip archive"))?;
    let n = u16_at(bytes, end + 10).ok_or_else(|| bad("truncated end record"))? as usize;
    let mut at = u32_at(bytes, end + 16).ok_or_else(|| bad("truncated end record"))? as usize;
    let mut entries = Vec::with_capacity(n);
    for _ in 0..n {
        if u32_at(bytes, at) != Some(CENTRAL) {
            return Err(bad("damaged central directory"));
        }
        let field = |o: usize| u16_at(bytes, at + o).ok_or_else(|| bad("truncated directory"));
        let field32 = |o: usize| u32_at(bytes, at + o).ok_or_else(|| bad("truncated directory"));
        let flags = field(8)?;
        let method = field(10)?;
        let crc = field32(16)?;
        let comp = field32(20)? as usize;
        let size = field32(24)? as usize;
        let (name_len, extra_len, comment_len) = (
            field(28)? as usize,
            field(30)? as usize,
            field(32)? as usize,
        );
        let local = field32(42)? as usize;
        let name = bytes
            .get(at + 46..at + 46 + name_len)
            .ok_or_else(|| bad("truncated directory"))?;
        let name = String::from_utf8_lossy(name).into_owned();
        at += 46 + name_len + extra_len + comment_len;
        if flags & 1 != 0 {
            return Err(FmuError::Archive(format!("`{name}` is encrypted")));
        }
        if comp == u32::MAX as usize || size == u32::MAX as usize {
            return Err(FmuError::Archive(format!("`{name}` needs zip64")));
        }
        if u32_at(bytes, local) != Some(LOCAL) {
            return Err(FmuError::Archive(format!("`{name}`: no local header")));
        }
        let lname = u16_at(bytes, local + 26).unwrap_or(0) as usize;
        let lextra = u16_at(bytes, local + 28).unwrap_or(0) as usize;
        let start = local + 30 + lname + lextra;
        let raw = bytes
            .get(start..start + comp)
            .ok_or_else(|| FmuError::Archive(format!("`{name}` is truncated")))?;
        if name.ends_with('/') {
            continue;
        }
        let data = match method {
            0 => raw.to_vec(),
            8 => miniz_oxide::inflate::decompress_to_vec(raw)
                .map_err(|e| FmuError::Archive(format!("`{name}`: cannot inflate: {e:?}")))?,
            m => {
                return Err(FmuError::Archive(format!(
                    "`{name}`: compression method {m} (only stored and deflate are read)"
                )))
            }
        };
        if data.len() != size || crc32fast::hash(&data) != crc {
            return Err(FmuError::Archive(format!("`{name}`: checksum mismatch")));
        }
        entries.push((name, data));
    }
    Ok(entries)
}

/// Unpack an archive into `dir`, refusing paths that leave it.
pub fn unpack(bytes: &[u8], dir: &Path) -> Result<(), FmuError> {
    for (name, data) in read_zip(bytes)? {
        let rel = PathBuf::from(&name);
        if rel
            .components()
            .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
        {
            return Err(FmuError::Archive(format!(
                "`{name}` points outside the archive's folder"
            )));
        }
        let path = dir.join(&rel);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| FmuError::io(parent, e))?;
        }
        std::fs::write(&path, &data).map_err(|e| FmuError::io(&path, e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_entries_read_back_and_damage_is_caught() {
        let entries = vec![
            ("modelDescription.xml".to_string(), b"<x/>".to_vec()),
            ("binaries/x86_64-linux/a.so".to_string(), vec![7u8; 1000]),
        ];
        let zip = write_zip(&entries).unwrap();
        assert_eq!(read_zip(&zip).unwrap(), entries);
        let mut broken = zip.clone();
        broken[30 + 20 + 2] ^= 1; // inside the first entry's data (after its header and name)
        assert!(read_zip(&broken).is_err());
        assert!(read_zip(b"not a zip at all, not at all").is_err());
    }

    #[test]
    fn a_deflated_entry_inflates() {
        // A deflated entry, as another tool writes it: the local header and directory by
        // hand around miniz_oxide's raw deflate.
        let data = b"hello hello hello hello hello".repeat(20);
        let comp = miniz_oxide::deflate::compress_to_vec(&data, 6);
        let mut zip = write_zip(&[("a.txt".into(), comp.clone())]).unwrap();
        // Patch method (8) and the uncompressed size and checksum in both headers.
        let crc = crc32fast::hash(&data).to_le_bytes();
        let size = (data.len() as u32).to_le_bytes();
        let cd = zip.len() - 22 - (46 + 5);
        for (h, o) in [(0usize, 0usize), (cd, 2)] {
            zip[h + 8 + o..h + 10 + o].copy_from_slice(&8u16.to_le_bytes());
            zip[h + 14 + o..h + 18 + o].copy_from_slice(&crc);
            zip[h + 22 + o..h + 26 + o].copy_from_slice(&size);
        }
        assert_eq!(read_zip(&zip).unwrap(), vec![("a.txt".to_string(), data)]);
    }
}
