//! A mesh travels only when its version changes (schemas/WIRE.md "Values"): the orchestrator
//! reads the solid's triangles once per mesh version, and sets them on the mapper once per
//! version, while the nodes move every coupling step. Checked on Case A2.1's PFEM solid from
//! its log, at rest (one mesh for the whole run) and made to remesh at every step that
//! distorts an element (`solid.numerics.remesh_quality = 1`), where a stale mesh would be
//! refused by the mapper (a field of another version) and stop the run.

mod common;
use common::*;
use schemas::{Call, Reply, ReplyData, Request, Value};
use std::collections::BTreeMap;
use std::path::Path;

/// For each mesh version the solid reported (its `nodes` field's), how many of the solid's
/// replies carried `triangles` of that version, and how many mapper sets carried
/// `solid_triangles` of it.
fn meshes_in_log(log: &Path) -> BTreeMap<u64, (usize, usize)> {
    let (messages, complete) = orchestrator::recorder::read_log(log).expect("log readable");
    assert!(complete, "{} is closed", log.display());
    let mut per_version: BTreeMap<u64, (usize, usize)> = BTreeMap::new();
    for m in &messages {
        if m.topic == "/solid/reply" {
            let Ok(Reply {
                ok: Some(ReplyData::Values { values }),
                ..
            }) = schemas::wire::decode::<Reply>(&m.data)
            else {
                continue;
            };
            if let Some(Value::Field(nodes)) = values.get("nodes") {
                per_version.entry(nodes.mesh_version).or_default();
            }
            if let Some(Value::Indices(t)) = values.get("triangles") {
                per_version.entry(t.mesh_version).or_default().0 += 1;
            }
        } else if m.topic == "/mapper/call" {
            let Ok(request) = schemas::wire::decode::<Request>(&m.data) else {
                continue;
            };
            if let Call::Set { values } = request.call {
                if let Some(Value::Indices(t)) = values.get("solid_triangles") {
                    per_version.entry(t.mesh_version).or_default().1 += 1;
                }
            }
        }
    }
    per_version
}

fn run_a2_1(dir: &Path, extra: &[&str]) -> BTreeMap<u64, (usize, usize)> {
    let case = workspace_root().join("cases/a2_1.toml");
    let out = dir.join("out");
    let mut args = vec![
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--set",
        "case.end_time=1.0",
    ];
    args.extend_from_slice(extra);
    let o = run_orchestrator(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    assert_eq!(s["coupling"]["solid_steps"], 10, "{s}");
    meshes_in_log(&out.join("run.mcap"))
}

#[test]
fn the_solid_mesh_travels_once_per_version() {
    let dir = tempfile::tempdir().unwrap();
    let at_rest = run_a2_1(&dir.path().join("rest"), &[]);
    assert_eq!(
        at_rest.len(),
        1,
        "a resting body keeps its mesh: {at_rest:?}"
    );
    for (v, (read, set)) in &at_rest {
        assert_eq!(
            (*read, *set),
            (1, 1),
            "version {v}: read and set once in 10 coupling steps"
        );
    }

    let remeshing = run_a2_1(
        &dir.path().join("remesh"),
        &["--set", "solid.numerics.remesh_quality=1.0"],
    );
    assert!(
        remeshing.len() > 1,
        "the body remeshed at least once: {remeshing:?}"
    );
    let newest = *remeshing.keys().last().unwrap();
    for (v, (read, set)) in &remeshing {
        // The mesh of the run's last step is read with the last row for a next step that
        // never comes: it reaches no mapper.
        let sets = if *v == newest { 0..=1 } else { 1..=1 };
        assert!(
            *read == 1 && sets.contains(set),
            "version {v}: each mesh read from the solid and set on the mapper once: {remeshing:?}"
        );
    }
}
