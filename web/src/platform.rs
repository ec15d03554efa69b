//! The browser: clocks, the page's URL.

/// `performance.now()`, ms.
pub fn now_ms() -> f64 {
    web_sys::window()
        .and_then(|w| w.performance())
        .map_or(0.0, |p| p.now())
}

/// Unix time, ms.
pub fn unix_ms() -> f64 {
    js_sys::Date::now()
}

/// The page's origin, `http(s)://host:port`.
pub fn origin() -> String {
    web_sys::window()
        .and_then(|w| w.location().origin().ok())
        .unwrap_or_else(|| "http://127.0.0.1:8080".into())
}

/// A non-empty query parameter of the page's URL.
pub fn query_param(name: &str) -> Option<String> {
    let search = web_sys::window()?.location().search().ok()?;
    search
        .trim_start_matches('?')
        .split('&')
        .filter_map(|kv| kv.split_once('='))
        .find(|(k, _)| *k == name)
        .map(|(_, v)| v.to_string())
        .filter(|v| !v.is_empty())
}

/// Replaces the page's URL query (`?session=…&token=…`, or empty) without reloading, so
/// that a reload or a shared link opens the same session.
pub fn set_url_query(query: &str) {
    let Some(window) = web_sys::window() else {
        return;
    };
    use wasm_bindgen::{JsCast, JsValue};
    let path = window.location().pathname().unwrap_or_else(|_| "/".into());
    // `history.replaceState(null, "", url)`, through Reflect (web-sys's `History` feature
    // is not enabled).
    let Ok(history) = js_sys::Reflect::get(&window, &"history".into()) else {
        return;
    };
    if let Ok(f) = js_sys::Reflect::get(&history, &"replaceState".into())
        && let Ok(f) = f.dyn_into::<js_sys::Function>()
    {
        let url = JsValue::from(format!("{path}{query}"));
        let _ = f.call3(&history, &JsValue::NULL, &"".into(), &url);
    }
}
