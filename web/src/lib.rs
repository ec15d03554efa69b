//! # vguide-web
//!
//! The viewer: an eframe/egui app with a wgpu 3D scene, built to WASM and served by
//! `vguide-server`. It opens the session named in the URL (`/?session=ID[&token=…]`), shows the
//! arm, the guide (evaluated locally with `vguide-shared`), key points with a gizmo, the
//! teaching workflow, plots and statistics, and keeps a read-only `window.vguideStatus`
//! (`{ connected, frames, guide_version, session, … }`) current for browser tests.
//!
//! The camera, meshes, scene and model are plain Rust (unit-tested on the host); the app,
//! renderer and network code exist only on `wasm32`.

pub mod camera;
pub mod mesh;
pub mod model;
pub mod scene;

#[cfg(target_arch = "wasm32")]
mod app;
#[cfg(target_arch = "wasm32")]
mod net;
#[cfg(target_arch = "wasm32")]
mod pacing;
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
