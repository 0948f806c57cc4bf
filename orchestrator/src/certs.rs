//! `orchestrator certs DIR`: the certificates of a quick start across hosts (README "Across
//! hosts"): a CA made for the run and one certificate per side, signed by it.

use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum CertsError {
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("making the certificates: {0}")]
    Make(String),
}

/// The files `make` writes: the CA's certificate (both sides trust it), and each side's
/// certificate and private key.
pub const CA: &str = "ca.pem";
pub const SIDES: [&str; 2] = ["orchestrator", "component"];

fn make_err(e: rcgen::Error) -> CertsError {
    CertsError::Make(e.to_string())
}

/// Write `ca.pem`, `orchestrator.pem` + `orchestrator.key`, `component.pem` +
/// `component.key` into `dir` (made if absent; files already there are refused). Each
/// certificate names `hosts` (and localhost), serves as a TLS server and client, and is
/// signed by a CA whose private key is never written: no other certificate can be signed
/// by it, so a new pair needs a new CA (and a new `ca.pem` on both sides).
pub fn make(dir: &Path, hosts: &[String]) -> Result<Vec<PathBuf>, CertsError> {
    use rcgen::{
        BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer,
        KeyPair, KeyUsagePurpose,
    };
    let mut names: Vec<String> = vec!["localhost".into(), "127.0.0.1".into()];
    for h in hosts {
        if !names.contains(h) {
            names.push(h.clone());
        }
    }
    let mut planned = vec![dir.join(CA)];
    for side in SIDES {
        planned.push(dir.join(format!("{side}.pem")));
        planned.push(dir.join(format!("{side}.key")));
    }
    if let Some(p) = planned.iter().find(|p| p.exists()) {
        return Err(CertsError::File {
            path: p.clone(),
            message: "exists already: certificates are never overwritten (give another folder)"
                .into(),
        });
    }
    std::fs::create_dir_all(dir).map_err(|e| CertsError::File {
        path: dir.to_path_buf(),
        message: e.to_string(),
    })?;

    let ca_key = KeyPair::generate().map_err(make_err)?;
    let mut ca = CertificateParams::new(Vec::<String>::new()).map_err(make_err)?;
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.distinguished_name
        .push(DnType::CommonName, "rockfill-dam run CA");
    ca.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    let ca_cert = ca.self_signed(&ca_key).map_err(make_err)?;
    write(&planned[0], ca_cert.pem().as_bytes(), false)?;
    let issuer = Issuer::new(ca, ca_key);
    for (k, side) in SIDES.iter().enumerate() {
        let key = KeyPair::generate().map_err(make_err)?;
        let mut p = CertificateParams::new(names.clone()).map_err(make_err)?;
        p.distinguished_name
            .push(DnType::CommonName, format!("rockfill-dam {side}"));
        p.key_usages = vec![
            KeyUsagePurpose::DigitalSignature,
            KeyUsagePurpose::KeyEncipherment,
        ];
        p.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        let cert = p.signed_by(&key, &issuer).map_err(make_err)?;
        write(&planned[1 + 2 * k], cert.pem().as_bytes(), false)?;
        write(&planned[2 + 2 * k], key.serialize_pem().as_bytes(), true)?;
    }
    Ok(planned)
}

/// A new file; a private key readable by its owner only.
fn write(path: &Path, bytes: &[u8], private: bool) -> Result<(), CertsError> {
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(if private { 0o600 } else { 0o644 });
    }
    let _ = private;
    options
        .open(path)
        .and_then(|mut f| f.write_all(bytes))
        .map_err(|e| CertsError::File {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn makes_a_ca_and_two_signed_pairs_and_never_overwrites() {
        let dir = tempfile::tempdir().unwrap();
        let files = make(dir.path(), &["10.0.0.2".into()]).unwrap();
        assert_eq!(files.len(), 5);
        for f in &files {
            let text = std::fs::read_to_string(f).unwrap();
            let want = if f.extension().is_some_and(|e| e == "key") {
                "PRIVATE KEY-----"
            } else {
                "BEGIN CERTIFICATE-----"
            };
            assert!(text.contains(want), "{}: {text}", f.display());
        }
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(dir.path().join("component.key"))
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o077, 0, "a key is private: {mode:o}");
        }
        let e = make(dir.path(), &[]).unwrap_err();
        assert!(
            e.to_string().contains("ca.pem") && e.to_string().contains("exists"),
            "{e}"
        );
    }
}
