//! Target `guide`: guide JSON → validate → build → sample → project → edit → refine.
//!
//! Input: a [`GuideSpec`] as JSON (the body of `POST /api/v1/guides` without `name`), then
//! optional control bytes (`check::Control`) choosing sample parameters, probe poses, the key point
//! to edit and the refinement's portion and factors. Probe poses stay within ±1 km of the
//! guide's key points: the server bounds hand positions, so projections never see more.

use crate::check::{Control, Finding, finite, finite_q, finite_v3};
use nalgebra::Vector3;
use vguide_shared::quat::{self, Quat};
use vguide_shared::{GuideSpec, KeyPoint, XSpline, refine_orientation, refine_positions};

/// Edits and refinements built and sampled per input (bounds the time of one run).
const MAX_DERIVED_GUIDES: usize = 6;

pub fn run(data: &[u8]) -> Result<(), Finding> {
    let mut stream = serde_json::Deserializer::from_slice(data).into_iter::<GuideSpec>();
    let Some(Ok(spec)) = stream.next() else {
        return Ok(());
    };
    let mut ctl = Control::new(&data[stream.byte_offset()..]);
    let validated = spec.validated();
    let base = match (XSpline::new(&spec), validated) {
        (Ok(x), Ok(_)) => x,
        (Err(_), Err(_)) => return Ok(()),
        (built, valid) => {
            return Err(Finding(format!(
                "validation and build disagree: build {:?}, validation {:?}",
                built.err(),
                valid.err()
            )));
        }
    };
    check_spline("base guide", &base, &mut ctl)?;
    project(&base, &mut ctl)?;

    let n = base.spec().key_points.len();
    let index = usize::from(ctl.byte()) % (n + 1);
    let moved = perturbed(&base, index.min(n - 1), &mut ctl);
    let mut derived = vec![
        base.spec().with_key_point_moved(index, moved),
        base.spec().with_key_point_inserted(index, moved),
        base.spec().with_key_point_deleted(index),
    ];
    let portion: Vec<KeyPoint> = (0..1 + usize::from(ctl.byte() % 5))
        .map(|_| {
            let i = usize::from(ctl.byte()) % n;
            perturbed(&base, i, &mut ctl)
        })
        .collect();
    let (alpha_1, alpha_2) = (alpha(&mut ctl), alpha(&mut ctl));
    let refined = refine_positions(&base, &portion, alpha_1, alpha_2);
    if let Ok((_, report)) = &refined {
        finite("refine_positions radii_m", report.radii_m.iter())?;
    }
    derived.push(refined.map(|(spec, _)| spec));
    let s = ctl.signed() * 1.5 * base.s_max();
    let q = perturbed(&base, 0, &mut ctl).orientation;
    let threshold_m = ctl.scale();
    derived.push(refine_orientation(&base, s, q, threshold_m).map(|(spec, _)| spec));
    for (k, spec) in derived.into_iter().take(MAX_DERIVED_GUIDES).enumerate() {
        let Ok(spec) = spec else { continue };
        let x = XSpline::new(&spec)
            .map_err(|e| Finding(format!("edit {k} gave a spec that does not build: {e}")))?;
        check_spline(&format!("edit {k}"), &x, &mut ctl)?;
    }
    Ok(())
}

fn alpha(ctl: &mut Control<'_>) -> f64 {
    match ctl.byte() % 4 {
        0 => 1.0,
        1 => ctl.scale(),
        2 => ctl.raw().abs(),
        _ => 1.0 + 10.0 * ctl.unit(),
    }
}

/// Key point `i` moved by a control-chosen offset and rotation.
fn perturbed(x: &XSpline, i: usize, ctl: &mut Control<'_>) -> KeyPoint {
    let kp = x.spec().key_points[i];
    let scale = ctl.scale();
    let dp = Vector3::new(ctl.signed(), ctl.signed(), ctl.signed()) * scale;
    let dr = Vector3::new(ctl.signed(), ctl.signed(), ctl.signed()) * (4.0 * ctl.unit());
    let q: Quat = quat::exp(&(dr * 0.5)) * kp.q();
    KeyPoint::new(kp.p() + dp, q.normalize())
}

/// Samples at every knot, between knots, at the ends, past them and at control-chosen s.
fn check_spline(what: &str, x: &XSpline, ctl: &mut Control<'_>) -> Result<(), Finding> {
    let s_max = x.s_max();
    if !(s_max.is_finite() && s_max > 0.0) {
        return Err(Finding(format!("{what}: s_max = {s_max}")));
    }
    finite(&format!("{what}: knot_s"), x.knot_s().iter())?;
    let knots = x.knot_s();
    let mut at: Vec<f64> = knots.to_vec();
    at.extend(knots.windows(2).map(|w| 0.5 * (w[0] + w[1])));
    at.extend(knots.windows(2).map(|w| w[0] + 1e-9 * (w[1] - w[0])));
    at.extend([-1.0, s_max * (1.0 + 1e-12), s_max + 1.0, f64::MIN_POSITIVE]);
    at.extend((0..4).map(|_| ctl.unit() * s_max));
    for s in at {
        let g = x.sample(s);
        let ctx = format!("{what}: sample({s})");
        finite(&ctx, [g.s, g.t].iter())?;
        finite_v3(&format!("{ctx}.position"), &g.position)?;
        finite_q(&format!("{ctx}.orientation"), &g.orientation)?;
        finite(&format!("{ctx}.jacobian"), g.jacobian.iter())?;
        let (p, q) = x.pose(s);
        finite_v3(&format!("{what}: pose({s}).position"), &p)?;
        finite_q(&format!("{what}: pose({s}).orientation"), &q)?;
        let (t, dt) = x.t_of_s(s);
        finite(&format!("{what}: t_of_s({s})"), [t, dt].iter())?;
    }
    Ok(())
}

/// Projects key points, points between them and perturbed poses, globally and locally.
fn project(x: &XSpline, ctl: &mut Control<'_>) -> Result<(), Finding> {
    let n = x.spec().key_points.len();
    let mut probes: Vec<(Vector3<f64>, Quat)> = x
        .spec()
        .key_points
        .iter()
        .map(|kp| (kp.p(), kp.q()))
        .collect();
    for _ in 0..4 {
        let i = usize::from(ctl.byte()) % n;
        let kp = perturbed(x, i, ctl);
        probes.push((kp.p(), kp.q()));
    }
    for (p, q) in probes {
        let s_init = ctl.signed() * 1.5 * x.s_max();
        for (kind, pr) in [
            ("project_global", x.project_global(&p, &q)),
            ("project_local", x.project_local(&p, &q, s_init)),
        ] {
            finite(&format!("{kind} at {p:?}"), [pr.s, pr.distance_m].iter())?;
            if !(0.0..=x.s_max()).contains(&pr.s) || pr.distance_m < 0.0 {
                return Err(Finding(format!(
                    "{kind} at {p:?}: s = {} outside [0, {}] or distance {} < 0",
                    pr.s,
                    x.s_max(),
                    pr.distance_m
                )));
            }
        }
        let (gp, gq) = x.pose(ctl.unit() * x.s_max());
        finite("pose_distance", [x.pose_distance(&p, &q, &gp, &gq)].iter())?;
    }
    Ok(())
}
