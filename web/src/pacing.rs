//! Frame pacing from the main thread's real cost of a frame.
//!
//! With software WebGL (SwiftShader, and every browser without a GPU) most of a frame's
//! cost is not in the app's code: after the frame's JavaScript, the browser's commit reads
//! the canvas back from the GPU process (`GLES2::ReadPixels`) and blocks the main thread
//! until the GPU process has rasterized the frame, ~50 ms at 800 × 500 on this project's
//! 2-core test machine. WebSocket messages and input wait behind it. eframe's stopwatch,
//! and the interval between frames, do not see that wait (the repaint delay runs while the
//! main thread is blocked), so it is measured directly: each frame posts a zero-delay
//! timer, which runs as soon as the main thread is free again, after the commit.

use crate::platform::now_ms;
use std::cell::Cell;
use std::rc::Rc;
use wasm_bindgen::JsCast;
use wasm_bindgen::closure::Closure;

/// Measures how long each frame keeps the browser's main thread busy.
pub struct MainThreadProbe {
    /// `performance.now()` when the last posted timer ran, ms.
    freed_at_ms: Rc<Cell<f64>>,
    callback: Closure<dyn FnMut()>,
    /// When the frame being measured started, ms (`None` when no probe is in flight).
    frame_start_ms: Option<f64>,
    /// Smoothed main-thread time per frame, ms.
    busy_ms: f64,
}

impl MainThreadProbe {
    pub fn new() -> Self {
        let freed_at_ms = Rc::new(Cell::new(0.0));
        let cell = Rc::clone(&freed_at_ms);
        let callback = Closure::<dyn FnMut()>::new(move || cell.set(now_ms()));
        Self {
            freed_at_ms,
            callback,
            frame_start_ms: None,
            busy_ms: 0.0,
        }
    }

    /// Called at the start of each frame (`now_ms` from `performance.now()`): folds in the
    /// previous frame's measurement and posts the timer for this one.
    pub fn frame_started(&mut self, now_ms: f64) {
        if let Some(start) = self.frame_start_ms {
            let freed = self.freed_at_ms.get();
            if freed >= start {
                let busy = (freed - start).min(1000.0);
                self.busy_ms = if self.busy_ms == 0.0 {
                    busy
                } else {
                    0.8 * self.busy_ms + 0.2 * busy
                };
            }
        }
        let posted = web_sys::window().and_then(|w| {
            w.set_timeout_with_callback_and_timeout_and_arguments_0(
                self.callback.as_ref().unchecked_ref(),
                0,
            )
            .ok()
        });
        self.frame_start_ms = posted.map(|_| now_ms);
    }

    /// Smoothed main-thread time per frame (the app's code, the browser's paint, commit
    /// and GPU readback), ms.
    pub fn busy_ms(&self) -> f64 {
        self.busy_ms
    }
}
