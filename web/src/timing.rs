//! Frame timing shown in `vguideStatus` and the pause before the next routine frame.

/// Smoothed frame interval and CPU time, the first frame with state, and the pacing.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameTiming {
    /// `performance.now()` when the first state frame arrived, ms.
    pub first_frame_ms: Option<f64>,
    /// Frames drawn.
    pub render_frames: u64,
    /// Smoothed time between two frames, ms.
    pub frame_interval_ms: f64,
    last_frame_ms: f64,
    /// Smoothed CPU time of `logic` + `ui`, ms.
    pub cpu_ms: f64,
    logic_start_ms: f64,
    /// The pause requested before the next routine frame, ms.
    pub pace_ms: f64,
}

impl Default for FrameTiming {
    fn default() -> Self {
        Self {
            first_frame_ms: None,
            render_frames: 0,
            frame_interval_ms: 0.0,
            last_frame_ms: 0.0,
            cpu_ms: 0.0,
            logic_start_ms: 0.0,
            pace_ms: 16.0,
        }
    }
}

impl FrameTiming {
    pub fn logic_started(&mut self, now_ms: f64) {
        self.logic_start_ms = now_ms;
    }

    /// The model has state (the first time counts).
    pub fn has_state(&mut self, now_ms: f64) {
        self.first_frame_ms.get_or_insert(now_ms);
    }

    /// `ui` started drawing a frame.
    pub fn frame_started(&mut self, now_ms: f64) {
        if self.render_frames > 0 {
            self.frame_interval_ms =
                0.9 * self.frame_interval_ms + 0.1 * (now_ms - self.last_frame_ms);
        }
        self.last_frame_ms = now_ms;
        self.render_frames += 1;
    }

    /// `ui` finished: the frame's CPU time ran from `logic_started`.
    pub fn frame_finished(&mut self, now_ms: f64) {
        self.cpu_ms = 0.9 * self.cpu_ms + 0.1 * (now_ms - self.logic_start_ms);
    }

    /// The pause before the next routine frame, ms, from the main thread's cost of a frame
    /// (`busy_ms`). State frames arrive at 60 Hz; draw them at up to 60 fps, but when frames
    /// are expensive (software WebGL) leave the main thread idle two thirds of the time, so
    /// that events (a new guide version) and input are handled at once. Input and events
    /// still repaint immediately.
    pub fn pace(&mut self, connected: bool, busy_ms: f64) -> f64 {
        self.pace_ms = if connected {
            (3.0 * busy_ms).clamp(16.0, 400.0)
        } else {
            250.0
        };
        self.pace_ms
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intervals_are_smoothed_and_expensive_frames_are_paced() {
        let mut t = FrameTiming::default();
        t.logic_started(0.0);
        t.frame_started(1.0);
        t.frame_finished(11.0);
        t.frame_started(101.0);
        assert_eq!(t.render_frames, 2);
        assert!((t.frame_interval_ms - 10.0).abs() < 1e-9);
        assert!((t.cpu_ms - 1.1).abs() < 1e-9);
        t.has_state(5.0);
        t.has_state(6.0);
        assert_eq!(t.first_frame_ms, Some(5.0));
        assert_eq!(t.pace(true, 2.0), 16.0);
        assert_eq!(t.pace(true, 60.0), 180.0);
        assert_eq!(t.pace(true, 500.0), 400.0);
        assert_eq!(t.pace(false, 2.0), 250.0);
    }
}
