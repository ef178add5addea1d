//! PNG figures with tiny-skia (no system fonts): the loss curves and the 2-D projection of
//! the latents. Numbers are drawn with a small built-in 3×5 digit font.

use crate::checkpoint::EpochStats;
use anyhow::Context;
use std::path::Path;
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Rect, Stroke, Transform};

const W: u32 = 800;
const H: u32 = 500;
const MARGIN: f32 = 60.0;
/// Training loss (blue), validation loss (orange).
pub const TRAIN_COLOUR: [u8; 3] = [31, 119, 180];
pub const VALIDATION_COLOUR: [u8; 3] = [255, 127, 14];
/// Aggressive (red), moderate (amber), conservative (blue), as the project's renders.
pub const STYLE_COLOURS: [[u8; 3]; 3] = [[214, 39, 40], [230, 160, 20], [31, 119, 180]];

fn paint(rgb: [u8; 3], alpha: u8) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(Color::from_rgba8(rgb[0], rgb[1], rgb[2], alpha));
    p.anti_alias = true;
    p
}

/// The 8×8 bitmap of `c` (ASCII and Greek, from the public-domain font8x8), rows top to
/// bottom, bit 0 the leftmost dot.
fn glyph(c: char) -> Option<[u8; 8]> {
    let code = c as usize;
    match code {
        0..=127 => Some(font8x8::legacy::BASIC_LEGACY[code]),
        0x390..=0x3C9 => Some(font8x8::legacy::GREEK_LEGACY[code - 0x390]),
        _ => None,
    }
}

/// Draws `s` with the built-in 8×8 font in dark grey; one font dot is `px / 2` pixels (at the
/// usual `px = 2`, characters 8 pixels wide and tall).
pub fn text(pm: &mut Pixmap, s: &str, x: f32, y: f32, px: f32) {
    text_coloured(pm, s, x, y, px, [40, 40, 40]);
}

/// [`text`] in colour `rgb`.
pub fn text_coloured(pm: &mut Pixmap, s: &str, x: f32, y: f32, px: f32, rgb: [u8; 3]) {
    let p = paint(rgb, 255);
    let dot = px / 2.0;
    for (i, c) in s.chars().enumerate() {
        let Some(rows) = glyph(c) else { continue };
        for (r, bits) in rows.iter().enumerate() {
            for col in 0..8 {
                if bits & (1 << col) != 0 {
                    let gx = x + (i as f32 * 8.0 + col as f32) * dot;
                    if let Some(rect) = Rect::from_xywh(gx, y + r as f32 * dot, dot, dot) {
                        pm.fill_rect(rect, &p, Transform::identity(), None);
                    }
                }
            }
        }
    }
}

/// Width of `s` drawn by [`text`] at `px` [pixels].
pub fn text_width(s: &str, px: f32) -> f32 {
    s.chars().count() as f32 * 4.0 * px
}

/// A tick label: 3 decimals, or scientific for very small or large values.
pub fn label(v: f64) -> String {
    if v != 0.0 && (v.abs() < 0.01 || v.abs() >= 1e4) { format!("{v:.1e}") } else { format!("{v:.3}") }
}

fn frame(pm: &mut Pixmap) {
    pm.fill(Color::WHITE);
    let mut pb = PathBuilder::new();
    pb.move_to(MARGIN, MARGIN / 2.0);
    pb.line_to(MARGIN, H as f32 - MARGIN);
    pb.line_to(W as f32 - MARGIN / 2.0, H as f32 - MARGIN);
    if let Some(path) = pb.finish() {
        pm.stroke_path(&path, &paint([0, 0, 0], 255), &Stroke::default(), Transform::identity(), None);
    }
}

/// Maps data to pixels inside the frame.
struct Axes {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

impl Axes {
    fn px(&self, x: f64, y: f64) -> (f32, f32) {
        let (w, h) = (W as f32 - 1.5 * MARGIN, H as f32 - 1.5 * MARGIN);
        let fx = ((x - self.x0) / (self.x1 - self.x0).max(1e-12)) as f32;
        let fy = ((y - self.y0) / (self.y1 - self.y0).max(1e-12)) as f32;
        (MARGIN + fx * w, H as f32 - MARGIN - fy * h)
    }

    fn ticks(&self, pm: &mut Pixmap, y_to_label: impl Fn(f64) -> f64) {
        for k in 0..=4 {
            let f = k as f64 / 4.0;
            let (x, y) = (self.x0 + f * (self.x1 - self.x0), self.y0 + f * (self.y1 - self.y0));
            let (px, _) = self.px(x, self.y0);
            let (_, py) = self.px(self.x0, y);
            text(pm, &label(x), px - 10.0, H as f32 - MARGIN + 10.0, 2.0);
            text(pm, &label(y_to_label(y)), 4.0, py - 5.0, 2.0);
        }
    }
}

fn save(pm: &Pixmap, path: &Path) -> anyhow::Result<()> {
    pm.save_png(path).with_context(|| format!("writing {}", path.display()))
}

/// Training and validation loss per epoch, log₁₀ y-axis (tick labels in loss units).
pub fn loss_curve(history: &[EpochStats], path: &Path) -> anyhow::Result<()> {
    let mut pm = Pixmap::new(W, H).context("allocating the figure")?;
    frame(&mut pm);
    let lg = |v: f64| v.max(1e-12).log10();
    let ys: Vec<f64> = history.iter().flat_map(|h| [lg(h.train_loss), lg(h.validation_loss)]).collect();
    if !history.is_empty() {
        let (lo, hi) = ys.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| (a.min(y), b.max(y)));
        let axes = Axes { x0: 0.0, x1: history.len().max(2) as f64, y0: lo - 0.05, y1: hi + 0.05 };
        axes.ticks(&mut pm, |y| 10f64.powf(y));
        for (colour, pick) in [
            (TRAIN_COLOUR, (|h: &EpochStats| h.train_loss) as fn(&EpochStats) -> f64),
            (VALIDATION_COLOUR, |h: &EpochStats| h.validation_loss),
        ] {
            let mut pb = PathBuilder::new();
            for (i, h) in history.iter().enumerate() {
                let (x, y) = axes.px(h.epoch as f64, lg(pick(h)));
                if i == 0 { pb.move_to(x, y) } else { pb.line_to(x, y) }
            }
            if history.len() == 1 {
                let (x, y) = axes.px(history[0].epoch as f64, lg(pick(&history[0])));
                pb.push_circle(x, y, 3.0);
            }
            if let Some(path) = pb.finish() {
                let stroke = Stroke { width: 2.0, ..Stroke::default() };
                pm.stroke_path(&path, &paint(colour, 255), &stroke, Transform::identity(), None);
            }
        }
    }
    save(&pm, path)
}

/// Points (x, y, class) coloured by class (`STYLE_COLOURS`).
pub fn scatter(points: &[(f32, f32, u8)], path: &Path) -> anyhow::Result<()> {
    let mut pm = Pixmap::new(W, H).context("allocating the figure")?;
    frame(&mut pm);
    let finite: Vec<_> = points.iter().filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
    if !finite.is_empty() {
        let fold = |f: fn(&(f32, f32, u8)) -> f32| {
            finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(f(p) as f64), b.max(f(p) as f64)))
        };
        let (x0, x1) = fold(|p| p.0);
        let (y0, y1) = fold(|p| p.1);
        let axes = Axes { x0, x1, y0, y1 };
        axes.ticks(&mut pm, |y| y);
        for p in finite {
            let (x, y) = axes.px(p.0 as f64, p.1 as f64);
            let mut pb = PathBuilder::new();
            pb.push_circle(x, y, 2.0);
            if let Some(path) = pb.finish() {
                let colour = STYLE_COLOURS[(p.2 as usize).min(2)];
                pm.fill_path(&path, &paint(colour, 140), FillRule::Winding, Transform::identity(), None);
            }
        }
    }
    save(&pm, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_are_written() {
        let dir = tempfile::tempdir().unwrap();
        let history: Vec<EpochStats> = (1..=5)
            .map(|e| EpochStats {
                epoch: e,
                train_loss: 1.0 / e as f64,
                validation_loss: 1.2 / e as f64,
                validation_reconstruction: 1.0,
                validation_kl: 0.1,
                wall_time: e as f64,
            })
            .collect();
        loss_curve(&history, &dir.path().join("loss.png")).unwrap();
        scatter(&[(0.0, 1.0, 0), (1.0, 0.5, 2), (f32::NAN, 0.0, 1)], &dir.path().join("latents.png")).unwrap();
        let png = std::fs::read(dir.path().join("loss.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
}
