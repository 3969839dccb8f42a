//! Fuzz target `ldt`: see `radiosity_fuzz::ldt` (fuzz/src/lib.rs) and fuzz/README.md.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = radiosity_fuzz::ldt(data);
});
