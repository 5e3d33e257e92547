//! Replays the fuzz corpora (`fuzz/corpus/geometry/`, `fuzz/corpus/data_reader/`,
//! `fuzz/corpus/dump/`, `fuzz/corpus/minimize/`)
//! and any saved findings (`fuzz/artifacts/<target>/`) through the same checks
//! the cargo-fuzz targets run ([`jamflow::fuzzing`]), on the stable toolchain, so
//! every input the fuzzers ever kept stays a regression test; and, opt-in
//! (`--ignored`), a seeded mutation fuzzer over the same checks for machines
//! without the nightly toolchain ([`mutate_corpora`]).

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

/// A fuzz check: panics exactly when an invariant is broken.
type Check = fn(&[u8]);

fn replay(target: &str, check: Check) {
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

#[test]
fn replay_dump_corpus() {
    replay("dump", jamflow::fuzzing::check_dump);
}

#[test]
fn replay_minimize_corpus() {
    replay("minimize", jamflow::fuzzing::check_minimize);
}

/// A mutation fuzzer for the stable toolchain (no coverage feedback): for
/// `JAMFLOW_FUZZ_SECONDS` seconds per target, corpus inputs (and, one time in
/// five, random bytes) get 1–7 random byte edits and go through the same checks;
/// each failing input is saved to `fuzz/artifacts/<target>/mutant-<seed>-<n>`
/// and the test fails. Opt-in (`--ignored`): a tool, not part of the suite.
/// Seeded (`JAMFLOW_FUZZ_SEED`, default 1), so a run is reproducible.
#[test]
#[ignore = "opt-in fuzzing run: JAMFLOW_FUZZ_SECONDS=600 cargo test --release --test fuzz_replay -- --ignored"]
fn mutate_corpora() {
    use rand::{RngExt, SeedableRng};
    let secs: u64 = std::env::var("JAMFLOW_FUZZ_SECONDS")
        .map(|s| {
            s.parse()
                .expect("JAMFLOW_FUZZ_SECONDS is a number of seconds")
        })
        .unwrap_or(60);
    let seed: u64 = std::env::var("JAMFLOW_FUZZ_SEED")
        .map(|s| s.parse().expect("JAMFLOW_FUZZ_SEED is an integer"))
        .unwrap_or(1);
    let targets: [(&str, Check); 4] = [
        ("geometry", jamflow::fuzzing::check_geometry),
        ("data_reader", jamflow::fuzzing::check_data_reader),
        ("dump", jamflow::fuzzing::check_dump),
        ("minimize", jamflow::fuzzing::check_minimize),
    ];
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let mut failures = Vec::new();
    for (target, check) in targets {
        let corpus: Vec<Vec<u8>> = inputs(target)
            .iter()
            .map(|p| std::fs::read(p).unwrap())
            .collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let t0 = std::time::Instant::now();
        let mut n = 0u64;
        while t0.elapsed().as_secs() < secs {
            let mut d: Vec<u8> = if rng.random_range(0..5) == 0 {
                (0..rng.random_range(1..400))
                    .map(|_| rng.random())
                    .collect()
            } else {
                corpus[rng.random_range(0..corpus.len())].clone()
            };
            for _ in 0..rng.random_range(1..8) {
                if d.is_empty() {
                    d.push(0);
                }
                let k = rng.random_range(0..d.len());
                match rng.random_range(0..4) {
                    0 => d[k] = rng.random(),
                    1 => d[k] ^= 1 << rng.random_range(0..8),
                    2 => d.insert(k, rng.random()),
                    _ => {
                        d.remove(k);
                    }
                }
            }
            n += 1;
            if std::panic::catch_unwind(|| check(&d)).is_err() {
                let path = root
                    .join("artifacts")
                    .join(target)
                    .join(format!("mutant-{seed}-{n}"));
                std::fs::write(&path, &d).unwrap();
                failures.push(path.display().to_string());
            }
        }
        eprintln!("`{target}`: {n} mutated inputs in {secs} s");
    }
    assert!(failures.is_empty(), "failing inputs saved: {failures:#?}");
}
