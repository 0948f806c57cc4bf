//! Every path docs/ARCHITECTURE.md names exists: a path from the repository's root
//! (`docs/MODEL.md`, `mapper-node/src/overlap.rs`, `docs/decisions/`), a source file named
//! bare (`recorder.rs`) in the crate its paragraph or list item last named, and every module
//! of the orchestrator's table a file or folder of `orchestrator/src`. The names of a run's
//! outputs (`summary.json`, `DIR/run.mcap`) and of channels are not files of the repository
//! and are not checked. A map of the code that names what is not there sends its reader
//! looking for nothing.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The `code` spans of a text, in order.
fn spans(text: &str) -> Vec<&str> {
    text.split('`').skip(1).step_by(2).collect()
}

/// Whether a span names a file or folder of the repository: a source file (`.rs`, `.py`),
/// or a path whose first part is a folder at the root (`docs/...`, `schemas/...`); no
/// spaces, placeholders or command syntax.
fn is_path(root: &Path, s: &str) -> bool {
    let source = s.ends_with(".rs") || s.ends_with(".py");
    let first = s.split('/').next().unwrap_or("");
    let rooted = s.contains('/') && !first.is_empty() && root.join(first).is_dir();
    (source || rooted) && !s.contains([' ', '<', '>', '(', ')', '*', '=', ':'])
}

/// The paragraphs, table rows and list items of a text.
fn items(text: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut start = 0;
    let lines: Vec<(usize, &str)> = text
        .split_inclusive('\n')
        .scan(0, |at, l| {
            let here = *at;
            *at += l.len();
            Some((here, l))
        })
        .collect();
    for (at, line) in lines {
        let t = line.trim_start();
        let new_item = t.is_empty()
            || t.starts_with('|')
            || t.starts_with("- ")
            || t.split_once(". ")
                .is_some_and(|(n, _)| n.parse::<u32>().is_ok());
        if new_item && at > start {
            out.push(&text[start..at]);
            start = at;
        }
    }
    out.push(&text[start..]);
    out
}

/// Every file under `dir` (not `target`, not hidden).
fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let name = e.file_name().to_string_lossy().to_string();
        if name.starts_with('.') || name == "target" || name == "runs" || name == "out" {
            continue;
        }
        if p.is_dir() {
            files(&p, out);
        }
        out.push(p);
    }
}

#[test]
fn every_path_the_architecture_names_exists() {
    let root = root();
    let doc = root.join("docs/ARCHITECTURE.md");
    let text = std::fs::read_to_string(&doc).expect("docs/ARCHITECTURE.md");
    let mut all = Vec::new();
    files(&root, &mut all);
    let mut missing = Vec::new();
    let mut checked = 0;
    // A paragraph (or table row) at a time: a bare name belongs to the crate named before it.
    for para in items(&text) {
        let mut context: Option<PathBuf> = None;
        for s in spans(para) {
            if !is_path(&root, s) {
                continue;
            }
            checked += 1;
            let s = s.trim_end_matches('/');
            let direct = root.join(s);
            let found = if direct.exists() {
                true
            } else if s.contains('/') {
                context.as_ref().is_some_and(|c| c.join(s).exists())
            } else {
                // A bare file name: in the crate or folder last named, else anywhere.
                let within = context.clone().unwrap_or_else(|| root.clone());
                all.iter()
                    .any(|p| p.starts_with(&within) && p.file_name().is_some_and(|n| n == s))
            };
            if !found {
                missing.push(s.to_string());
            }
            if direct.exists() {
                let first = s.split('/').next().unwrap_or(s);
                if root.join(first).join("Cargo.toml").exists() {
                    context = Some(root.join(first));
                }
            }
        }
    }
    // The orchestrator's modules, as its table names them.
    let table = text
        .split("### Inside the orchestrator")
        .nth(1)
        .and_then(|t| t.split("\n## ").next())
        .expect("the section Inside the orchestrator");
    let src = root.join("orchestrator/src");
    for row in table
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| layer"))
    {
        let modules = row.split('|').nth(2).unwrap_or("");
        // A module is a name (`runner`), a folder (`failure_map/`) or a file (`frames.rs`);
        // other spans of the row (a crate, a file the module writes) are not modules.
        for m in spans(modules) {
            let m = m.trim_end_matches('/');
            let m = m.strip_suffix(".rs").unwrap_or(m);
            if !m
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
            {
                continue;
            }
            checked += 1;
            let exists = src.join(format!("{m}.rs")).exists()
                || src.join(m).join("mod.rs").exists()
                || all.iter().any(|p| {
                    p.starts_with(&src) && p.file_name().is_some_and(|n| n == &*format!("{m}.rs"))
                });
            if !exists {
                missing.push(format!("orchestrator module {m}"));
            }
        }
    }
    assert!(checked > 20, "{checked} paths: the test reads the document");
    assert!(
        missing.is_empty(),
        "docs/ARCHITECTURE.md names what does not exist: {missing:?}"
    );
}
