//! Criterion benches of sheared MD throughput, reported as atom-steps per second
//! (criterion's "elements/s"): N = 1024 and 16384, φ = 0.836, dt = 0.05, skin 0.3,
//! γ̇ = 10⁻⁴, for drag ν = 1 (ζ = 0.1), drag ν = 2/3, LF in contacts and LF across
//! gaps below 0.1 (ζ = 0.1). Single thread.
//!
//! Configuration: `System::bidisperse(1024, 0.836, 1)` quenched with FIRE,
//! replicated k×k (k = 1, 4: exact periodic copies, the same local structure at
//! every N), started from the streaming profile and sheared 2000 steps before
//! timing so the list and the contact network are those of a sheared state. One
//! iteration is 50 full MD steps (list checks and rebuilds included).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use jamflow::dynamics::{set_streaming_velocities, Dissipation, Md, MdParams};
use jamflow::minimize::Fire;
use jamflow::quench::quench;
use jamflow::System;
use std::hint::black_box;

const RATE: f64 = 1e-4;
const STEPS: u64 = 50;

fn base() -> System {
    let mut s = System::bidisperse(1024, 0.836, 1).expect("valid parameters");
    quench(&mut s, &Fire::default()).expect("quench converges");
    s
}

fn benches(c: &mut Criterion) {
    let base = base();
    let mut group = c.benchmark_group("md");
    for k in [1usize, 4] {
        let mut sys = base.replicate(k).expect("k ≥ 1");
        set_streaming_velocities(&mut sys, RATE, None);
        let n = sys.len();
        group.throughput(Throughput::Elements(n as u64 * STEPS));
        if n > 10_000 {
            group.sample_size(20);
        }
        for (name, diss) in [
            ("drag_nu1", Dissipation::Drag { zeta: 0.1, nu: 1.0 }),
            (
                "drag_nu2_3",
                Dissipation::Drag {
                    zeta: 0.1,
                    nu: 2.0 / 3.0,
                },
            ),
            ("lf", Dissipation::lf(0.1)),
            // LF across gaps below 0.1 (the reproduce study's LF): more pairs
            // damped than in contact.
            (
                "lf_gap0.1",
                Dissipation::Lf {
                    zeta: 0.1,
                    gap: 0.1,
                },
            ),
        ] {
            let mut md = Md::new(sys.clone(), MdParams::new(0.05, RATE, diss)).expect("valid run");
            md.run(2000, |_| Ok(())).expect("stable warm-up");
            group.bench_function(BenchmarkId::new(name, n), |b| {
                b.iter(|| {
                    for _ in 0..STEPS {
                        md.step().expect("stable run");
                    }
                    black_box(md.sample().sigma())
                })
            });
        }
    }
    group.finish();
}

criterion_group!(md, benches);
criterion_main!(md);
