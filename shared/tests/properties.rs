//! Property tests of the XSpline, projection and editing (issue #2, Tests).

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use proptest::prelude::*;
use vguide_shared::quat::{self, Quat};
use vguide_shared::{GuideSpec, KeyPoint, Parameterization, XSpline, refine_positions};

/// A random but physically sensible guide: a random walk in position (2–8 cm steps) and in
/// orientation (≤ 0.5 rad per step), 2–12 key points.
fn guide_strategy() -> impl Strategy<Value = GuideSpec> {
    guide_strategy_n(2)
}

fn guide_strategy_n(min_n: usize) -> impl Strategy<Value = GuideSpec> {
    (
        min_n..12,
        prop::collection::vec(
            (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, 0.02f64..0.08),
            12,
        ),
        prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, 0.0f64..0.5), 12),
        0.05f64..0.3,
        any::<bool>(),
    )
        .prop_map(|(n, steps, turns, lever, chord)| {
            let mut p = Vector3::new(0.4, 0.0, 0.3);
            let mut q = UnitQuaternion::from_euler_angles(3.1, 0.1, 0.2);
            let mut kps = Vec::with_capacity(n);
            for i in 0..n {
                kps.push(KeyPoint::new(p, *q.quaternion()));
                let (x, y, z, len) = steps[i];
                let dir = Vector3::new(x, y, z + 1e-3);
                p += dir.normalize() * len;
                let (ax, ay, az, ang) = turns[i];
                let axis = Vector3::new(ax + 1e-3, ay, az).normalize();
                q = UnitQuaternion::from_scaled_axis(axis * ang) * q;
            }
            GuideSpec {
                key_points: kps,
                lever_arm_m: lever,
                parameterization: if chord {
                    Parameterization::Chord
                } else {
                    Parameterization::ArcLength
                },
            }
        })
}

fn same_rotation(a: &Quat, b: &Quat) -> f64 {
    quat::angle_between(a, b)
}

fn fd_jacobian(x: &XSpline, s: f64, h: f64) -> [f64; 6] {
    let (p0, q0) = x.pose(s - h);
    let (p1, q1) = x.pose(s + h);
    let dp = (p1 - p0) / (2.0 * h);
    let w = quat::rotation_vector(&(q1 * quat::conj(&q0))) / (2.0 * h);
    [dp.x, dp.y, dp.z, w.x, w.y, w.z]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn passes_through_every_key_point(spec in guide_strategy()) {
        let x = XSpline::new(&spec).unwrap();
        for (kp, &s) in spec.key_points.iter().zip(x.knot_s()) {
            let (p, q) = x.pose(s);
            prop_assert!((p - kp.p()).norm() < 1e-9, "position at s={s}");
            prop_assert!(same_rotation(&q, &kp.q()) < 1e-9, "orientation at s={s}");
        }
    }

    #[test]
    fn velocities_are_continuous_at_interior_knots(spec in guide_strategy()) {
        let x = XSpline::new(&spec).unwrap();
        let n = x.knot_s().len();
        for &s in &x.knot_s()[1..n - 1] {
            let eps = 1e-12;
            let a = x.sample(s - eps).jacobian;
            let b = x.sample(s + eps).jacobian;
            prop_assert!((a - b).norm() < 1e-6 * (1.0 + a.norm()), "J_s jumps at s={s}: {a:?} vs {b:?}");
        }
    }

    #[test]
    fn arc_length_has_unit_metric_speed(mut spec in guide_strategy()) {
        spec.parameterization = Parameterization::ArcLength;
        let x = XSpline::new(&spec).unwrap();
        let l = spec.lever_arm_m;
        let m = 400;
        for k in 0..=m {
            let s = x.s_max() * k as f64 / m as f64;
            let j = x.sample(s).jacobian;
            let norm = (j.fixed_rows::<3>(0).norm_squared() + l * l * j.fixed_rows::<3>(3).norm_squared()).sqrt();
            prop_assert!((norm - 1.0).abs() < 1e-6, "metric |J_s| = {norm} at s = {s} (s_max {})", x.s_max());
        }
    }

    #[test]
    fn jacobian_matches_central_differences(spec in guide_strategy(), u in 0.0f64..1.0) {
        let x = XSpline::new(&spec).unwrap();
        let h = 1e-6;
        let s = h + (x.s_max() - 2.0 * h) * u;
        let j = x.sample(s).jacobian;
        let fd = fd_jacobian(&x, s, h);
        for r in 0..6 {
            prop_assert!((j[r] - fd[r]).abs() < 1e-5 * (1.0 + j.norm()), "row {r}: {} vs {} at s={s}", j[r], fd[r]);
        }
    }

    #[test]
    fn projection_finds_the_dense_scan_minimum(
        spec in guide_strategy(),
        u in 0.0f64..1.0,
        off in prop::array::uniform3(-0.05f64..0.05),
        rot in prop::array::uniform3(-0.3f64..0.3),
    ) {
        let x = XSpline::new(&spec).unwrap();
        let (p, q) = x.pose(u * x.s_max());
        let p = p + Vector3::from(off);
        let q: Quat = quat::exp(&(Vector3::from(rot) * 0.5)) * q;
        let m = 4000;
        let (mut best_d, mut best_s) = (f64::INFINITY, 0.0);
        for k in 0..=m {
            let s = x.s_max() * k as f64 / m as f64;
            let (ps, qs) = x.pose(s);
            let d = x.pose_distance(&p, &q, &ps, &qs);
            if d < best_d { best_d = d; best_s = s; }
        }
        let global = x.project_global(&p, &q);
        prop_assert!(global.distance_m <= best_d + 1e-9, "global {} vs dense {} (s {} vs {})", global.distance_m, best_d, global.s, best_s);
        let warm = x.project_local(&p, &q, best_s);
        prop_assert!(warm.distance_m <= best_d + 1e-12, "warm {} vs dense {}", warm.distance_m, best_d);
    }

    #[test]
    fn refinement_is_local_and_passes_through_the_portion_ends(
        spec in guide_strategy_n(4),
        lo in 0.0f64..0.9,
        width in 0.1f64..1.0,
        off in prop::array::uniform3(-0.03f64..0.03),
        alpha in 0.5f64..4.0,
    ) {
        let x = XSpline::new(&spec).unwrap();
        let hi = (lo + width).min(1.0);
        // A new portion: the guide between lo and hi, pushed sideways by `off`, 6 poses.
        let portion: Vec<KeyPoint> = (0..6).map(|k| {
            let s = x.s_max() * (lo + (hi - lo) * k as f64 / 5.0);
            let (p, q) = x.pose(s);
            KeyPoint::new(p + Vector3::from(off), q)
        }).collect();
        let before = spec.clone();
        let result = refine_positions(&x, &portion, alpha, alpha);
        prop_assert_eq!(&before, &spec, "refinement mutated its input");
        // A refinement may legitimately be rejected as invalid (e.g. a deformed neighbour
        // landing on the portion); it must then say why, never panic.
        let (new_spec, report) = match result {
            Ok(v) => v,
            Err(vguide_shared::GuideError::CoincidentKeyPoints { .. }) => return Ok(()),
            Err(e) => return Err(TestCaseError::fail(format!("unexpected refinement error: {e}"))),
        };
        let new = XSpline::new(&new_spec).unwrap();
        // X'_1 and X'_2 are on the new guide.
        for end in [portion[0], portion[5]] {
            let pr = new.project_global(&end.p(), &end.q());
            prop_assert!(pr.distance_m < 1e-9, "portion end is {} m off the new guide", pr.distance_m);
        }
        // Key points beyond the radii are untouched, bit for bit.
        let (i1, i2) = (report.first_replaced, report.last_replaced);
        let s = x.knot_s();
        for i in 0..i1 {
            if (s[i] - s[i1]).abs() >= report.radii_m[0] {
                prop_assert_eq!(new_spec.key_points[i], spec.key_points[i]);
            }
        }
        let shift = i1 + portion.len();
        for i in i2 + 1..spec.key_points.len() {
            if (s[i] - s[i2]).abs() >= report.radii_m[1] {
                prop_assert_eq!(new_spec.key_points[shift + i - i2 - 1], spec.key_points[i]);
            }
        }
    }

    #[test]
    fn editing_never_mutates_its_input(spec in guide_strategy(), i in 0usize..12, d in prop::array::uniform3(-0.05f64..0.05)) {
        let i = i % spec.key_points.len();
        let before = spec.clone();
        let mut kp = spec.key_points[i];
        kp.position = (kp.p() + Vector3::from(d)).into();
        let _ = spec.with_key_point_moved(i, kp);
        let _ = spec.with_key_point_inserted(i, kp);
        let _ = spec.with_key_point_deleted(i);
        let x = XSpline::new(&spec).unwrap();
        let _ = vguide_shared::refine_orientation(&x, 0.5 * x.s_max(), [0.0, 1.0, 0.0, 0.0], 0.01);
        prop_assert_eq!(before, spec);
    }
}

#[test]
fn orientation_refinement_replaces_or_inserts() {
    let kps: Vec<KeyPoint> = (0..5)
        .map(|i| {
            KeyPoint::new(
                Vector3::new(0.1 * i as f64, 0.0, 0.3),
                Quaternion::new(0.0, 1.0, 0.0, 0.0),
            )
        })
        .collect();
    let spec = GuideSpec::new(kps);
    let x = XSpline::new(&spec).unwrap();
    let taught = quat::to_wxyz(
        &(quat::exp(&Vector3::new(0.0, 0.1, 0.0)) * Quaternion::new(0.0, 1.0, 0.0, 0.0)),
    );
    // Near key point 2 (s = 0.2): replaced.
    let (new, edit) = vguide_shared::refine_orientation(&x, 0.205, taught, 0.01).unwrap();
    assert_eq!(edit, vguide_shared::OrientationEdit::Replaced { index: 2 });
    assert_eq!(new.key_points.len(), 5);
    assert_eq!(new.key_points[2].orientation, taught);
    assert_eq!(new.key_points[2].position, spec.key_points[2].position);
    // Between key points: inserted at index 3 with the position on the guide.
    let (new, edit) = vguide_shared::refine_orientation(&x, 0.25, taught, 0.01).unwrap();
    assert_eq!(edit, vguide_shared::OrientationEdit::Inserted { index: 3 });
    assert_eq!(new.key_points.len(), 6);
    assert!((new.key_points[3].p() - Vector3::new(0.25, 0.0, 0.3)).norm() < 1e-9);
}

#[test]
fn phase_two_gives_orientations_to_nearby_key_points_instead_of_near_duplicates() {
    // Key points 10 cm apart: a person teaching "at" key point 2 by eye is a few cm off.
    let kps: Vec<KeyPoint> = (0..5)
        .map(|i| {
            KeyPoint::new(
                Vector3::new(0.1 * i as f64, 0.0, 0.3),
                Quaternion::new(0.0, 1.0, 0.0, 0.0),
            )
        })
        .collect();
    let x = XSpline::new(&GuideSpec::new(kps)).unwrap();
    let q = |a: f64| {
        quat::to_wxyz(
            &(quat::exp(&Vector3::new(0.0, a, 0.0)) * Quaternion::new(0.0, 1.0, 0.0, 0.0)),
        )
    };
    // 2.2 cm from key point 2 (capture radius ¼ · 10 cm): replaced, not inserted.
    // 0.25 and 0.256 (midway, 6 mm apart): one inserted key point, the later sample wins.
    let taught = [(0.222, q(0.1)), (0.25, q(0.2)), (0.256, q(0.3))];
    let (new, edits) = vguide_shared::teach_orientations(&x, &taught, 0.01).unwrap();
    assert_eq!(new.key_points.len(), 6, "{edits:?}");
    assert_eq!(
        edits[0],
        vguide_shared::OrientationEdit::Replaced { index: 2 }
    );
    assert_eq!(
        edits[1],
        vguide_shared::OrientationEdit::Inserted { index: 3 }
    );
    assert_eq!(
        edits[2],
        vguide_shared::OrientationEdit::Replaced { index: 3 }
    );
    assert_eq!(new.key_points[2].orientation, q(0.1));
    assert_eq!(new.key_points[3].orientation, q(0.3));
}
