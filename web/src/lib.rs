//! # vguide-web
//!
//! The viewer: an eframe/egui app with a wgpu 3D scene, built to WASM and served by
//! `vguide-server`. It opens the session named in the URL (`/?session=ID[&token=…]`), shows the
//! arm, the guide (evaluated locally with `vguide-shared`), key points with a gizmo, the
//! teaching workflow, plots and statistics, and keeps a read-only `window.vguideStatus`
//! (`{ connected, frames, guide_version, session, … }`) current for browser tests.
//!
//! Layout (docs/architecture.md):
//! - [`model`]: what the viewer knows; [`history`]: undo / redo with [`history::EditOrigin`].
//! - [`panels`] and [`view3d`]: draw the model and return [`action::Action`]s, which
//!   [`app::AppState`] applies after drawing.
//! - [`api`]: the one typed REST client; [`source`]: the session's data behind the
//!   [`source::DataSource`] trait (the live WebSocket, or a recording replayed from its MCAP
//!   file: `/?recording=ID`).
//! - [`camera`], [`mesh`], [`scene`]: the 3D scene as plain Rust; `render.rs` draws it (wgpu).
//!   [`robot_mesh`]: the robot's visual meshes, uploaded once and moved by the GPU per link.
//!
//! Everything but the eframe glue, the renderer, the browser transports and the pacing probe
//! builds on the host and is unit-tested there (`cargo test -p vguide-web`); the panels run
//! in a headless egui context.

pub mod action;
pub mod api;
pub mod app;
pub mod camera;
pub mod history;
pub mod mesh;
pub mod model;
pub mod panels;
pub mod robot_mesh;
pub mod scene;
pub mod source;
pub mod status;
pub mod timing;
pub mod view3d;

#[cfg(target_arch = "wasm32")]
mod pacing;
#[cfg(target_arch = "wasm32")]
mod platform;
#[cfg(target_arch = "wasm32")]
mod render;

/// The WASM entry point: starts the app on the `<canvas id="vguide">`.
#[cfg(target_arch = "wasm32")]
#[wasm_bindgen::prelude::wasm_bindgen(start)]
pub async fn start() -> Result<(), wasm_bindgen::JsValue> {
    use wasm_bindgen::JsCast;
    let document = web_sys::window()
        .and_then(|w| w.document())
        .ok_or("no document")?;
    let canvas = document
        .get_element_by_id("vguide")
        .ok_or("no <canvas id=vguide>")?
        .dyn_into::<web_sys::HtmlCanvasElement>()?;
    let options = eframe::WebOptions {
        // Dithering costs a few ALU ops per pixel, which software renderers (SwiftShader in
        // headless browsers) feel; the viewer's flat colours do not band visibly without it.
        dithering: false,
        ..Default::default()
    };
    eframe::WebRunner::new()
        .start(
            canvas,
            options,
            Box::new(|cc| Ok(Box::new(app::App::new(cc)))),
        )
        .await
}
