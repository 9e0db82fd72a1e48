//! PNG plots: an embedded font (so labels render on any machine, without system fonts), an
//! atomic PNG writer, and the colours every plot shares; [`figure`] draws the experiments' figures.

pub mod figure;

use nullspace::{Error, Result};
use plotters::prelude::*;
use plotters_backend::{BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind, FontTransform};
use std::path::Path;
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

/// The embedded font, parsed once, for [`Png`]'s own glyph layout.
fn font() -> Option<&'static ab_glyph::FontRef<'static>> {
    static PARSED: OnceLock<Option<ab_glyph::FontRef<'static>>> = OnceLock::new();
    PARSED.get_or_init(|| ab_glyph::FontRef::try_from_slice(FONT).ok()).as_ref()
}

/// A text style whose glyphs are laid out here: each glyph is placed at the pen position plus its
/// own left side bearing, with the font's kerning. plotters 0.3.7's `ab_glyph` text puts every
/// glyph's ink box at the pen position and so loses the bearing: narrow letters crowd their left
/// neighbour ("circle" reads "cirde"). Everything else (colour, size, anchor, rotation, the layout
/// box) is the wrapped style's, so text keeps its place and width.
struct Glyphs<'s, S>(&'s S);

impl<S: BackendTextStyle> BackendTextStyle for Glyphs<'_, S> {
    type FontError = S::FontError;
    fn color(&self) -> BackendColor {
        self.0.color()
    }
    fn size(&self) -> f64 {
        self.0.size()
    }
    fn transform(&self) -> FontTransform {
        self.0.transform()
    }
    fn style(&self) -> plotters_backend::FontStyle {
        self.0.style()
    }
    fn anchor(&self) -> plotters_backend::text_anchor::Pos {
        self.0.anchor()
    }
    fn family(&self) -> plotters_backend::FontFamily<'_> {
        self.0.family()
    }
    fn layout_box(&self, text: &str) -> std::result::Result<((i32, i32), (i32, i32)), Self::FontError> {
        self.0.layout_box(text)
    }
    fn draw<E, F: FnMut(i32, i32, BackendColor) -> std::result::Result<(), E>>(
        &self,
        text: &str,
        pos: BackendCoord,
        mut draw: F,
    ) -> std::result::Result<std::result::Result<(), E>, Self::FontError> {
        use ab_glyph::{Font, ScaleFont};
        let Some(font) = font() else { return self.0.draw(text, pos, draw) };
        let size = self.size() as f32;
        let font = font.as_scaled(size);
        let colour = self.color();
        let mut pen = 0f32;
        let mut prev = None;
        for c in text.chars() {
            let id = font.glyph_id(c);
            if let Some(p) = prev {
                pen += font.kern(p, id);
            }
            prev = Some(id);
            // the baseline at half the size below the top, as plotters places it
            let glyph = id.with_scale_and_position(size, ab_glyph::point(pen, 0.0));
            if let Some(outline) = font.outline_glyph(glyph) {
                let b = outline.px_bounds();
                let (x0, y0) = (pos.0 + b.min.x as i32, pos.1 + (size / 2.0 + b.min.y) as i32);
                let mut pixels = Vec::new();
                outline.draw(|x, y, cover| pixels.push((x0 + x as i32, y0 + y as i32, cover)));
                for (x, y, cover) in pixels {
                    let c = BackendColor { alpha: colour.alpha * f64::from(cover), rgb: colour.rgb };
                    if let Err(e) = draw(x, y, c) {
                        return Ok(Err(e));
                    }
                }
            }
            pen += font.h_advance(id);
        }
        Ok(Ok(()))
    }
}

/// The PNG backend of every plot: plotters' bitmap backend, with text drawn by [`Glyphs`].
pub struct Png<'a>(BitMapBackend<'a>);

impl DrawingBackend for Png<'_> {
    type ErrorType = <BitMapBackend<'static> as DrawingBackend>::ErrorType;
    fn get_size(&self) -> (u32, u32) {
        self.0.get_size()
    }
    fn ensure_prepared(&mut self) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.ensure_prepared()
    }
    fn present(&mut self) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.present()
    }
    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_pixel(point, color)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_line(from, to, style)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_rect(upper_left, bottom_right, style, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_path(path, style)
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_circle(center, radius, style, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.fill_polygon(vert, style)
    }
    fn draw_text<T: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &T,
        pos: BackendCoord,
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_text(text, &Glyphs(style), pos)
    }
    fn estimate_text_size<T: BackendTextStyle>(
        &self,
        text: &str,
        style: &T,
    ) -> std::result::Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        self.0.estimate_text_size(text, style)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        (iw, ih): (u32, u32),
        src: &[u8],
    ) -> std::result::Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.blit_bitmap(pos, (iw, ih), src)
    }
}

/// A drawing error of plotters, boxed.
pub type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

/// Draws a `width`×`height` PNG with `draw` and writes it to `path` through the one atomic
/// writer (`nullspace::data::atomic`): the picture is rendered in memory and encoded into the
/// writer's temporary, so `path` is complete or untouched and nothing else is left behind.
pub fn write_png(
    path: &Path,
    width: u32,
    height: u32,
    draw: impl FnOnce(DrawingArea<Png<'_>, plotters::coord::Shift>) -> DrawResult,
) -> Result<()> {
    init_font()?;
    let mut pixels = vec![0u8; width as usize * height as usize * 3];
    (|| -> DrawResult {
        let root = Png(BitMapBackend::with_buffer(&mut pixels, (width, height))).into_drawing_area();
        root.fill(&WHITE)?;
        draw(root.clone())?;
        root.present()?;
        Ok(())
    })()
    .map_err(|e| Error::io(path, format!("cannot draw the plot: {e}")))?;
    nullspace::data::atomic::write_atomic(path, |out| {
        use image::ImageEncoder;
        image::codecs::png::PngEncoder::new(out)
            .write_image(&pixels, width, height, image::ColorType::Rgb8)
            .map_err(|e| Error::io(path, format!("cannot write the plot: {e}")))
    })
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
