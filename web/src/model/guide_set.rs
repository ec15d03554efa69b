//! The session's guide set as the viewer knows it (docs/blending.md): every member evaluated
//! for drawing, and each member's weight over the last seconds for the weights plot.

use super::{GuideView, PLOT_WINDOW_S};
use nalgebra::Vector3;
use std::collections::VecDeque;
use vguide_shared::protocol::{BlendParams, ClusterOutcome, GuideRef, GuideVersion, SessionState};

/// Colours of the set's members, in their order (RGB, 0‥1).
pub const MEMBER_COLORS: [[f32; 3]; 8] = [
    [0.95, 0.62, 0.10],
    [0.20, 0.62, 0.95],
    [0.55, 0.80, 0.25],
    [0.85, 0.35, 0.85],
    [0.20, 0.80, 0.75],
    [0.95, 0.35, 0.35],
    [0.65, 0.55, 0.95],
    [0.85, 0.80, 0.30],
];

/// One member: its version evaluated, and its weight history `(session time s, w)`.
#[derive(Clone, Debug)]
pub struct SetMember {
    pub view: GuideView,
    pub weights: VecDeque<[f64; 2]>,
}

/// The guide set (empty when the session follows one guide).
#[derive(Clone, Debug, Default)]
pub struct GuideSetView {
    pub members: Vec<SetMember>,
    pub params: Option<BlendParams>,
    /// The library the set was attached from: "finish" clusters the demonstration into it.
    pub library: Option<i64>,
    /// How the last demonstration finished into the library was clustered, and the version
    /// it made.
    pub last_cluster: Option<(GuideRef, ClusterOutcome)>,
}

impl GuideSetView {
    /// Whether the session follows a set.
    pub fn is_active(&self) -> bool {
        !self.members.is_empty()
    }

    /// A new set (or a member's new version): members already evaluated at the same
    /// version are kept, and so is the weight history of every guide still in the set.
    pub fn replace(
        &mut self,
        guides: Vec<GuideVersion>,
        params: BlendParams,
        library: Option<i64>,
    ) {
        if library != self.library {
            self.last_cluster = None;
        }
        self.library = library;
        let mut old = std::mem::take(&mut self.members);
        self.members = guides
            .into_iter()
            .map(
                |v| match old.iter().position(|m| m.view.version.id == v.id) {
                    Some(i) => {
                        let mut m = old.swap_remove(i);
                        if m.view.version.version != v.version {
                            m.view = GuideView::new(v);
                        }
                        m
                    }
                    None => SetMember {
                        view: GuideView::new(v),
                        weights: VecDeque::new(),
                    },
                },
            )
            .collect();
        self.params = Some(params);
    }

    /// Back to one guide.
    pub fn clear(&mut self) {
        *self = Self::default();
    }

    /// Records the weights of a state frame.
    pub fn observe(&mut self, st: &SessionState) {
        let Some(b) = &st.blend else {
            return;
        };
        for m in &mut self.members {
            if m.weights.back().is_some_and(|p| st.time_s < p[0]) {
                m.weights.clear();
            }
            let w = b
                .guides
                .iter()
                .find(|g| g.id == m.view.version.id)
                .map_or(0.0, |g| g.weight);
            m.weights.push_back([st.time_s, w]);
            while m
                .weights
                .front()
                .is_some_and(|p| p[0] < st.time_s - PLOT_WINDOW_S)
            {
                m.weights.pop_front();
            }
        }
    }

    /// Index of the member that is guide `id`.
    pub fn index_of(&self, id: i64) -> Option<usize> {
        self.members.iter().position(|m| m.view.version.id == id)
    }
}

/// The position of a drawn guide at path parameter `s` (its samples are uniform in s over
/// [0, s_max]; linear between them).
pub fn position_at(view: &GuideView, s: f64) -> Option<Vector3<f64>> {
    let n = view.samples.len();
    let s_max = view.version.s_max;
    if n < 2 || s_max.is_nan() || s_max <= 0.0 || !s.is_finite() {
        return None;
    }
    let u = (s / s_max).clamp(0.0, 1.0) * (n - 1) as f64;
    let i = (u.floor() as usize).min(n - 2);
    let f = u - i as f64;
    Some(view.samples[i].0 * (1.0 - f) + view.samples[i + 1].0 * f)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fixtures;

    #[test]
    fn members_keep_their_history_across_a_new_version_and_positions_interpolate() {
        let v1 = fixtures::version(1, 0.0);
        let mut v2 = fixtures::version(1, 0.05);
        v2.id = 2;
        let mut set = GuideSetView::default();
        set.replace(vec![v1.clone(), v2.clone()], BlendParams::default(), None);
        assert!(set.is_active());
        set.members[1].weights.push_back([0.5, 0.25]);
        let mut v2b = v2.clone();
        v2b.version = 2;
        set.replace(vec![v1.clone(), v2b], BlendParams::default(), None);
        assert_eq!(set.members[1].view.version.version, 2);
        assert_eq!(set.members[1].weights.len(), 1);
        assert_eq!(set.index_of(2), Some(1));
        let g = &set.members[0].view;
        let start = position_at(g, 0.0).unwrap();
        let end = position_at(g, g.version.s_max).unwrap();
        assert!((start - g.version.key_points[0].p()).norm() < 1e-9);
        assert!((end - g.version.key_points.last().unwrap().p()).norm() < 1e-9);
        set.clear();
        assert!(!set.is_active());
    }
}
