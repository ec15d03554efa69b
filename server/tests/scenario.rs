//! The contour scenario of the paper's Sec. 8 (issue #6): its reference path, the 45° tool
//! rule, reachability by the default arm, and the Sec. 8.3 metrics on guides whose errors are
//! known.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use vguide_server::robot::{Kinematics, RobotModel};
use vguide_server::scenario::{ScenarioDef, TOOL_ANGLE_RAD, rule_orientation, tool_angle};
use vguide_shared::protocol::ReferenceSample;
use vguide_shared::{GuideSpec, KeyPoint, XSpline, quat};

fn contour() -> (RobotModel, ScenarioDef) {
    let model = RobotModel::ur5e();
    let sc = ScenarioDef::contour(&model);
    (model, sc)
}

fn p(r: &ReferenceSample) -> Vector3<f64> {
    Vector3::from(r.position)
}

fn q(r: &ReferenceSample) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(quat::from_wxyz(r.orientation))
}

/// Length of a polyline, m.
fn length(points: &[ReferenceSample]) -> f64 {
    points
        .windows(2)
        .map(|w| (p(&w[1]) - p(&w[0])).norm())
        .sum()
}

/// A guide through every `stride`-th reference sample (and the last), each pose transformed by
/// `f`.
fn guide_from(
    reference: &[ReferenceSample],
    stride: usize,
    f: impl Fn(&ReferenceSample) -> KeyPoint,
) -> XSpline {
    let mut kps: Vec<KeyPoint> = reference.iter().step_by(stride).map(&f).collect();
    if !(reference.len() - 1).is_multiple_of(stride)
        && let Some(last) = reference.last()
    {
        kps.push(f(last));
    }
    XSpline::new(&GuideSpec::new(kps)).expect("a valid guide")
}

fn exact(r: &ReferenceSample) -> KeyPoint {
    KeyPoint {
        position: r.position,
        orientation: r.orientation,
    }
}

#[test]
fn public_reference_is_sampled_every_5_mm_or_less_end_to_end() {
    let (_, sc) = contour();
    let public = sc.public();
    assert_eq!(public.name, "contour");
    assert_eq!(public.start_q, sc.start_q[..6]);
    let r = &public.reference;
    assert!(r.len() > 50, "{} public samples", r.len());
    for w in r.windows(2) {
        let d = (p(&w[1]) - p(&w[0])).norm();
        assert!(d <= 0.005 + 1e-9, "public samples {d} m apart");
        assert!(d > 1e-6, "duplicate public sample");
    }
    // Same path as the dense reference: same ends, same length within a chord error.
    assert_eq!(r.first(), sc.reference.first());
    assert_eq!(r.last(), sc.reference.last());
    let (dense, coarse) = (length(&sc.reference), length(r));
    assert!(
        (dense - coarse).abs() < 1e-4,
        "dense {dense} m, public {coarse} m"
    );
    // The contour is about half a metre long (three quarters of a 10 cm radius outline).
    assert!((0.45..0.55).contains(&dense), "path length {dense} m");
    // The dense reference itself is ≤ 0.5 mm apart.
    for w in sc.reference.windows(2) {
        assert!((p(&w[1]) - p(&w[0])).norm() <= 0.0005 + 1e-9);
    }
}

#[test]
fn reference_lies_on_the_part_top_within_the_board() {
    let (_, sc) = contour();
    let b = sc.board;
    assert_eq!(b.size_m[0], 0.37);
    assert_eq!(b.size_m[1], 0.37);
    assert_eq!(b.orientation, [1.0, 0.0, 0.0, 0.0]);
    let board_top = b.center[2] + b.size_m[2] / 2.0;
    for r in &sc.reference {
        let x = p(r);
        assert!(
            (x.x - b.center[0]).abs() < 0.185 && (x.y - b.center[1]).abs() < 0.185,
            "{x:?} is off the 37 × 37 cm board"
        );
        // The top edge of a 2 cm thick part standing on the board.
        assert!(
            (x.z - (board_top + 0.02)).abs() < 1e-12,
            "z = {} m, board top {board_top} m",
            x.z
        );
    }
}

#[test]
fn orientations_follow_the_45_degree_rule() {
    let (_, sc) = contour();
    let centre = Vector3::new(sc.board.center[0], sc.board.center[1], 0.0);
    let z = Vector3::z();
    let n = sc.reference.len();
    for (i, r) in sc.reference.iter().enumerate() {
        let o = q(r);
        let norm = r.orientation.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-12, "quaternion norm {norm}");
        let t = Vector3::from(r.tangent);
        assert!((t.norm() - 1.0).abs() < 1e-9, "tangent norm {}", t.norm());
        assert!(
            t.z.abs() < 1e-12,
            "the tangent of a flat edge is horizontal"
        );
        // The tangent points along the path.
        let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
        let chord = (p(&sc.reference[b]) - p(&sc.reference[a])).normalize();
        assert!(t.dot(&chord) > 0.999, "tangent {t:?} vs chord {chord:?}");
        // Tool angle 45° from the downward vertical.
        let delta = tool_angle(o.quaternion());
        assert!(
            (delta - TOOL_ANGLE_RAD).abs() < 1e-9,
            "tool angle {}°",
            delta.to_degrees()
        );
        let x_axis = o * Vector3::x();
        let tool_axis = o * Vector3::z();
        // x axis along the tangent.
        assert!((x_axis - t).norm() < 1e-9, "x {x_axis:?}, tangent {t:?}");
        // Tool axis in the plane perpendicular to the path.
        assert!(tool_axis.dot(&t).abs() < 1e-9);
        // Tilted outward: the tool points down and in, so the flange is above and outside
        // the part. The outward normal is t × z; check it against the board centre.
        let outward = t.cross(&z);
        assert!((p(r) - centre).dot(&outward) > 0.0, "t × z points outward");
        assert!(tool_axis.dot(&outward) < -0.7, "tool axis {tool_axis:?}");
        assert!(tool_axis.z < -0.7);
        // rule_orientation is the same rule.
        assert!(o.angle_to(&rule_orientation(&t)) < 1e-9);
    }
}

#[test]
fn tool_angle_measures_the_tilt_from_the_downward_vertical() {
    let down = UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
    assert!(tool_angle(down.quaternion()).abs() < 1e-9);
    for deg in [10.0f64, 45.0, 80.0, 120.0] {
        let tilted = UnitQuaternion::from_scaled_axis(Vector3::y() * deg.to_radians()) * down;
        let got = tool_angle(tilted.quaternion()).to_degrees();
        assert!((got - deg).abs() < 1e-9, "{got}° for {deg}°");
        // Spinning the tool about its own axis does not change δ.
        let spun = tilted * UnitQuaternion::from_scaled_axis(Vector3::z() * 1.0);
        assert!((tool_angle(spun.quaternion()).to_degrees() - deg).abs() < 1e-9);
    }
}

#[test]
fn the_default_arm_reaches_the_whole_path_within_its_joint_limits() {
    let (model, sc) = contour();
    let mut kin = Kinematics::default();
    // The start configuration: 3 cm above the first point, oriented by the rule.
    model.forward(&sc.start_q, &Vector3::zeros(), &mut kin);
    let first = &sc.reference[0];
    let start_err =
        (kin.world_from_tcp.translation.vector - (p(first) + Vector3::z() * 0.03)).norm();
    assert!(start_err < 1e-5, "start pose {start_err} m off");
    assert!(kin.world_from_tcp.rotation.angle_to(&q(first)) < 1e-5);
    // Inverse kinematics along the public reference, warm-started from the previous solution.
    let mut prev = sc.start_q;
    for (i, r) in sc.public().reference.iter().enumerate() {
        let target = Isometry3::from_parts(Translation3::from(p(r)), q(r));
        let sol = model
            .inverse_kinematics(&target, &prev)
            .unwrap_or_else(|| panic!("sample {i} at {:?} is unreachable", r.position));
        for (j, joint) in model.joints.iter().enumerate() {
            assert!(
                sol[j] >= joint.lower_rad && sol[j] <= joint.upper_rad,
                "joint {j} = {} rad outside its limits at sample {i}",
                sol[j]
            );
        }
        model.forward(&sol, &Vector3::zeros(), &mut kin);
        assert!((kin.world_from_tcp.translation.vector - p(r)).norm() < 1e-5);
        assert!(kin.world_from_tcp.rotation.angle_to(&q(r)) < 1e-5);
        // Same branch all along: no joint jumps between samples ≤ 5 mm apart.
        let jump = (0..model.dof())
            .map(|j| (sol[j] - prev[j]).abs())
            .fold(0.0, f64::max);
        assert!(
            jump < if i == 0 { 0.5 } else { 0.2 },
            "joint jump {jump} rad at sample {i}"
        );
        // Away from singularities: the Jacobian keeps full rank.
        let sv = kin.jacobian.singular_values();
        let smallest = sv.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(
            smallest > 1e-3,
            "near-singular at sample {i}: σ_min {smallest}"
        );
        prev = sol;
    }
}

#[test]
fn a_guide_on_the_reference_scores_zero() {
    let (_, sc) = contour();
    // Through every public sample (5 mm) and through one every 2.5 cm (a trainee's spacing).
    for stride in [10, 50] {
        let g = guide_from(&sc.reference, stride, exact);
        let m = sc.metrics(&g, Some(12.5));
        assert!(
            m.d_rmse_m < 0.0005,
            "stride {stride}: d_RMSE {} mm",
            m.d_rmse_m * 1e3
        );
        assert!(
            m.d_max_m < 0.001,
            "stride {stride}: d_max {} mm",
            m.d_max_m * 1e3
        );
        assert!(
            m.delta_rmse_rad.to_degrees() < 0.2,
            "stride {stride}: δ_RMSE {}°",
            m.delta_rmse_rad.to_degrees()
        );
        assert_eq!(m.programming_time_s, Some(12.5));
        assert_eq!(m.key_points, g.spec().key_points.len());
    }
    let g = guide_from(&sc.reference, 10, exact);
    assert!(sc.metrics(&g, None).programming_time_s.is_none());
}

#[test]
fn a_guide_1_cm_above_the_reference_is_1_cm_off() {
    let (_, sc) = contour();
    let g = guide_from(&sc.reference, 10, |r| KeyPoint {
        position: (p(r) + Vector3::z() * 0.01).into(),
        orientation: r.orientation,
    });
    let m = sc.metrics(&g, None);
    assert!(
        (m.d_rmse_m - 0.01).abs() < 0.0002,
        "d_RMSE {} mm",
        m.d_rmse_m * 1e3
    );
    assert!(
        (m.d_max_m - 0.01).abs() < 0.0005,
        "d_max {} mm",
        m.d_max_m * 1e3
    );
    assert!(m.delta_rmse_rad.to_degrees() < 0.2);
}

#[test]
fn a_guide_shifted_sideways_is_off_by_its_normal_component() {
    let (_, sc) = contour();
    // 5 mm outward along each sample's normal.
    let g = guide_from(&sc.reference, 10, |r| {
        let n = Vector3::from(r.tangent).cross(&Vector3::z());
        KeyPoint {
            position: (p(r) + n * 0.005).into(),
            orientation: r.orientation,
        }
    });
    let m = sc.metrics(&g, None);
    assert!(
        (m.d_rmse_m - 0.005).abs() < 0.0003,
        "d_RMSE {} mm",
        m.d_rmse_m * 1e3
    );
}

#[test]
fn a_tool_tilted_5_degrees_more_has_a_5_degree_error() {
    let (_, sc) = contour();
    for sign in [1.0, -1.0] {
        // Rotation about the tool x axis (the tangent) tilts the tool axis in the plane
        // perpendicular to the path: δ = 45° ± 5°.
        let g = guide_from(&sc.reference, 10, |r| {
            let tilted =
                q(r) * UnitQuaternion::from_scaled_axis(Vector3::x() * (sign * 5f64).to_radians());
            KeyPoint::new(p(r), *tilted.quaternion())
        });
        let m = sc.metrics(&g, None);
        let deg = m.delta_rmse_rad.to_degrees();
        assert!(
            (deg - 5.0).abs() < 0.05,
            "δ_RMSE {deg}° for a {sign}·5° tilt"
        );
        assert!(m.d_rmse_m < 0.0005);
    }
}
