//! A figure: something drawn onto any plotters backend, rendered twice into `<stem>.svg`
//! and `<stem>.png`, and the figure sizes.

use super::font::ensure_font;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// Error produced while writing a figure.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Drawing or writing one of the output files failed.
    #[error("{path}: {message}")]
    Write {
        /// The file that could not be written.
        path: String,
        /// What went wrong.
        message: String,
    },
}

/// Figure width in pixels.
pub(super) const WIDTH: u32 = 1200;
/// Height of a single-panel chart.
pub(super) const CHART_HEIGHT: u32 = 700;
/// Height per panel in an overview.
pub(super) const PANEL_HEIGHT: u32 = 380;

pub(super) type DrawResult<DB> =
    Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Something that can be drawn onto any plotters backend.
pub(super) trait Figure {
    /// `raster` is true for the PNG output (wide lines are then drawn with `brush`).
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        raster: bool,
    ) -> DrawResult<DB>;
}

fn path_with_ext(stem: &Path, ext: &str) -> PathBuf {
    let mut s: OsString = stem.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Renders the figure with `draw` into both an SVG and a PNG file.
pub(super) fn write_both<F: Figure>(
    stem: &Path,
    size: (u32, u32),
    fig: &F,
) -> Result<(), PlotError> {
    ensure_font();
    let svg_path = path_with_ext(stem, "svg");
    let png_path = path_with_ext(stem, "png");
    let err = |path: &Path, message: String| PlotError::Write {
        path: path.display().to_string(),
        message,
    };

    // SVG: render into memory, then write, so that I/O errors are reported precisely.
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| err(&svg_path, e.to_string()))?;
        fig.draw(&root, false)
            .map_err(|e| err(&svg_path, e.to_string()))?;
        root.present().map_err(|e| err(&svg_path, e.to_string()))?;
    }
    std::fs::write(&svg_path, svg).map_err(|e| err(&svg_path, e.to_string()))?;

    {
        let root = BitMapBackend::new(&png_path, size).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| err(&png_path, e.to_string()))?;
        fig.draw(&root, true)
            .map_err(|e| err(&png_path, e.to_string()))?;
        root.present().map_err(|e| err(&png_path, e.to_string()))?;
    }
    Ok(())
}
