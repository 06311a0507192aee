//! Fuzz target: the gzip wrapper (any of the formats, compressed or claiming to be) never panics.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // The first byte picks the inner format; the rest is the (possibly gzip) file.
    let Some((&pick, rest)) = data.split_first() else { return };
    let name = ["f.off.gz", "f.ply.gz", "f.obj.gz", "f.stl.gz"][pick as usize % 4];
    let _ = depthray::io::load_bytes(std::path::Path::new(name), rest);
});
