//! The report's charts: lines with 95 % bands, or points with 95 % error bars, with a title,
//! axis labels, ticks and a legend — tiny-skia and the DPL crate's 8×8 font, no system fonts.

use socialdrive_dpl::plot::{label, text, text_coloured, text_width};
use std::path::Path;
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Stroke, Transform};

const W: f32 = 900.0;
const H: f32 = 520.0;
const LEFT: f32 = 80.0;
const RIGHT: f32 = 30.0;
const TOP: f32 = 50.0;
const BOTTOM: f32 = 60.0;

/// The colours of successive series (matplotlib's tab10).
pub const PALETTE: [[u8; 3]; 7] =
    [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189], [140, 86, 75], [23, 190, 207]];

/// One series: values at `x`, with optional 95 % half-widths.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub rgb: [u8; 3],
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// Half-width of the 95 % interval per point (NaN: none).
    pub half_width: Vec<f64>,
}

/// How the series are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// Lines with shaded bands.
    Lines,
    /// Markers with error bars, joined by thin lines.
    Points,
}

/// A chart.
#[derive(Debug, Clone)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Tick positions and their labels (empty: five evenly spaced numbers).
    pub x_ticks: Vec<(f64, String)>,
    pub style: Style,
    pub series: Vec<Series>,
}

fn paint(rgb: [u8; 3], alpha: u8) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(Color::from_rgba8(rgb[0], rgb[1], rgb[2], alpha));
    p.anti_alias = true;
    p
}

fn stroke(pm: &mut Pixmap, pb: PathBuilder, rgb: [u8; 3], width: f32) {
    if let Some(p) = pb.finish() {
        pm.stroke_path(&p, &paint(rgb, 255), &Stroke { width, ..Default::default() }, Transform::identity(), None);
    }
}

impl Chart {
    /// The data range over all values and bands, padded by 5 %.
    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for s in &self.series {
            for (k, (&x, &y)) in s.x.iter().zip(&s.y).enumerate() {
                if !(x.is_finite() && y.is_finite()) {
                    continue;
                }
                let h = s.half_width.get(k).copied().filter(|h| h.is_finite()).unwrap_or(0.0);
                (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y - h), y1.max(y + h));
            }
        }
        for (x, _) in &self.x_ticks {
            (x0, x1) = (x0.min(*x), x1.max(*x));
        }
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if x1 - x0 < 1e-12 {
            (x0, x1) = (x0 - 0.5, x1 + 0.5);
        }
        if y1 - y0 < 1e-12 {
            (y0, y1) = (y0 - 0.5, y1 + 0.5);
        }
        let (px, py) = (0.05 * (x1 - x0), 0.05 * (y1 - y0));
        ((x0 - px, x1 + px), (y0 - py, y1 + py))
    }

    /// Draws the chart into a PNG at `path`.
    pub fn save(&self, path: &Path) -> anyhow::Result<()> {
        let mut pm = Pixmap::new(W as u32, H as u32).ok_or_else(|| anyhow::anyhow!("cannot allocate the figure"))?;
        pm.fill(Color::WHITE);
        let ((x0, x1), (y0, y1)) = self.ranges();
        let (pw, ph) = (W - LEFT - RIGHT, H - TOP - BOTTOM);
        let map =
            |x: f64, y: f64| (LEFT + ((x - x0) / (x1 - x0)) as f32 * pw, TOP + ph - ((y - y0) / (y1 - y0)) as f32 * ph);
        // Frame, grid and ticks.
        let mut frame = PathBuilder::new();
        frame.move_to(LEFT, TOP);
        frame.line_to(LEFT, TOP + ph);
        frame.line_to(LEFT + pw, TOP + ph);
        stroke(&mut pm, frame, [0, 0, 0], 1.0);
        for k in 0..=4 {
            let y = y0 + (y1 - y0) * f64::from(k) / 4.0;
            let (_, py) = map(x0, y);
            let mut grid = PathBuilder::new();
            grid.move_to(LEFT, py);
            grid.line_to(LEFT + pw, py);
            stroke(&mut pm, grid, [225, 225, 225], 1.0);
            let l = label(y);
            text(&mut pm, &l, LEFT - 6.0 - text_width(&l, 2.0), py - 4.0, 2.0);
        }
        let ticks: Vec<(f64, String)> = if self.x_ticks.is_empty() {
            (0..=4).map(|k| x0 + (x1 - x0) * f64::from(k) / 4.0).map(|x| (x, label(x))).collect()
        } else {
            self.x_ticks.clone()
        };
        for (x, l) in &ticks {
            let (px, _) = map(*x, y0);
            let mut tick = PathBuilder::new();
            tick.move_to(px, TOP + ph);
            tick.line_to(px, TOP + ph + 5.0);
            stroke(&mut pm, tick, [0, 0, 0], 1.0);
            text(&mut pm, l, px - text_width(l, 2.0) / 2.0, TOP + ph + 9.0, 2.0);
        }
        text(&mut pm, &self.title, LEFT, 14.0, 3.0);
        text(&mut pm, &self.x_label, LEFT + pw / 2.0 - text_width(&self.x_label, 2.0) / 2.0, H - 24.0, 2.0);
        text(&mut pm, &self.y_label, 8.0, TOP - 18.0, 2.0);
        // Series.
        for s in &self.series {
            let pts: Vec<(f64, f64, f64)> =
                s.x.iter()
                    .zip(&s.y)
                    .enumerate()
                    .filter(|(_, (x, y))| x.is_finite() && y.is_finite())
                    .map(|(k, (x, y))| (*x, *y, s.half_width.get(k).copied().unwrap_or(f64::NAN)))
                    .collect();
            if pts.is_empty() {
                continue;
            }
            match self.style {
                Style::Lines => {
                    let banded: Vec<&(f64, f64, f64)> = pts.iter().filter(|p| p.2.is_finite()).collect();
                    if banded.len() >= 2 {
                        let mut band = PathBuilder::new();
                        let (bx, by) = map(banded[0].0, banded[0].1 + banded[0].2);
                        band.move_to(bx, by);
                        for p in &banded[1..] {
                            let (bx, by) = map(p.0, p.1 + p.2);
                            band.line_to(bx, by);
                        }
                        for p in banded.iter().rev() {
                            let (bx, by) = map(p.0, p.1 - p.2);
                            band.line_to(bx, by);
                        }
                        band.close();
                        if let Some(path) = band.finish() {
                            pm.fill_path(&path, &paint(s.rgb, 60), FillRule::Winding, Transform::identity(), None);
                        }
                    }
                    let mut line = PathBuilder::new();
                    for (k, p) in pts.iter().enumerate() {
                        let (px, py) = map(p.0, p.1);
                        if k == 0 { line.move_to(px, py) } else { line.line_to(px, py) }
                    }
                    stroke(&mut pm, line, s.rgb, 2.0);
                }
                Style::Points => {
                    let mut line = PathBuilder::new();
                    for (k, p) in pts.iter().enumerate() {
                        let (px, py) = map(p.0, p.1);
                        if k == 0 {
                            line.move_to(px, py)
                        } else {
                            line.line_to(px, py)
                        }
                        if p.2.is_finite() {
                            let (_, top) = map(p.0, p.1 + p.2);
                            let (_, bottom) = map(p.0, p.1 - p.2);
                            let mut bar = PathBuilder::new();
                            bar.move_to(px, top);
                            bar.line_to(px, bottom);
                            bar.move_to(px - 5.0, top);
                            bar.line_to(px + 5.0, top);
                            bar.move_to(px - 5.0, bottom);
                            bar.line_to(px + 5.0, bottom);
                            stroke(&mut pm, bar, s.rgb, 1.5);
                        }
                        if let Some(dot) = PathBuilder::from_circle(px, py, 4.0) {
                            pm.fill_path(&dot, &paint(s.rgb, 255), FillRule::Winding, Transform::identity(), None);
                        }
                    }
                    stroke(&mut pm, line, s.rgb, 1.0);
                }
            }
        }
        // Legend, top right, one line per series.
        let mut ly = TOP + 6.0;
        for s in &self.series {
            let lx = LEFT + pw - text_width(&s.label, 2.0) - 8.0;
            text_coloured(&mut pm, &s.label, lx, ly, 2.0, s.rgb);
            ly += 12.0;
        }
        pm.save_png(path).map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chart_with_bands_and_points_writes_a_png_of_its_size() {
        let dir = tempfile::tempdir().unwrap();
        let s = Series {
            label: "PA-PPO".into(),
            rgb: PALETTE[0],
            x: vec![0.0, 1.0, 2.0],
            y: vec![1.0, 2.0, 1.5],
            half_width: vec![0.2, f64::NAN, 0.3],
        };
        for style in [Style::Lines, Style::Points] {
            let path = dir.path().join(format!("{style:?}.png"));
            let chart = Chart {
                title: "return".into(),
                x_label: "decisions".into(),
                y_label: "R".into(),
                x_ticks: Vec::new(),
                style,
                series: vec![s.clone()],
            };
            chart.save(&path).unwrap();
            let png = Pixmap::load_png(&path).unwrap();
            assert_eq!((png.width(), png.height()), (W as u32, H as u32));
            // The series' colour is on the canvas.
            let c = PALETTE[0];
            let hit =
                png.pixels().iter().any(|p| (p.red(), p.green(), p.blue()) == (c[0], c[1], c[2]) && p.alpha() == 255);
            assert!(hit, "{style:?}: the series is drawn");
        }
    }
}
