//! Fuzz target `ies`: see `radiosity_fuzz::ies` (fuzz/src/lib.rs) and fuzz/README.md.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = radiosity_fuzz::ies(data);
});
