//! Fuzz target `obj`: see `radiosity_fuzz::obj` (fuzz/src/lib.rs) and fuzz/README.md.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = radiosity_fuzz::obj(data);
});
