//! Rolling time series for the plots panel.

use nalgebra::Vector3;
use std::collections::VecDeque;
use vguide_shared::protocol::SessionState;

/// Plot window, s.
pub const PLOT_WINDOW_S: f64 = 10.0;

/// Rolling time series for the plots.
#[derive(Clone, Debug, Default)]
pub struct Plots {
    pub time_s: VecDeque<f64>,
    pub force_n: VecDeque<f64>,
    pub deviation_m: VecDeque<f64>,
    pub s_vm_m: VecDeque<f64>,
}

impl Plots {
    pub fn push(&mut self, st: &SessionState) {
        if self.time_s.back().is_some_and(|&t| st.time_s < t) {
            // The session was reset or replaced: start over.
            *self = Plots::default();
        }
        let f = Vector3::new(st.force[0], st.force[1], st.force[2]).norm();
        let dev = st.vm.map_or(0.0, |vm| {
            (Vector3::from(st.tool.position) - Vector3::from(vm.position)).norm()
        });
        self.time_s.push_back(st.time_s);
        self.force_n.push_back(f);
        self.deviation_m.push_back(dev);
        self.s_vm_m.push_back(st.vm.map_or(f64::NAN, |vm| vm.s));
        while self
            .time_s
            .front()
            .is_some_and(|&t| t < st.time_s - PLOT_WINDOW_S)
        {
            self.time_s.pop_front();
            self.force_n.pop_front();
            self.deviation_m.pop_front();
            self.s_vm_m.pop_front();
        }
    }
}
