//! Criterion benchmarks of the guide math (issue #2 goals on the 2-core CI machine:
//! pose + J_s ≤ 150 ns, build of 100 keys ≤ 50 µs chord / ≤ 200 µs arc_length,
//! warm projection ≤ 1 µs).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{UnitQuaternion, Vector3};
use std::hint::black_box;
use vguide_shared::{GuideSpec, KeyPoint, Parameterization, XSpline, refine_positions};

/// A contour-like guide: n key points on a wavy loop ~1 cm apart, tool tilted and turning
/// with the tangent, as recorded in a teaching session.
fn contour(n: usize, parameterization: Parameterization) -> GuideSpec {
    let key_points = (0..n)
        .map(|i| {
            let a = i as f64 * 0.05;
            let r = 0.15 + 0.02 * (3.0 * a).sin();
            let p = Vector3::new(
                0.45 + r * a.cos(),
                r * a.sin(),
                0.1 + 0.01 * (2.0 * a).cos(),
            );
            let q = UnitQuaternion::from_euler_angles(std::f64::consts::PI - 0.3 * a.sin(), 0.2, a);
            KeyPoint::new(p, *q.quaternion())
        })
        .collect();
    GuideSpec {
        key_points,
        lever_arm_m: 0.1,
        parameterization,
    }
}

/// x % 1.0 for 0 ≤ x < 2⁶³, bit for bit (both are exact), without the ~20 ns libm `fmod` call
/// that would otherwise be a sixth of what `pose_and_jacobian` measures.
#[inline(always)]
fn frac(x: f64) -> f64 {
    x - (x as u64) as f64
}

fn bench(c: &mut Criterion) {
    for param in [Parameterization::Chord, Parameterization::ArcLength] {
        let name = param.as_str();
        let x = XSpline::new(&contour(100, param)).unwrap();
        let smax = x.s_max();
        let mut k = 0u64;
        c.bench_function(&format!("{name}/pose_and_jacobian"), |b| {
            b.iter(|| {
                // Golden-ratio stride over [0, s_max]: no cache-friendly repetition.
                k = k.wrapping_add(1);
                let s = smax * frac(k as f64 * 0.618_033_988_75);
                black_box(x.sample(black_box(s)))
            })
        });
        let mut group = c.benchmark_group(format!("{name}/build"));
        for n in [10usize, 100, 1000] {
            let spec = contour(n, param);
            group.bench_with_input(BenchmarkId::from_parameter(n), &spec, |b, spec| {
                b.iter(|| XSpline::new(black_box(spec)).unwrap())
            });
        }
        group.finish();
        // Warm projection: the tool 5 mm and 0.05 rad off the guide, started 1 mm (in s) away,
        // as when the guide is re-projected under a moving arm.
        let targets: Vec<_> = (0..64)
            .map(|i| {
                let s = smax * (i as f64 + 0.5) / 64.0;
                let (p, q) = x.pose(s);
                let q = UnitQuaternion::from_scaled_axis(Vector3::new(0.05, 0.0, 0.0))
                    * UnitQuaternion::new_unchecked(q);
                (s, p + Vector3::new(0.003, -0.004, 0.0), *q.quaternion())
            })
            .collect();
        let mut i = 0usize;
        c.bench_function(&format!("{name}/project_warm"), |b| {
            b.iter(|| {
                i = (i + 1) % targets.len();
                let (s, p, q) = &targets[i];
                black_box(x.project_local(p, q, s + 0.001))
            })
        });
        c.bench_function(&format!("{name}/project_global_100"), |b| {
            b.iter(|| {
                i = (i + 1) % targets.len();
                let (_, p, q) = &targets[i];
                black_box(x.project_global(p, q))
            })
        });
        // Sec. 7.2 refinement: a 10-pose portion over 20 % of the guide, 1 cm off.
        let portion: Vec<KeyPoint> = (0..10)
            .map(|k| {
                let (p, q) = x.pose(smax * (0.4 + 0.2 * k as f64 / 9.0));
                KeyPoint::new(p + Vector3::new(0.0, 0.0, 0.01), q)
            })
            .collect();
        c.bench_function(&format!("{name}/refine_100"), |b| {
            b.iter(|| refine_positions(&x, black_box(&portion), 3.0, 3.0).unwrap())
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
