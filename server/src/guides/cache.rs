//! Built splines per `(guide, version)`: a version is validated and built once, whoever
//! asks (commit, attach, metrics, samples). Bounded by total key points, oldest dropped first,
//! so a flood of large guides cannot hold memory.

use crate::session::BuiltGuide;
use std::collections::{HashMap, VecDeque};
use std::sync::Mutex;

/// Key points the cache holds at most (≈ 1.2 kB each once built: ~120 MB worst case).
pub const CACHE_KEY_POINTS: usize = 100_000;

/// A bounded map `(guide id, version) → BuiltGuide`.
#[derive(Default)]
pub struct SplineCache {
    inner: Mutex<Inner>,
}

#[derive(Default)]
struct Inner {
    map: HashMap<(i64, u32), BuiltGuide>,
    order: VecDeque<(i64, u32)>,
    key_points: usize,
}

impl SplineCache {
    pub fn get(&self, key: (i64, u32)) -> Option<BuiltGuide> {
        self.inner
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .map
            .get(&key)
            .cloned()
    }

    /// Inserts (or replaces) an entry, then drops the oldest until within budget.
    pub fn insert(&self, g: BuiltGuide) {
        let mut inner = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let key = g.key();
        let n = g.version.key_points.len();
        if let Some(old) = inner.map.insert(key, g) {
            inner.key_points -= old.version.key_points.len();
            inner.order.retain(|k| *k != key);
        }
        inner.key_points += n;
        inner.order.push_back(key);
        while inner.key_points > CACHE_KEY_POINTS && inner.order.len() > 1 {
            let Some(oldest) = inner.order.pop_front() else {
                break;
            };
            if let Some(old) = inner.map.remove(&oldest) {
                inner.key_points -= old.version.key_points.len();
            }
        }
    }

    /// Drops every version of a guide (after a delete).
    pub fn forget(&self, id: i64) {
        let mut inner = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let removed: usize = inner
            .map
            .iter()
            .filter(|(k, _)| k.0 == id)
            .map(|(_, v)| v.version.key_points.len())
            .sum();
        inner.map.retain(|k, _| k.0 != id);
        inner.order.retain(|k| k.0 != id);
        inner.key_points -= removed;
    }

    /// Entries held (tests, metrics).
    pub fn len(&self) -> usize {
        self.inner
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .map
            .len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
