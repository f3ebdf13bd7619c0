//! The font of every figure: DejaVu Sans, embedded in the binary (`assets/fonts/`, with its
//! licence) and drawn by plotters' pure-Rust text path, so that text renders the same on every
//! machine, with no font installed and no font library linked. Plotters' text does not shape:
//! precomposed characters (θ, λ, μ, ŷ) draw, combining accents (m̂) do not, so labels spell
//! those out (`m_hat`).

use ab_glyph::{point, Font, FontRef, ScaleFont};
use plotters::style::{register_font, FontStyle};
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
};
use std::sync::OnceLock;

/// The family name every figure asks for.
pub const FAMILY: &str = "sans-serif";

/// DejaVu Sans 2.37 (Book), unmodified.
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers the embedded font as [`FAMILY`] (once per process; later calls return the first
/// result). Every style falls back to it.
pub fn install() -> anyhow::Result<()> {
    static INSTALLED: OnceLock<Result<(), String>> = OnceLock::new();
    INSTALLED
        .get_or_init(|| {
            register_font(FAMILY, FontStyle::Normal, DEJAVU_SANS)
                .map_err(|_| "the embedded font DejaVuSans.ttf cannot be read".to_owned())
        })
        .clone()
        .map_err(anyhow::Error::msg)
}

/// A bitmap backend that draws text glyph by glyph from the embedded font at its exact pen
/// position (side bearings, kerning and sub-pixel advances kept), where plotters' own
/// ab_glyph path puts each glyph's ink box at a whole-pixel pen position and drops the side
/// bearings, which leaves uneven gaps ("ob ject"). Everything else is the wrapped backend's.
pub struct TextBackend<B>(pub B);

impl<B: DrawingBackend> DrawingBackend for TextBackend<B> {
    type ErrorType = B::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.0.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.present()
    }

    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_path(path, style)
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.draw_circle(center, radius, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.fill_polygon(vert, style)
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.0.blit_bitmap(pos, size, src)
    }

    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        let font_error = |e: String| DrawingErrorKind::FontError(Box::new(TextError(e)));
        let font = FontRef::try_from_slice(DEJAVU_SANS).map_err(|e| font_error(e.to_string()))?;
        // The box plotters lays the text out in (its width is the sum of the advances and
        // kernings, as here) and the anchor's offset into it, as plotters' own text path.
        let ((min_x, min_y), (max_x, max_y)) = style
            .layout_box(text)
            .map_err(|e| font_error(e.to_string()))?;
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
        let size = style.size() as f32;
        let scaled = font.as_scaled(size);
        // The baseline where plotters' text path puts it: half the size below the box's top.
        let baseline = size / 2.0;
        let transform = style.transform();
        let (w, h) = self.get_size();
        let mut pen = 0.0f32;
        let mut previous = None;
        for c in text.chars() {
            let id = scaled.glyph_id(c);
            if let Some(p) = previous {
                pen += scaled.kern(p, id);
            }
            previous = Some(id);
            let glyph = id.with_scale_and_position(size, point(pen, baseline));
            pen += scaled.h_advance(id);
            let Some(outline) = font.outline_glyph(glyph) else {
                continue;
            };
            let bounds = outline.px_bounds();
            let mut result = Ok(());
            outline.draw(|x, y, coverage| {
                if result.is_err() || coverage <= 0.0 {
                    return;
                }
                let gx = bounds.min.x as i32 + x as i32 + dx - min_x;
                let gy = bounds.min.y as i32 + y as i32 + dy - min_y;
                let (tx, ty) = transform.transform(gx, gy);
                let (px, py) = (pos.0 + tx, pos.1 + ty);
                if px >= 0 && px < w as i32 && py >= 0 && py < h as i32 {
                    let ink = BackendColor {
                        alpha: color.alpha * f64::from(coverage.min(1.0)),
                        rgb: color.rgb,
                    };
                    result = self.0.draw_pixel((px, py), ink);
                }
            });
            result?;
        }
        Ok(())
    }
}

/// A font error of [`TextBackend`].
#[derive(Debug)]
struct TextError(String);

impl std::fmt::Display for TextError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for TextError {}

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::prelude::*;

    /// The columns that hold ink in an RGB image of width `w` on white.
    fn ink_columns(buffer: &[u8], w: usize) -> Vec<usize> {
        let mut columns: Vec<usize> = buffer
            .chunks(3)
            .enumerate()
            .filter(|(_, p)| p.iter().any(|&c| c < 128))
            .map(|(k, _)| k % w)
            .collect();
        columns.sort_unstable();
        columns.dedup();
        columns
    }

    /// Draws `text` at (x, 40) in a white 400×100 image and returns its ink columns.
    fn draw(text: &str, size: f64, x: i32, ours: bool) -> Vec<usize> {
        install().unwrap();
        let (w, h) = (400usize, 100usize);
        let mut buffer = vec![255u8; w * h * 3];
        {
            let style = (FAMILY, size).into_font().color(&BLACK);
            let element = Text::new(text.to_owned(), (x, 40), style);
            if ours {
                let backend = TextBackend(BitMapBackend::with_buffer(&mut buffer, (400, 100)));
                let root = backend.into_drawing_area();
                root.draw(&element).unwrap();
                root.present().unwrap();
            } else {
                let root = BitMapBackend::with_buffer(&mut buffer, (400, 100)).into_drawing_area();
                root.draw(&element).unwrap();
                root.present().unwrap();
            }
        }
        ink_columns(&buffer, w)
    }

    #[test]
    fn glyphs_keep_their_side_bearings() {
        let font = FontRef::try_from_slice(DEJAVU_SANS).unwrap();
        let scaled = font.as_scaled(60.0);
        // 'l' has a left side bearing of several pixels at 60 px.
        let bearing = scaled.h_side_bearing(scaled.glyph_id('l'));
        assert!(bearing > 3.0, "{bearing}");
        let ink = draw("l", 60.0, 100, true);
        let left = *ink.first().unwrap() as f32;
        assert!(
            (left - (100.0 + bearing)).abs() <= 1.0,
            "{left} vs {bearing}"
        );
        // The same text through plotters' own path: its ink box starts at the pen.
        let theirs = *draw("l", 60.0, 100, false).first().unwrap() as f32;
        assert!((theirs - 100.0).abs() <= 1.0, "{theirs}");
    }

    #[test]
    fn text_ink_spans_the_advances_of_its_glyphs() {
        let font = FontRef::try_from_slice(DEJAVU_SANS).unwrap();
        let scaled = font.as_scaled(30.0);
        let text = "object mass m_o, λ_i, θ_o, μ";
        let advance: f32 = text
            .chars()
            .map(|c| scaled.h_advance(scaled.glyph_id(c)))
            .sum();
        let ink = draw(text, 30.0, 5, true);
        let span = (ink.last().unwrap() - ink.first().unwrap()) as f32;
        // The ink spans the advances less the outer side bearings (a few pixels).
        assert!(
            span < advance && span > advance - 8.0,
            "{span} vs {advance}"
        );
        // Every Greek letter has a glyph in the embedded font.
        for c in ['λ', 'θ', 'μ'] {
            assert_ne!(font.glyph_id(c).0, 0, "{c}");
        }
    }
}
