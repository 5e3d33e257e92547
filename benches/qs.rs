//! One quasistatic step (affine γ₀ = 5·10⁻⁵ + CG or FIRE to E = 0 exactly) at N = 1024,
//! φ = 0.836, from the golden configuration golden/qs/n1024_phi0.836_seed1.data.
//! The side-by-side comparison with LAMMPS is reference/qs/bench_qs.sh.

use criterion::{criterion_group, criterion_main, Criterion};
use jamflow::io::data::read_data;
use jamflow::qs::{step, Minimizer, QsParams};
use std::hint::black_box;
use std::path::Path;

fn qs_step(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("golden/qs/n1024_phi0.836_seed1.data");
    let (sys0, _) = read_data(&path).expect("golden configuration");
    // Warm up into the steady QS regime (the first step relaxes the quench).
    let p = QsParams::default();
    let mut warm = sys0.clone();
    for k in 1..=3 {
        step(&mut warm, &p, k).unwrap();
    }
    let mut g = c.benchmark_group("qs_step_n1024_phi0.836");
    g.sample_size(20);
    for (name, m) in [("cg", Minimizer::cg()), ("fire", Minimizer::fire())] {
        let params = QsParams {
            minimizer: m,
            ..QsParams::default()
        };
        g.bench_function(name, |b| {
            b.iter_batched(
                || warm.clone(),
                |mut s| black_box(step(&mut s, &params, 4).unwrap().record.evaluations),
                criterion::BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, qs_step);
criterion_main!(benches);
