//! Fuzz target `mtl`: see `radiosity_fuzz::mtl` (fuzz/src/lib.rs) and fuzz/README.md.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = radiosity_fuzz::mtl(data);
});
