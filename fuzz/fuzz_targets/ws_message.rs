//! cargo-fuzz target `ws_message`; the body is vguide_fuzz_targets::ws::run (docs/fuzzing.md).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Err(finding) = vguide_fuzz_targets::ws::run(data) {
        panic!("finding: {finding}");
    }
});
