//! Forward kinematics of a robot: the end pose of a three-segment spline robot (segments bent
//! 80–110°, turned 60° to each other, 10 mm connectors), with its accuracy against a 4 096-step
//! reference printed first; and the same for PCC segments.
//!
//! `cargo bench -p softkin --bench fk`

use criterion::{criterion_group, criterion_main, Criterion};
use softkin::rmf_at;
use softkin::{
    CcArc, Chain, Configuration, HermiteSpline, Mounting, Point3, UnitVector3, Vector3,
    CHAIN_FRAME_STEPS,
};
use std::hint::black_box;

fn spline(tip: [f64; 3], tangent: [f64; 3], m0: f64, m1: f64) -> Configuration {
    Configuration::Hermite(HermiteSpline::new(
        Point3::from(tip),
        UnitVector3::new_normalize(Vector3::from(tangent)),
        m0,
        m1,
    ))
}

fn bench(c: &mut Criterion) {
    let mounting = Mounting {
        twist: std::f64::consts::PI / 3.0,
        offset: 0.01,
    }
    .frame();
    let splines = Chain::new(
        vec![
            spline([0.045, 0.02, 0.07], [0.9, 0.3, 0.2], 0.11, 0.09),
            spline([0.06, -0.03, 0.05], [0.7, -0.6, -0.3], 0.1, 0.12),
            spline([-0.02, 0.065, 0.06], [-0.4, 0.9, -0.1], 0.12, 0.08),
        ],
        vec![mounting; 2],
    )
    .unwrap();
    // The reference: plain double reflection in 4 096 steps per segment.
    let mut reference = softkin::Frame::identity();
    for (k, c) in splines.segments().iter().enumerate() {
        if k > 0 {
            reference *= splines.mountings()[k - 1];
        }
        if let Configuration::Hermite(h) = c {
            reference *= rmf_at(h, 1.0, 4096);
        }
    }
    let got = splines.end_pose();
    println!(
        "spline robot end frame at {CHAIN_FRAME_STEPS}, {} and {} steps, extrapolated: {:.2e} rad, {:.2e} m from the 4096-step reference",
        2 * CHAIN_FRAME_STEPS,
        4 * CHAIN_FRAME_STEPS,
        got.rotation.angle_to(&reference.rotation),
        (got.translation.vector - reference.translation.vector).norm()
    );
    let arcs = Chain::new(
        (0..3)
            .map(|k| {
                Configuration::Pcc(CcArc {
                    kappa: 15.0 + k as f64,
                    phi: 0.4 * k as f64,
                    length: 0.1,
                })
            })
            .collect(),
        vec![mounting; 2],
    )
    .unwrap();
    let mut group = c.benchmark_group("fk end pose, 3 segments");
    group.bench_function("hermite", |b| b.iter(|| black_box(&splines).end_pose()));
    group.bench_function("pcc", |b| b.iter(|| black_box(&arcs).end_pose()));
    // A control loop: new configurations each tick, set in place.
    let mut chain = splines.clone();
    let configs: Vec<Configuration> = splines.segments().to_vec();
    group.bench_function("hermite, set 3 segments + end pose", |b| {
        b.iter(|| {
            for (k, c) in configs.iter().enumerate() {
                chain.set_segment(k, *black_box(c)).unwrap();
            }
            chain.end_pose()
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
