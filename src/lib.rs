//! gestus
