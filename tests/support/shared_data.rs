//! The shared test data beside the repository (`../shared/data`), which a clone may lack.

use std::path::{Path, PathBuf};

/// `../shared/data/<rel>`, or `None` after printing `skipped:` when it is absent.
pub fn shared(rel: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(rel);
    if p.exists() {
        Some(p)
    } else {
        println!("skipped: {} is absent", p.display());
        None
    }
}
