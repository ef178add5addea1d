//! `curves.png` of a training run: one panel per figure (return R_global, R_E and R_C; success
//! and collision rate; approx-KL; entropy; explained variance; the safety multiplier and the
//! episode cost; the gradient norms; decisions/s) against the
//! decisions trained on, drawn with tiny-skia. Each panel has a title and a legend, its
//! y-range printed at its left edge (bottom and top); the numbers themselves are in
//! `metrics.csv`.

use socialdrive_dpl::plot::{label, text, text_coloured, text_width};
use std::path::Path;
use tiny_skia::{Color, Paint, PathBuilder, Pixmap, Stroke, Transform};

const PANEL_W: f32 = 420.0;
const PANEL_H: f32 = 220.0;
const COLS: usize = 2;
const PAD: f32 = 50.0;

/// A panel: its title and the (column, legend, colour) series drawn together.
type Panel = (&'static str, &'static [(&'static str, &'static str, [u8; 3])]);

const PANELS: &[Panel] = &[
    (
        "episode return",
        &[
            ("charts/return_global", "R_global", [31, 119, 180]),
            ("charts/return_ego", "R_E", [44, 160, 44]),
            ("charts/return_coord", "R_C", [255, 127, 14]),
        ],
    ),
    (
        "outcome rates",
        &[("charts/success_rate", "success", [44, 160, 44]), ("charts/collision_rate", "collision", [214, 39, 40])],
    ),
    ("approx. KL", &[("losses/approx_kl", "KL", [148, 103, 189])]),
    ("policy entropy [nats]", &[("losses/entropy", "entropy", [140, 86, 75])]),
    ("critic explained variance", &[("losses/explained_variance", "EV", [23, 190, 207])]),
    (
        "safety: multiplier λ and episode cost x100",
        &[("safety/multiplier", "λ", [214, 39, 40]), ("safety/episode_cost_pct", "cost %", [127, 127, 127])],
    ),
    (
        "gradient norm before clipping",
        &[("grad_norm", "actor", [31, 119, 180]), ("grad_norm_critic", "critic", [255, 127, 14])],
    ),
    ("decisions per second", &[("charts/SPS", "SPS", [127, 127, 127])]),
];

fn paint(rgb: [u8; 3]) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(Color::from_rgba8(rgb[0], rgb[1], rgb[2], 255));
    p.anti_alias = true;
    p
}

/// A row's value of `col` (derived: `safety/episode_cost_pct`, the episode cost in percent).
fn column(row: &serde_json::Value, col: &str) -> Option<f64> {
    let get = |c: &str| row.get(c).and_then(|v| v.as_f64()).filter(|v| v.is_finite());
    match col {
        "safety/episode_cost_pct" => get("safety/episode_cost").map(|c| 100.0 * c),
        _ => get(col),
    }
}

/// Writes the curves of `rows` (the rows of `metrics.csv`) to `path`.
pub fn plot_curves(rows: &[serde_json::Value], path: &Path) -> anyhow::Result<()> {
    let rows_n = PANELS.len().div_ceil(COLS);
    let (w, h) = ((PANEL_W + PAD) * COLS as f32 + PAD, (PANEL_H + PAD) * rows_n as f32 + PAD);
    let mut pm = Pixmap::new(w as u32, h as u32).ok_or_else(|| anyhow::anyhow!("cannot allocate the plot"))?;
    pm.fill(Color::WHITE);
    let x: Vec<f64> = rows.iter().map(|r| r.get("decisions_total").and_then(|v| v.as_f64()).unwrap_or(0.0)).collect();
    let (x0, x1) = (0.0, x.iter().copied().fold(1.0, f64::max));
    for (i, (title, panel)) in PANELS.iter().enumerate() {
        let (ox, oy) = (PAD + (i % COLS) as f32 * (PANEL_W + PAD), PAD / 2.0 + (i / COLS) as f32 * (PANEL_H + PAD));
        let series: Vec<(Vec<Option<f64>>, [u8; 3])> =
            panel.iter().map(|(col, _, rgb)| (rows.iter().map(|r| column(r, col)).collect(), *rgb)).collect();
        let all: Vec<f64> = series.iter().flat_map(|(s, _)| s.iter().flatten().copied()).collect();
        let (mut y0, mut y1) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        if !y0.is_finite() {
            (y0, y1) = (0.0, 1.0);
        }
        if (y1 - y0).abs() < 1e-12 {
            y1 = y0 + 1.0;
        }
        let map = |xv: f64, yv: f64| {
            (ox + ((xv - x0) / (x1 - x0)) as f32 * PANEL_W, oy + PANEL_H - ((yv - y0) / (y1 - y0)) as f32 * PANEL_H)
        };
        let mut frame = PathBuilder::new();
        frame.move_to(ox, oy);
        frame.line_to(ox, oy + PANEL_H);
        frame.line_to(ox + PANEL_W, oy + PANEL_H);
        if let Some(p) = frame.finish() {
            pm.stroke_path(&p, &paint([0, 0, 0]), &Stroke::default(), Transform::identity(), None);
        }
        text(&mut pm, &label(y1), ox - PAD + 2.0, oy, 2.0);
        text(&mut pm, &label(y0), ox - PAD + 2.0, oy + PANEL_H - 10.0, 2.0);
        text(&mut pm, &label(x1), ox + PANEL_W - 40.0, oy + PANEL_H + 6.0, 2.0);
        text(&mut pm, "decisions", ox + PANEL_W / 2.0 - 36.0, oy + PANEL_H + 6.0, 2.0);
        text(&mut pm, title, ox + 6.0, oy - 12.0, 2.0);
        let mut lx = ox + PANEL_W;
        for (_, name, rgb) in panel.iter().rev() {
            lx -= text_width(name, 2.0) + 12.0;
            text_coloured(&mut pm, name, lx, oy - 12.0, 2.0, *rgb);
        }
        for (s, rgb) in &series {
            let mut pb = PathBuilder::new();
            let mut started = false;
            for (xv, yv) in x.iter().zip(s) {
                let Some(yv) = yv else { continue };
                let (px, py) = map(*xv, *yv);
                if started {
                    pb.line_to(px, py);
                } else {
                    pb.move_to(px, py);
                    started = true;
                }
            }
            if let Some(p) = pb.finish() {
                let stroke = Stroke { width: 2.0, ..Default::default() };
                pm.stroke_path(&p, &paint(*rgb), &stroke, Transform::identity(), None);
            }
        }
    }
    pm.save_png(path).map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))
}
