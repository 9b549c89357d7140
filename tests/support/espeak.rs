//! The espeak-ng voice for the tests that need it.

use std::sync::Arc;

use gestus::diag::RonConfig;
use gestus::voice::{Voice, VoiceConfig, VoiceKind};

/// The espeak-ng voice, or `None` after printing `skipped:` when it cannot be opened.
/// `.ci/run` installs libespeak-ng and sets `GESTUS_ESPEAK`: there, a build with the
/// voice that cannot open it fails instead of skipping.
pub fn espeak() -> Option<Arc<dyn Voice>> {
    match VoiceKind::Espeak.open(&VoiceConfig::builtin()) {
        Ok(v) => Some(v),
        Err(e) => {
            let required =
                cfg!(feature = "voice-espeak") && std::env::var_os("GESTUS_ESPEAK").is_some();
            assert!(!required, "GESTUS_ESPEAK is set but: {e}");
            println!("skipped: {e}");
            None
        }
    }
}
