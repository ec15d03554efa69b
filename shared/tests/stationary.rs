//! Guides whose parameterization is stationary somewhere (dp/dt = 0 and ω = 0 at once): J_s must
//! still be the unit limit tangent there (`arc_length`), or the limit tangent at the floored
//! `chord` speed, so that the virtual mechanism can never be trapped; and nothing may be NaN or
//! infinite (`docs/guide-math.md`).

use nalgebra::{Quaternion, UnitQuaternion, Vector3, Vector6};
use proptest::prelude::*;
use vguide_shared::quat::{self, Quat};
use vguide_shared::xspline::{CHORD_MIN_NORM, CHORD_MIN_SPEED_RATIO};
use vguide_shared::{GuideSpec, KeyPoint, Parameterization, XSpline};

/// The reported trap: six collinear key points at exact binary spacings with m₁ = 3m₀, so that
/// Akima's end rule m₋₁ = 2m₀ − m₁ gives dp/dt = 0 at t = 0, and a constant orientation.
fn trap_guide(parameterization: Parameterization) -> GuideSpec {
    let dx = [0.0, 0.03125, 0.125, 0.15625, 0.28125, 0.3125];
    GuideSpec {
        key_points: dx
            .iter()
            .map(|d| {
                KeyPoint::new(
                    Vector3::new(0.25 + d, 0.125, 0.5),
                    Quaternion::new(0.0, 1.0, 0.0, 0.0),
                )
            })
            .collect(),
        lever_arm_m: 0.1,
        parameterization,
    }
}

/// |J|_L = √(|J_p|² + L²|J_ω|²).
fn metric_norm(j: &Vector6<f64>, l: f64) -> f64 {
    (j.fixed_rows::<3>(0).norm_squared() + l * l * j.fixed_rows::<3>(3).norm_squared()).sqrt()
}

/// s values to check: a dense grid, both ends, every knot, and points just beside them.
fn probe_s(x: &XSpline, dense: usize) -> Vec<f64> {
    let smax = x.s_max();
    let mut s: Vec<f64> = (0..=dense)
        .map(|k| smax * k as f64 / dense as f64)
        .collect();
    for &k in x.knot_s() {
        for d in [0.0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-4] {
            s.push(k + d);
            s.push(k - d);
        }
    }
    s.push(0.0);
    s.push(smax);
    s.into_iter().map(|v| v.clamp(0.0, smax)).collect()
}

/// The least `chord` |J_s|_L allowed at s: the floored curve speed CHORD_MIN_SPEED_RATIO·c(t)
/// (c the chord speed, ½(d_x(k−1) + d_x(k)) at key point k, linear in between) times g'(s),
/// and never below CHORD_MIN_NORM.
fn chord_floor(x: &XSpline, s: f64) -> f64 {
    let (t, dg) = x.t_of_s(s);
    let knots = x.knot_s();
    let n = knots.len() - 1;
    let d = |i: usize| knots[i + 1] - knots[i];
    let c = |k: usize| match k {
        0 => d(0),
        k if k == n => d(n - 1),
        k => 0.5 * (d(k - 1) + d(k)),
    };
    let i = (t as usize).min(n - 1);
    let u = t - i as f64;
    (CHORD_MIN_SPEED_RATIO * ((1.0 - u) * c(i) + u * c(i + 1)) * dg).max(CHORD_MIN_NORM)
}

/// Checks every sample of `x`; returns the smallest and largest metric |J_s| and, for `chord`,
/// the smallest ratio |J_s|/[`chord_floor`].
fn check_samples(x: &XSpline, dense: usize) -> Result<(f64, f64, f64), String> {
    let l = x.lever_arm_m();
    let (mut lo, mut hi, mut ratio) = (f64::INFINITY, 0.0f64, f64::INFINITY);
    for s in probe_s(x, dense) {
        let smp = x.sample(s);
        let finite = smp.t.is_finite()
            && smp.position.iter().all(|v| v.is_finite())
            && smp.orientation.coords.iter().all(|v| v.is_finite())
            && smp.jacobian.iter().all(|v| v.is_finite());
        if !finite {
            return Err(format!("non-finite sample at s = {s}: {smp:?}"));
        }
        let (t, dg) = x.t_of_s(s);
        if !(t.is_finite() && dg.is_finite() && dg >= 0.0) {
            return Err(format!("t_of_s({s}) = ({t}, {dg})"));
        }
        let n = metric_norm(&smp.jacobian, l);
        lo = lo.min(n);
        hi = hi.max(n);
        ratio = ratio.min(n / chord_floor(x, s));
    }
    Ok((lo, hi, ratio))
}

#[test]
fn reported_trap_guide_has_a_unit_tangent_at_its_start() {
    let x = XSpline::new(&trap_guide(Parameterization::ArcLength)).unwrap();
    let smp = x.sample(0.0);
    // The limit tangent: p(u) = p₀ + m₀u² on the first segment, so +x.
    let j = smp.jacobian;
    assert!(j.norm() > 0.0, "J_s(0) = {j:?}");
    assert!(
        (metric_norm(&j, 0.1) - 1.0).abs() < 1e-12,
        "|J_s(0)| = {}",
        j.norm()
    );
    assert!(
        (j - Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0)).norm() < 1e-12,
        "{j:?}"
    );
    // It agrees with the tangent just inside the guide.
    let inside = x.sample(1e-9).jacobian;
    assert!((inside - j).norm() < 1e-6, "{inside:?} vs {j:?}");
    let (lo, hi, _) = check_samples(&x, 4000).unwrap();
    assert!(
        (lo - 1.0).abs() < 1e-9 && (hi - 1.0).abs() < 1e-9,
        "|J_s| ∈ [{lo}, {hi}]"
    );

    // `chord`: the limit tangent at 5 % of the chord speed at key point 0 (d_x = 1/32 m per
    // unit t) times g'(0).
    let c = XSpline::new(&trap_guide(Parameterization::Chord)).unwrap();
    let jc = c.sample(0.0).jacobian;
    let want = CHORD_MIN_SPEED_RATIO * 0.03125 * c.t_of_s(0.0).1;
    assert!(want > 0.05, "{want}");
    assert!(
        (jc - Vector6::new(want, 0.0, 0.0, 0.0, 0.0, 0.0)).norm() < 1e-12,
        "{jc:?}"
    );
    let (lo, _, ratio) = check_samples(&c, 4000).unwrap();
    assert!(
        ratio >= 1.0 - 1e-9 && lo > 0.05,
        "chord |J_s| down to {lo} (ratio {ratio})"
    );
}

#[test]
fn projection_leaves_a_stationary_end() {
    for param in [Parameterization::ArcLength, Parameterization::Chord] {
        let x = XSpline::new(&trap_guide(param)).unwrap();
        // A pose 2 cm along the guide, 3 mm off it: the warm start from s = 0 must reach it
        // (with J_s(0) = 0 the gradient vanished there and the projection stayed at 0).
        let p = Vector3::new(0.27, 0.128, 0.5);
        let q = Quaternion::new(0.0, 1.0, 0.0, 0.0);
        let local = x.project_local(&p, &q, 0.0);
        let global = x.project_global(&p, &q);
        assert!(local.distance_m.is_finite() && global.distance_m.is_finite());
        assert!(
            (local.distance_m - 0.003).abs() < 1e-9,
            "{param:?}: {local:?}"
        );
        assert!(
            (local.s - global.s).abs() < 1e-8,
            "{param:?}: {local:?} {global:?}"
        );
        let (ps, _) = x.pose(local.s);
        assert!((ps.x - 0.27).abs() < 1e-9, "{param:?}: {ps:?}");
        // Exactly at the stationary end, the projection of the end itself stays there.
        let end = x.project_local(&Vector3::new(0.25, 0.125, 0.5), &q, 0.0);
        assert!(
            end.s.abs() < 1e-9 && end.distance_m < 1e-9,
            "{param:?}: {end:?}"
        );
    }
}

/// Segment lengths (m, before scaling by the direction) of one trap-prone layout.
#[derive(Clone, Debug)]
enum Layout {
    /// m₁ = 3m₀ at the start, random steps after.
    Start,
    /// m_{N−3} = 3m_{N−2} at the far end.
    End,
    /// Both ends (the reported guide's structure).
    BothEnds,
    /// Steps (3a, 3a, a, 3a, 3a): Akima gives d = 3a at both knots of the short segment, so
    /// dp/du = 3a(1 − 2u)² has a double zero inside it (X'' = 0, X''' ≠ 0 there).
    Stall,
    /// Out and back over the same key points: dp/dt = 0 and ω = 0 at the turning knot.
    Palindrome,
    /// Constant position, orientations out and back: a stationary rotation at the turning knot.
    OrientationPalindrome,
}

#[derive(Clone, Debug)]
struct Case {
    layout: Layout,
    /// Collinear (all steps along `dir`) or a bent random walk after the stationary part.
    collinear: bool,
    /// Exact binary step units (multiples of 1/64 m) or random ones.
    binary: bool,
    units: Vec<u32>,
    random_steps: Vec<(f64, f64, f64, f64)>,
    turns: Vec<(f64, f64, f64, f64)>,
    dir: (f64, f64, f64),
    lever: f64,
    turn_outside: bool,
}

fn case_strategy() -> impl Strategy<Value = Case> {
    (
        prop_oneof![
            Just(Layout::Start),
            Just(Layout::End),
            Just(Layout::BothEnds),
            Just(Layout::Stall),
            Just(Layout::Palindrome),
            Just(Layout::OrientationPalindrome),
        ],
        any::<bool>(),
        any::<bool>(),
        prop::collection::vec(1u32..16, 8),
        prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, 0.01f64..0.08), 8),
        prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, 0.05f64..0.6), 8),
        (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0),
        0.03f64..0.3,
        any::<bool>(),
    )
        .prop_map(
            |(layout, collinear, binary, units, random_steps, turns, dir, lever, turn_outside)| {
                Case {
                    layout,
                    collinear,
                    binary,
                    units,
                    random_steps,
                    turns,
                    dir,
                    lever,
                    turn_outside,
                }
            },
        )
}

fn rotate_by(turn: (f64, f64, f64, f64), q: &Quat) -> Quat {
    let (ax, ay, az, ang) = turn;
    let axis = Vector3::new(ax + 1e-3, ay, az).normalize();
    *(UnitQuaternion::from_scaled_axis(axis * ang) * UnitQuaternion::new_unchecked(*q)).quaternion()
}

impl Case {
    /// The step direction: an exact axis-aligned binary direction, or a random unit vector
    /// (then m₁ = 3m₀ holds only to rounding and the end derivative is ≈ 1e-17, not 0).
    fn direction(&self) -> Vector3<f64> {
        if self.binary {
            Vector3::new(0.5, -0.25, 0.125)
        } else {
            Vector3::new(self.dir.0 + 1e-3, self.dir.1, self.dir.2).normalize()
        }
    }

    fn unit(&self, k: usize) -> f64 {
        if self.binary {
            self.units[k % self.units.len()] as f64 / 64.0
        } else {
            self.random_steps[k % self.random_steps.len()].3
        }
    }

    /// A step that is not along `dir` (the bent part of a non-collinear guide).
    fn free_step(&self, k: usize) -> Vector3<f64> {
        if self.collinear {
            return self.direction() * self.unit(k + 3);
        }
        let (x, y, z, len) = self.random_steps[k % self.random_steps.len()];
        Vector3::new(x, y, z + 1e-3).normalize() * len
    }

    fn spec(&self, parameterization: Parameterization) -> GuideSpec {
        let d = self.direction();
        let q0 = *UnitQuaternion::from_euler_angles(3.1, 0.1, 0.2).quaternion();
        let mut steps: Vec<Vector3<f64>> = Vec::new();
        // Orientation change per step (None: unchanged, as a stationary point needs ω = 0).
        let mut turn: Vec<bool> = Vec::new();
        match self.layout {
            Layout::Start => {
                let a = self.unit(0);
                steps.extend([d * a, d * (3.0 * a)]);
                turn.extend([false, self.turn_outside]);
                for k in 0..3 {
                    steps.push(self.free_step(k));
                    turn.push(self.turn_outside);
                }
            }
            Layout::End => {
                for k in 0..3 {
                    steps.push(self.free_step(k));
                    turn.push(self.turn_outside);
                }
                let a = self.unit(0);
                steps.extend([d * (3.0 * a), d * a]);
                turn.extend([self.turn_outside, false]);
            }
            Layout::BothEnds => {
                let (a, b) = (self.unit(0), self.unit(1));
                steps.extend([d * a, d * (3.0 * a), d * self.unit(2), d * (3.0 * b), d * b]);
                turn.extend([false; 5]);
            }
            Layout::Stall => {
                let a = self.unit(0);
                for m in [3.0, 3.0, 1.0, 3.0, 3.0] {
                    steps.push(d * (m * a));
                    turn.push(false);
                }
                if !self.collinear {
                    steps.push(self.free_step(0));
                    turn.push(self.turn_outside);
                }
            }
            Layout::Palindrome | Layout::OrientationPalindrome => {}
        }
        let mut kps = Vec::new();
        match self.layout {
            Layout::Palindrome | Layout::OrientationPalindrome => {
                // Half a guide, then the same key points in reverse.
                let moves = matches!(self.layout, Layout::Palindrome);
                let mut p = Vector3::new(0.4, 0.0, 0.3);
                let mut q = q0;
                let mut half = vec![KeyPoint::new(p, q)];
                for k in 0..3 {
                    if moves {
                        p += self.free_step(k);
                    }
                    if !moves || self.turn_outside {
                        q = rotate_by(self.turns[k], &q);
                    }
                    half.push(KeyPoint::new(p, q));
                }
                kps.extend(half.iter().copied());
                kps.extend(half.iter().rev().skip(1).copied());
            }
            _ => {
                let mut p = Vector3::new(0.4, 0.0, 0.3);
                let mut q = q0;
                kps.push(KeyPoint::new(p, q));
                for (k, (step, turns)) in steps.iter().zip(&turn).enumerate() {
                    p += step;
                    if *turns {
                        q = rotate_by(self.turns[k % self.turns.len()], &q);
                    }
                    kps.push(KeyPoint::new(p, q));
                }
            }
        }
        GuideSpec {
            key_points: kps,
            lever_arm_m: self.lever,
            parameterization,
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 192, ..ProptestConfig::default() })]

    #[test]
    fn jacobian_never_vanishes_on_trap_prone_guides(case in case_strategy()) {
        let x = XSpline::new(&case.spec(Parameterization::ArcLength)).unwrap();
        let (lo, hi, _) = check_samples(&x, 1500).map_err(TestCaseError::fail)?;
        prop_assert!((lo - 1.0).abs() < 1e-6 && (hi - 1.0).abs() < 1e-6,
            "arc_length |J_s| ∈ [{lo}, {hi}]");
        let c = XSpline::new(&case.spec(Parameterization::Chord)).unwrap();
        let (lo, hi, ratio) = check_samples(&c, 1500).map_err(TestCaseError::fail)?;
        prop_assert!(lo >= CHORD_MIN_NORM * (1.0 - 1e-9) && ratio >= 1.0 - 1e-9 && hi.is_finite(),
            "chord |J_s| ∈ [{lo}, {hi}], |J_s|/floor ≥ {ratio}");
        // Projections stay finite and never increase the distance from the start.
        for guide in [&x, &c] {
            for k in 0..=4 {
                let s0 = guide.s_max() * k as f64 / 4.0;
                let (p, q) = guide.pose((s0 + 0.3 * guide.s_max()).min(guide.s_max()));
                let p = p + Vector3::new(0.002, -0.001, 0.003);
                let (ps, qs) = guide.pose(s0);
                let d0 = guide.pose_distance(&p, &q, &ps, &qs);
                let pr = guide.project_local(&p, &q, s0);
                prop_assert!(pr.s.is_finite() && pr.distance_m.is_finite());
                prop_assert!(pr.distance_m <= d0 + 1e-12, "{pr:?} from {d0}");
                // The global projection is a local minimum (a warm start from it does not
                // improve it), and within the sampling's resolution of the local one's result:
                // on these guides (sharp turns, cusps, overlapping branches) two minima can lie
                // closer together than its samples.
                let g = guide.project_global(&p, &q);
                prop_assert!(g.s.is_finite() && g.distance_m.is_finite());
                let again = guide.project_local(&p, &q, g.s);
                prop_assert!(again.distance_m >= g.distance_m - 1e-12, "{g:?} → {again:?}");
                prop_assert!(g.distance_m <= pr.distance_m + 1e-3, "{g:?} vs {pr:?}");
            }
        }
    }

    /// Away from the stationary points, J_s is still the derivative of the pose.
    #[test]
    fn jacobian_matches_central_differences_on_trap_prone_guides(
        case in case_strategy(),
        u in 0.0f64..1.0,
        chord in any::<bool>(),
    ) {
        let param = if chord { Parameterization::Chord } else { Parameterization::ArcLength };
        let x = XSpline::new(&case.spec(param)).unwrap();
        let h = 1e-7;
        let s = h + (x.s_max() - 2.0 * h) * u;
        let j = x.sample(s).jacobian;
        let (p0, q0) = x.pose(s - h);
        let (p1, q1) = x.pose(s + h);
        let dp = (p1 - p0) / (2.0 * h);
        let w = quat::rotation_vector(&(q1 * quat::conj(&q0))) / (2.0 * h);
        let fd = Vector6::new(dp.x, dp.y, dp.z, w.x, w.y, w.z);
        let l = x.lever_arm_m();
        // Skip the neighbourhoods of cusps (where J_s flips) and of chord's floor.
        let jump = x.sample(s - 2.0 * h).jacobian - x.sample(s + 2.0 * h).jacobian;
        let near_cusp = jump.norm() > 1e-3;
        let floored = chord && metric_norm(&fd, l) < 1.5 * chord_floor(&x, s);
        if !near_cusp && !floored {
            prop_assert!((j - fd).norm() < 1e-5 * (1.0 + j.norm()),
                "J {j:?} vs FD {fd:?} at s={s}");
        }
    }
}
