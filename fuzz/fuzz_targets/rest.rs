//! cargo-fuzz target `rest`; the body is vguide_fuzz_targets::rest::run (docs/fuzzing.md).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Err(finding) = vguide_fuzz_targets::rest::run(data) {
        panic!("finding: {finding}");
    }
});
