//! A short fuzz pass (proptest): the scene-document parser and the snapshot reader never
//! panic, whatever they are given — random bytes, random documents, mutated valid files.

mod common;
use common::cli::*;
use proptest::prelude::*;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const KEYS: &[&str] = &[
    "seed", "domain", "lx", "silica", "packing", "contact", "damping", "joint", "abrade", "pressure", "units", "x",
];

fn json_value() -> impl Strategy<Value = serde_json::Value> {
    let leaf = prop_oneof![
        Just(serde_json::Value::Null),
        any::<bool>().prop_map(serde_json::Value::from),
        any::<f64>().prop_map(|x| serde_json::json!(x)),
        any::<i64>().prop_map(serde_json::Value::from),
        "[a-z]{0,6}".prop_map(serde_json::Value::from),
    ];
    leaf.prop_recursive(3, 24, 6, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(serde_json::Value::from),
            prop::collection::vec((prop::sample::select(KEYS), inner), 0..5)
                .prop_map(|kv| serde_json::Value::Object(kv.into_iter().map(|(k, v)| (k.to_string(), v)).collect())),
        ]
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn scene_parser_never_panics_on_bytes(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.json");
        std::fs::write(&p, &bytes).unwrap();
        let _ = ssdem::scene::resolve(None, &[p.as_path()], &[]);
    }

    #[test]
    fn scene_parser_never_panics_on_documents(doc in json_value(), sets in prop::collection::vec("[a-z._]{0,20}=[-0-9a-z.e\"{}]{0,10}", 0..3)) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.json");
        std::fs::write(&p, doc.to_string()).unwrap();
        let _ = ssdem::scene::resolve(None, &[p.as_path()], &sets);
        let mut base = ssdem::scene::Scene::default().to_value();
        ssdem::scene::merge_patch(&mut base, &doc);
        let _ = ssdem::scene::merge::from_value(base, "fuzz");
    }
}

/// Runs `ssdem inspect` on a file; returns Some((exit code, stderr)) unless it hangs past the limit.
///
/// Stderr is drained on its own thread (a chatty child must not block on a full pipe) and read
/// as bytes: the HDF5 library may echo raw bytes of a corrupted file in its messages.
fn inspect(path: &str) -> Option<(i32, String)> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_ssdem"))
        .args(["inspect", path])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut pipe = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        use std::io::Read;
        let mut err = Vec::new();
        let _ = pipe.read_to_end(&mut err);
        String::from_utf8_lossy(&err).into_owned()
    });
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let err = reader.join().unwrap();
            return Some((status.code().unwrap_or(-1), err));
        }
        if start.elapsed() > Duration::from_secs(20) {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn snapshot_reader_never_panics_on_mutated_files() {
    let (dir, c) = tiny_chain();
    let good = std::fs::read(&c).unwrap();
    let hangs = std::cell::Cell::new(0);
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases: 48,
        failure_persistence: None,
        ..ProptestConfig::default()
    });
    let strategy = (
        prop::collection::vec((0..good.len(), any::<u8>()), 1..24),
        prop::option::of(0..good.len()),
    );
    let path = dir.path().join("mutant.h5").display().to_string();
    runner
        .run(&strategy, |(flips, cut)| {
            let mut bytes = good.clone();
            for (at, b) in flips {
                bytes[at] = b;
            }
            if let Some(n) = cut {
                bytes.truncate(n);
            }
            std::fs::write(&path, &bytes).unwrap();
            match inspect(&path) {
                Some((code, err)) => {
                    prop_assert!(code != 101 && !err.contains("panicked"), "ssdem panicked: {err}");
                }
                None => hangs.set(hangs.get() + 1),
            }
            Ok(())
        })
        .unwrap();
    if hangs.get() > 0 {
        eprintln!("{} mutated files made the HDF5 library hang (killed after 20 s)", hangs.get());
    }
    // the unmutated file still reads
    assert!(ssdem(&["inspect", &c.display().to_string()]).contains("compact"));
}
