//! Per-phase RTI latency: preparation (linearization and QP assembly or
//! condensing) and feedback (insert the state, solve the QP, take the step)
//! for S5, S1 and S2 on every QP path. `cargo bench -p ocp-benches`.

use criterion::{criterion_group, criterion_main, Criterion};
use ocp_benches::{s1, s2, s5, PATHS};
use ocp_runtime::{OcpModel, RtiSolver};
use std::hint::black_box;
use std::time::{Duration, Instant};

fn phases<M: OcpModel>(c: &mut Criterion, name: &str, path: &str, make: impl Fn() -> (RtiSolver<M>, Vec<f64>)) {
    let mut g = c.benchmark_group(format!("{name}/{path}"));
    g.sample_size(30).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    let (mut s, x) = make();
    g.bench_function("prepare", |b| b.iter(|| s.prepare().unwrap()));
    let (mut s, x2) = make();
    let _ = x;
    g.bench_function("feedback", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                s.prepare().unwrap();
                let t = Instant::now();
                black_box(s.feedback(&x2).unwrap());
                total += t.elapsed();
            }
            total
        })
    });
    g.finish();
}

fn bench(c: &mut Criterion) {
    for (label, form, kind) in PATHS {
        phases(c, "s5", label, || s5(form, kind));
        phases(c, "s1", label, || s1(form, kind));
        phases(c, "s2", label, || s2(form, kind));
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
