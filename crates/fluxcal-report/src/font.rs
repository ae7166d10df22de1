//! The bundled font. plotters' `ab_glyph` backend knows no system fonts, so the family it asks
//! for ("sans-serif") must be registered before anything draws text.

use crate::error::{ReportError, Result};
use plotters::style::{FontStyle, register_font};
use std::sync::OnceLock;

/// DejaVu Sans: covers −, Δ, σ, ° and the other glyphs the figures use.
pub(crate) static DEJAVU_SANS: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers DejaVu Sans as "sans-serif" (the family plotters uses by default), once per process.
pub(crate) fn register_bundled_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| register_font("sans-serif", FontStyle::Normal, DEJAVU_SANS).is_ok());
    if ok { Ok(()) } else { Err(ReportError::Font) }
}
