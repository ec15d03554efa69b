//! cargo-fuzz target `guide`; the body is vguide_fuzz_targets::guide::run (docs/fuzzing.md).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Err(finding) = vguide_fuzz_targets::guide::run(data) {
        panic!("finding: {finding}");
    }
});
