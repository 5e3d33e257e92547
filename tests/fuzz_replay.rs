//! Replays the fuzz corpora (`fuzz/corpus/geometry/`, `fuzz/corpus/data_reader/`)
//! and any saved findings (`fuzz/artifacts/<target>/`) through the same checks
//! the cargo-fuzz targets run ([`jamflow::fuzzing`]), on the stable toolchain, so
//! every input the fuzzers ever kept stays a regression test.

use std::path::{Path, PathBuf};

/// Every regular file under `fuzz/<kind>/<target>/` for kind in corpus, artifacts.
fn inputs(target: &str) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let mut files = Vec::new();
    for kind in ["corpus", "artifacts"] {
        let dir = root.join(kind).join(target);
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries {
            let path = entry.unwrap().path();
            if path.is_file() {
                files.push(path);
            }
        }
    }
    files.sort();
    files
}

fn replay(target: &str, check: fn(&[u8])) {
    let files = inputs(target);
    assert!(
        files.len() >= 5,
        "expected a corpus for `{target}` under fuzz/corpus/{target}/ (found {} files)",
        files.len()
    );
    for path in &files {
        let data = std::fs::read(path).unwrap();
        let outcome = std::panic::catch_unwind(|| check(&data));
        assert!(
            outcome.is_ok(),
            "fuzz input {} fails the `{target}` check",
            path.display()
        );
    }
    eprintln!("replayed {} `{target}` inputs", files.len());
}

#[test]
fn replay_geometry_corpus() {
    replay("geometry", jamflow::fuzzing::check_geometry);
}

#[test]
fn replay_data_reader_corpus() {
    replay("data_reader", jamflow::fuzzing::check_data_reader);
}
