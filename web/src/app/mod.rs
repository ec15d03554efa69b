//! The app: [`AppState`] holds the model, the panels' and the 3D view's state, the REST
//! client and the data source, and applies what happens (source events, REST answers, the
//! user's actions); `App` (wasm only) is the eframe app around it, with eframe 0.37's split: `logic`
//! (the data source, answers, `vguideStatus`, pacing; `meshes.rs`: the robot's meshes) and `ui` (the panels and the 3D view,
//! whose actions are applied after drawing).

mod apply;
mod events;
mod meshes;
mod state;
#[cfg(target_arch = "wasm32")]
mod viewer;

pub use state::AppState;
#[cfg(target_arch = "wasm32")]
pub use viewer::App;

#[cfg(test)]
mod tests;
