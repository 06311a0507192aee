//! Test helpers for the loaders: small files written to a unique temporary directory.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// Writes `bytes` to `<temp>/depthray-io-<pid>-<n>/<name>` and returns the path.
pub(crate) fn write_temp(name: &str, bytes: &[u8]) -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("depthray-io-{}-{n}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// Loads a file that must fail, returning the error's text.
pub(crate) fn err_text(path: &Path) -> String {
    match super::load(path) {
        Ok(l) => panic!(
            "{} loaded ({} triangles) but should fail",
            path.display(),
            l.mesh.num_triangles()
        ),
        Err(e) => e.to_string(),
    }
}

/// Loads a file that must succeed.
pub(crate) fn ok(name: &str, text: &str) -> super::Loaded {
    let path = write_temp(name, text.as_bytes());
    match super::load(&path) {
        Ok(l) => l,
        Err(e) => panic!("{name} should load: {e}"),
    }
}

/// Writes and loads text that must fail, asserting the message names the file, the 1-based
/// `line` (when given) and contains `needle`.
pub(crate) fn fails(name: &str, bytes: &[u8], line: Option<usize>, needle: &str) -> String {
    let path = write_temp(name, bytes);
    let e = err_text(&path);
    let want = match line {
        Some(l) => format!("{}:{l}: ", path.display()),
        None => format!("{}: ", path.display()),
    };
    assert!(
        e.starts_with(&want),
        "error {e:?} should start with {want:?}"
    );
    assert!(e.contains(needle), "error {e:?} should contain {needle:?}");
    e
}
