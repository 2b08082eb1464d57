//! Per-phase RTI latency: preparation (linearization, QP assembly or
//! condensing, and for the Riccati IPM its start point and first
//! factorization), feedback (insert the state, solve the QP, take the step),
//! the linearization, assembly and QP solve inside them, and shift, for S5,
//! S1, S2 and S3 on every QP path; with the Riccati IPM also the
//! advanced-step split (`prepare-advanced`, `feedback-advanced`); and one
//! update of the relative-localization MHEs (N_E = 20 and 30), whole and
//! split (`prepare-update` is both halves, `finish-update` the second).
//! `cargo bench -p ocp-benches`.

use criterion::{criterion_group, criterion_main, Criterion};
use generated_examples::models::{RelativeMhe20, RelativeMhe30};
use ocp_benches::{cart_pole, chain5, crane, cstr, mhe, obstacle, obstacle_exact, paths, quadrotor, race_car, s1, s2, s3, s5};
use ocp_runtime::{OcpModel, RtiSolver};
use std::hint::black_box;
use std::time::{Duration, Instant};

/// Criterion runs a benchmark's routine only when its name passes the
/// filter, so each solver is built on its routine's first call: a filtered
/// run (`-- s1/sparse-riccati/feedback`) sets up only what it measures,
/// not every group's clarabel solvers.
fn built<T>(cell: &mut Option<T>, make: impl FnOnce() -> T) -> &mut T {
    cell.get_or_insert_with(make)
}

fn phases<M: OcpModel>(c: &mut Criterion, name: &str, path: &str, make: impl Fn() -> (RtiSolver<M>, Vec<f64>)) {
    let mut g = c.benchmark_group(format!("{name}/{path}"));
    g.sample_size(30).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    let mut cell = None;
    g.bench_function("prepare", |b| {
        let (s, _) = built(&mut cell, &make);
        b.iter(|| s.prepare().unwrap())
    });
    let mut cell = None;
    g.bench_function("feedback", |b| {
        let (s, x) = built(&mut cell, &make);
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                s.prepare().unwrap();
                let t = Instant::now();
                black_box(s.feedback(x).unwrap());
                total += t.elapsed();
            }
            total
        })
    });
    // The phases inside those two, from the solver's own timers: the model
    // and its Jacobians, the QP's assembly (condensing, or the IPM's start
    // point and first factorization), and the QP solve.
    let mut cell = None;
    let mut inner = |name: &str, pick: fn(&ocp_runtime::Timings) -> Duration| {
        g.bench_function(name, |b| {
            let (s, x) = built(&mut cell, &make);
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    s.prepare().unwrap();
                    black_box(s.feedback(x).unwrap());
                    total += pick(&s.timings());
                }
                total
            })
        });
    };
    inner("linearize", |t| t.linearize);
    inner("assemble", |t| t.condense);
    inner("qp", |t| t.qp);
    let mut cell = None;
    g.bench_function("shift", |b| {
        let (s, _) = built(&mut cell, &make);
        b.iter(|| s.shift())
    });
    // The advanced-step split (Riccati IPM only): the preparation with the
    // QP solved at a predicted state, and the feedback's tangent step to a
    // state 1e-3 away from it.
    if path == "sparse-riccati" {
        let mut cell = None;
        g.bench_function("prepare-advanced", |b| {
            let (s, x) = built(&mut cell, &make);
            b.iter(|| s.prepare_advanced(x).unwrap())
        });
        let mut cell = None;
        g.bench_function("feedback-advanced", |b| {
            let (s, x) = built(&mut cell, &make);
            let measured: Vec<f64> = x.iter().map(|v| v + 1e-3).collect();
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    s.prepare_advanced(x).unwrap();
                    let t = Instant::now();
                    black_box(s.feedback(&measured).unwrap());
                    total += t.elapsed();
                }
                total
            })
        });
    }
    g.finish();
}

fn mhe_update<M: OcpModel>(c: &mut Criterion, name: &str) {
    let mut g = c.benchmark_group(name);
    g.sample_size(30).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    let mut cell = None;
    g.bench_function("update", |b| {
        let (m, y, u) = built(&mut cell, || mhe::<M>(40));
        b.iter(|| black_box(m.update(Some(y), Some(u)).unwrap()))
    });
    // The split update: its first half with the input reading, and its
    // second, the tangent step to a measurement 1 cm / 0.01 rad away from
    // the prediction.
    let mut cell = None;
    g.bench_function("prepare-update", |b| {
        let (m, y, u) = built(&mut cell, || mhe::<M>(40));
        b.iter(|| {
            m.prepare_update(Some(u)).unwrap();
            black_box(m.finish_update(Some(y)).unwrap())
        })
    });
    let mut cell = None;
    g.bench_function("finish-update", |b| {
        let (m, y, u) = built(&mut cell, || mhe::<M>(40));
        let off = [y[0] + 0.01, y[1] + 0.01, y[2] - 0.01];
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                m.prepare_update(Some(u)).unwrap();
                let t = Instant::now();
                black_box(m.finish_update(Some(&off)).unwrap());
                total += t.elapsed();
            }
            total
        })
    });
    g.finish();
}

fn bench(c: &mut Criterion) {
    for (label, qp) in paths() {
        phases(c, "s5", label, || s5(qp.clone()));
        phases(c, "s1", label, || s1(qp.clone()));
        phases(c, "s2", label, || s2(qp.clone()));
        phases(c, "s3", label, || s3(qp.clone()));
        phases(c, "obstacle", label, || obstacle(qp.clone()));
        phases(c, "cart-pole", label, || cart_pole(qp.clone()));
        phases(c, "obstacle-exact", label, || obstacle_exact(qp.clone()));
        phases(c, "cstr", label, || cstr(qp.clone()));
        phases(c, "chain5", label, || chain5(qp.clone()));
        phases(c, "race-car", label, || race_car(qp.clone()));
        phases(c, "quadrotor", label, || quadrotor(qp.clone()));
        phases(c, "crane", label, || crane(qp.clone()));
    }
    mhe_update::<RelativeMhe20>(c, "mhe-s1");
    mhe_update::<RelativeMhe30>(c, "mhe-s2");
}

criterion_group!(benches, bench);
criterion_main!(benches);
