//! PNG plots: an embedded font (so labels render on any machine, without system fonts), an
//! atomic PNG writer, and the colours every plot shares; [`figure`] draws the experiments' figures.

pub mod figure;

use nullspace::{Error, Result};
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

/// DejaVu Sans 2.37 (Bitstream Vera licence, assets/DejaVuSans-LICENSE.txt), registered as
/// plotters' "sans-serif": the `ab_glyph` text backend has no font of its own.
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// The font family every plot uses.
pub const FAMILY: &str = "sans-serif";

/// The tick label of a log₁₀ axis drawn on a linear scale: `1eK` at the whole decades `K`, nothing
/// between them.
pub fn decade_label(v: &f64) -> String {
    if (v - v.round()).abs() < 1e-6 {
        format!("1e{}", v.round())
    } else {
        String::new()
    }
}

/// Registers the embedded font once; later calls return the first result.
pub fn init_font() -> Result<()> {
    static DONE: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(FAMILY, FontStyle::Normal, FONT)
            .map_err(|_| "the embedded plot font could not be read".to_string())
    })
    .clone()
    .map_err(Error::Invalid)
}

/// Colours of series, in order (colour-blind-safe Okabe–Ito palette).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 0, 0),
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(120, 120, 120),
];

/// A drawing error of plotters, boxed.
pub type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

/// Draws a `width`×`height` PNG with `draw` and puts it at `path` atomically: the picture is
/// rendered into a temporary `.png` beside `path` (plotters chooses the encoder by extension) and
/// renamed into place only when drawing succeeded, so `path` is complete or untouched.
pub fn write_png(
    path: &Path,
    width: u32,
    height: u32,
    draw: impl FnOnce(DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>) -> DrawResult,
) -> Result<()> {
    init_font()?;
    let tmp = temporary_sibling(path);
    let result = (|| -> DrawResult {
        let root = BitMapBackend::new(&tmp, (width, height)).into_drawing_area();
        root.fill(&WHITE)?;
        draw(root.clone())?;
        root.present()?;
        Ok(())
    })();
    let done = result.map_err(|e| Error::io(path, format!("cannot draw the plot: {e}"))).and_then(|()| {
        set_readable(&tmp);
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
    });
    if done.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    done
}

/// A fresh hidden name in `path`'s directory ending in `.png`.
fn temporary_sibling(path: &Path) -> PathBuf {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "plot".into());
    let k = COUNTER.fetch_add(1, Ordering::Relaxed);
    dir.join(format!(".nullspace-{stem}-{}-{k}.tmp.png", std::process::id()))
}

/// Output files are ordinary 0644 files, as `data::atomic` makes them.
fn set_readable(_path: &Path) {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(_path, std::fs::Permissions::from_mode(0o644));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_renders_with_the_embedded_font() {
        let dir = tempfile::tempdir().unwrap();
        let blank = dir.path().join("blank.png");
        let text = dir.path().join("text.png");
        write_png(&blank, 120, 40, |_| Ok(())).unwrap();
        write_png(&text, 120, 40, |root| {
            root.draw(&Text::new("S = 3", (5, 5), (FAMILY, 24).into_font()))?;
            Ok(())
        })
        .unwrap();
        // the text changes the picture: glyphs were rasterised, not silently skipped
        assert_ne!(std::fs::read(&blank).unwrap(), std::fs::read(&text).unwrap());
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left.len(), 2, "no temporary file is left: {left:?}");
    }
}
