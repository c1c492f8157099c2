//! The font: DejaVu Sans embedded in the crate and registered once, so that PNG text does
//! not depend on system fonts or fontconfig; and the size at which a title fits.

use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::sync::Once;

pub(super) const FONT: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");
static FONT_ONCE: Once = Once::new();

pub(super) fn ensure_font() {
    FONT_ONCE.call_once(|| {
        // The font is embedded and known to be valid; a failure here would only mean
        // text is missing from PNG output, which the tests would catch.
        let _ = register_font(FONT, FontStyle::Normal, FONT_BYTES);
    });
}

/// The largest font size up to `size` at which `text` fits into `width` px (at least 10),
/// so that a long title (a model's fault description) shrinks rather than being cut off.
pub(super) fn fitted(text: &str, size: u32, width: u32) -> u32 {
    let room = width.saturating_sub(16);
    let mut s = size;
    while s > 10 {
        match (FONT, s).into_font().box_size(text) {
            Ok((w, _)) if w > room => s -= 1,
            _ => break,
        }
    }
    s
}
