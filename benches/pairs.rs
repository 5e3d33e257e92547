//! Criterion benches of the static core: one force evaluation (energy, forces,
//! virial, contacts over a Verlet list) and one neighbour-list build (cell list +
//! skin 0.3), at N = 1024, 16384 and 262144, φ = 0.836, sheared (strain 0.3).
//!
//! Configuration: `System::bidisperse(1024, 0.836, 1)` quenched with FIRE, then
//! an affine shear of 0.3 and `replicate(k)` for k = 1, 4, 16 (exact periodic
//! copies: the same local structure at every N). `benches/lammps_side_by_side.sh`
//! runs LAMMPS's pair computation on the same configuration.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use jamflow::minimize::Fire;
use jamflow::neighbors::{Method, NeighborList};
use jamflow::potential::{evaluate, Harmonic};
use jamflow::quench::quench;
use jamflow::System;
use std::hint::black_box;

fn base() -> System {
    let mut s = System::bidisperse(1024, 0.836, 1).expect("valid parameters");
    quench(&mut s, &Fire::default()).expect("quench converges");
    s.shear_affinely(0.3);
    s
}

fn benches(c: &mut Criterion) {
    let base = base();
    let mut group = c.benchmark_group("static");
    for k in [1usize, 4, 16] {
        let sys = base.replicate(k).expect("k ≥ 1");
        let n = sys.len();
        group.throughput(Throughput::Elements(n as u64));
        if n > 100_000 {
            group.sample_size(10);
        }
        let mut list =
            NeighborList::new(&sys, Method::Verlet { skin: 0.3 }).expect("box large enough");
        group.bench_with_input(BenchmarkId::new("forces", n), &sys, |b, sys| {
            b.iter(|| black_box(evaluate(sys, list.pairs(), Harmonic::default(), false)))
        });
        group.bench_with_input(BenchmarkId::new("neighbor_build", n), &sys, |b, sys| {
            b.iter(|| list.rebuild(black_box(sys)).expect("rebuild"))
        });
    }
    group.finish();
}

criterion_group!(static_core, benches);
criterion_main!(static_core);
