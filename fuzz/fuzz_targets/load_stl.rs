//! Fuzz target: the stl loader never panics, hangs or allocates beyond the input on any bytes.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    depthray_fuzz_check(data);
});

fn depthray_fuzz_check(data: &[u8]) {
    if let Ok(loaded) = depthray::io::load_bytes(std::path::Path::new("fuzz.stl"), data) {
        // Whatever loads satisfies the mesh invariants.
        assert!(depthray::Mesh::new(loaded.mesh.positions().to_vec(), loaded.mesh.triangles().to_vec()).is_ok());
    }
}
