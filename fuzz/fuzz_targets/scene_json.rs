//! Fuzz target `scene_json`: see `radiosity_fuzz::scene_json` (fuzz/src/lib.rs) and fuzz/README.md.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = radiosity_fuzz::scene_json(data);
});
