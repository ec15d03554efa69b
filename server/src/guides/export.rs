//! A guide version for other controllers: dense samples at a fixed step in s, the key points
//! with their s, t and tangents, and the parameterization (docs/export.md). Pure functions of
//! a built guide; the HTTP side (`api/export.rs`) runs them on the compute pool.

use super::GuidesError;
use crate::session::BuiltGuide;
use std::fmt::Write as _;
use vguide_shared::protocol::{
    ExportKeyPoint, GUIDE_EXPORT_FORMAT, GUIDE_EXPORT_FORMAT_VERSION, GuideExport, GuideSamplePoint,
};
use vguide_shared::quat;

/// Smallest and largest `step_m`, m.
pub const STEP_RANGE_M: (f64, f64) = (1e-4, 1.0);
/// Most samples in one export (a 100 m guide at 1 mm).
pub const MAX_EXPORT_SAMPLES: usize = 100_000;

/// s = 0, step, 2·step, …, and s_max last (the last interval may be shorter). Errors name
/// `step_m`: outside [`STEP_RANGE_M`], or more than [`MAX_EXPORT_SAMPLES`] samples.
pub fn export_s_values(s_max_m: f64, step_m: f64) -> Result<Vec<f64>, GuidesError> {
    let (lo, hi) = STEP_RANGE_M;
    if !(step_m.is_finite() && (lo..=hi).contains(&step_m)) {
        return Err(GuidesError::invalid(
            "step_m",
            format!("must be within {lo} ‥ {hi} m, got {step_m}"),
        ));
    }
    // Whole steps strictly inside [0, s_max), then s_max itself. A step that lands within
    // 1e-9·step of s_max is s_max (no sliver interval from rounding).
    let whole = (s_max_m / step_m * (1.0 - 1e-9)).ceil().max(1.0) as usize;
    if whole + 1 > MAX_EXPORT_SAMPLES {
        return Err(GuidesError::invalid(
            "step_m",
            format!(
                "{step_m} m gives {} samples on a {s_max_m} m guide; at most \
                 {MAX_EXPORT_SAMPLES} (use a larger step)",
                whole + 1
            ),
        ));
    }
    let mut s: Vec<f64> = (0..whole).map(|k| k as f64 * step_m).collect();
    s.push(s_max_m);
    Ok(s)
}

/// The export of `g` at `s_values` (from [`export_s_values`], with its `step_m`).
pub fn export(g: &BuiltGuide, step_m: f64, s_values: &[f64]) -> GuideExport {
    let spline = &g.active.spline;
    let point = |s: f64| {
        let smp = spline.sample(s);
        GuideSamplePoint {
            s: smp.s,
            t: smp.t,
            position: smp.position.into(),
            orientation: quat::to_wxyz(&smp.orientation),
            jacobian: smp.jacobian.into(),
        }
    };
    let key_points = spline
        .spec()
        .key_points
        .iter()
        .zip(spline.knot_s())
        .enumerate()
        .map(|(index, (kp, &s))| ExportKeyPoint {
            index,
            s,
            t: index as f64,
            position: kp.position,
            orientation: kp.orientation,
            jacobian: point(s).jacobian,
        })
        .collect();
    let v = &g.version;
    GuideExport {
        format: GUIDE_EXPORT_FORMAT.into(),
        format_version: GUIDE_EXPORT_FORMAT_VERSION,
        id: v.id,
        version: v.version,
        name: v.name.clone(),
        parameterization: v.parameterization,
        lever_arm_m: spline.lever_arm_m(),
        s_max: spline.s_max(),
        step_m,
        quaternion_order: "wxyz".into(),
        key_points,
        samples: s_values.iter().map(|&s| point(s)).collect(),
    }
}

/// The CSV columns (docs/export.md): one row per key point (`kind = key_point`), then one per
/// sample (`kind = sample`, `index` counting samples).
pub const CSV_HEADER: &str =
    "kind,index,s,t,x_m,y_m,z_m,qw,qx,qy,qz,js_x,js_y,js_z,js_rx,js_ry,js_rz";

/// The CSV form: three `#` comment lines (format, guide, parameters), the header, key point
/// rows, sample rows. Numbers are written in Rust's shortest round-trip form, so a reader
/// that parses them as f64 gets the JSON's values bit for bit.
pub fn to_csv(e: &GuideExport) -> String {
    let mut out = String::with_capacity(200 * (e.samples.len() + e.key_points.len() + 4));
    // The name is the only free text: quotes, commas and line breaks stay out of the comment.
    let name: String = e
        .name
        .chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect();
    let _ = writeln!(out, "# {} {}", e.format, e.format_version);
    let _ = writeln!(out, "# guide {} version {} name {name:?}", e.id, e.version);
    let _ = writeln!(
        out,
        "# parameterization {} lever_arm_m {} s_max {} step_m {} quaternion_order {}",
        e.parameterization.as_str(),
        e.lever_arm_m,
        e.s_max,
        e.step_m,
        e.quaternion_order
    );
    let _ = writeln!(out, "{CSV_HEADER}");
    let mut row = |kind: &str, index: usize, s: f64, t: f64, p: &[f64], q: &[f64], j: &[f64]| {
        let _ = write!(out, "{kind},{index},{s},{t}");
        for x in p.iter().chain(q).chain(j) {
            let _ = write!(out, ",{x}");
        }
        out.push('\n');
    };
    for k in &e.key_points {
        row(
            "key_point",
            k.index,
            k.s,
            k.t,
            &k.position,
            &k.orientation,
            &k.jacobian,
        );
    }
    for (i, p) in e.samples.iter().enumerate() {
        row(
            "sample",
            i,
            p.s,
            p.t,
            &p.position,
            &p.orientation,
            &p.jacobian,
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn s_values_end_at_s_max_with_the_step_between() {
        let s = export_s_values(0.1, 0.03).unwrap();
        assert_eq!(s.len(), 5);
        assert_eq!(s[0], 0.0);
        assert!((s[3] - 0.09).abs() < 1e-15);
        assert_eq!(*s.last().unwrap(), 0.1);
        // An exact multiple: no sliver interval at the end.
        let s = export_s_values(0.3, 0.1).unwrap();
        assert_eq!(s.len(), 4, "{s:?}");
        assert_eq!(*s.last().unwrap(), 0.3);
        // A step longer than the guide: the two ends.
        assert_eq!(export_s_values(0.05, 0.5).unwrap(), vec![0.0, 0.05]);
    }

    #[test]
    fn bad_steps_name_the_field() {
        for step in [0.0, -1.0, f64::NAN, f64::INFINITY, 5e-5, 1.5] {
            let e = export_s_values(1.0, step).unwrap_err();
            assert!(
                matches!(&e, GuidesError::InvalidInput { field, .. } if field == "step_m"),
                "{step}: {e}"
            );
        }
        // 100 m at 0.1 mm: a million samples.
        assert!(export_s_values(100.0, 1e-4).is_err());
        assert!(export_s_values(9.0, 1e-4).is_ok());
    }
}
