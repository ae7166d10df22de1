//! Text for the PNGs, drawn glyph by glyph at the right place.
//!
//! plotters' `ab_glyph` text drawing (0.3.7) places each glyph's bitmap at the pen position
//! without its left side bearing, so narrow-bearing letters crowd and wide-bearing ones gap: "nT"
//! came out "n T", "0.1134" as "0.11 34". [`CleanText`] wraps a bitmap backend and draws text
//! itself with the bundled font, bearing included; every other call goes to the wrapped backend.
//! Layout (width, height, anchors, rotation) is plotters' own, so nothing else moves.

use ab_glyph::{Font, FontRef, ScaleFont, point};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
    text_anchor::{HPos, VPos},
};

use crate::font::DEJAVU_SANS;

/// A drawing backend whose text is rendered with correct glyph positions.
pub(crate) struct CleanText<B> {
    inner: B,
    font: Option<FontRef<'static>>,
}

impl<B: DrawingBackend> CleanText<B> {
    /// Wraps `inner`. Should the bundled font not parse (a build problem), text falls back to
    /// plotters' own drawing.
    pub(crate) fn new(inner: B) -> Self {
        CleanText {
            inner,
            font: FontRef::try_from_slice(DEJAVU_SANS).ok(),
        }
    }
}

/// One pixel of a glyph: position relative to the text's top-left corner, and its coverage.
type Coverage = (i32, i32, f32);

/// The pixels of `text` at `size` px, in plotters' coordinates: x from the pen start, y with the
/// baseline at `size / 2` below the top (as plotters' own drawing puts it).
fn rasterize(font: &FontRef<'static>, size: f32, text: &str) -> Vec<Coverage> {
    let font = font.as_scaled(size);
    let mut pixels = Vec::new();
    let mut pen = 0.0f32;
    let mut previous = None;
    for c in text.chars() {
        let id = font.glyph_id(c);
        if let Some(p) = previous {
            pen += font.kern(p, id);
        }
        previous = Some(id);
        let glyph = id.with_scale_and_position(font.scale(), point(pen, 0.0));
        if let Some(outline) = font.outline_glyph(glyph) {
            let bounds = outline.px_bounds();
            let (left, top) = (bounds.min.x as i32, (size / 2.0 + bounds.min.y) as i32);
            outline.draw(|x, y, coverage| {
                if coverage > 0.0 {
                    pixels.push((left + x as i32, top + y as i32, coverage));
                }
            });
        }
        pen += font.h_advance(id);
    }
    pixels
}

impl<B: DrawingBackend> DrawingBackend for CleanText<B> {
    type ErrorType = B::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }

    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_path(path, style)
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(center, radius, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    fn estimate_text_size<TStyle: BackendTextStyle>(
        &self,
        text: &str,
        style: &TStyle,
    ) -> Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        self.inner.estimate_text_size(text, style)
    }

    /// As plotters' default `draw_text`, with [`rasterize`] in place of the font's `draw`.
    fn draw_text<TStyle: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &TStyle,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let Some(font) = &self.font else {
            return self.inner.draw_text(text, style, pos);
        };
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let ((min_x, min_y), (max_x, max_y)) = style
            .layout_box(text)
            .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let (width, height) = (max_x - min_x, max_y - min_y);
        let dx = match style.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => -width,
            HPos::Center => -width / 2,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -height / 2,
            VPos::Bottom => -height,
        };
        let transform = style.transform();
        let (w, h) = self.get_size();
        for (x, y, coverage) in rasterize(font, style.size() as f32, text) {
            let (x, y) = transform.transform(x + dx - min_x, y + dy - min_y);
            let (x, y) = (pos.0 + x, pos.1 + y);
            if x >= 0 && x < w as i32 && y >= 0 && y < h as i32 {
                self.inner
                    .draw_pixel((x, y), color.mix(f64::from(coverage)))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Columns of `pixels` that hold ink.
    fn inked_columns(pixels: &[Coverage]) -> Vec<i32> {
        let mut columns: Vec<i32> = pixels.iter().filter(|p| p.2 > 0.3).map(|p| p.0).collect();
        columns.sort_unstable();
        columns.dedup();
        columns
    }

    #[test]
    fn a_glyph_sits_after_its_left_bearing() {
        let font = FontRef::try_from_slice(DEJAVU_SANS).unwrap();
        // "n" has a left bearing of ~1.5 px at 14 px: its ink starts there, not at 0.
        let n = inked_columns(&rasterize(&font, 14.0, "n"));
        assert!(n[0] >= 1, "{n:?}");
        // In "nT" the gap between the n's ink and the T's is no wider than inside "TT".
        let gap = |text: &str| {
            let cols = inked_columns(&rasterize(&font, 14.0, text));
            cols.windows(2).map(|w| w[1] - w[0]).max().unwrap()
        };
        assert!(gap("nT") <= 2, "largest gap in \"nT\": {} px", gap("nT"));
    }
}
