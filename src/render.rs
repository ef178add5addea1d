//! Top-down PNG pictures of an episode.
//!
//! [`Frame::capture`] snapshots the vehicles of a [`Simulator`]; [`render_strip`] draws a
//! sequence of frames as a grid of panels (one per frame, [`RenderOptions::columns`] per row)
//! with a legend strip underneath, and [`save_png`] writes the result.
//!
//! Each panel shows the intersection from above, north at the top (world y up, pixel y down),
//! centred on the intersection's centre: grass, the road surface of the four arms and the
//! central square (with kerb corners following the right turns), dashed centre lines and stop
//! lines on the arms, and the vehicles as oriented rectangles coloured by driving style (the AV
//! white with a heavy outline), with a dark windscreen bar marking the front end. Vehicles that
//! have committed to crossing get a white halo; crashed vehicles a dark cross. The panel's time
//! is written in its top-left corner ("t=3.0s") with a small built-in bitmap font, since
//! tiny-skia has no text and no system fonts are assumed.
//!
//! Nothing here panics on bad input: degenerate options, layouts, frames or vehicle values give
//! a [`RenderError`] or, for a single unusable vehicle, are skipped.

use socialdrive_sim::Simulator;
use socialdrive_sim::geometry::{OrientedBox, Vec2, right_of};
use socialdrive_sim::layout::{Arm, Layout, LayoutConfig};
use socialdrive_sim::style::Style;
use socialdrive_sim::vehicle::Role;
use std::fmt;
use std::path::{Path as FsPath, PathBuf};
use tiny_skia::{
    Color, FillRule, LineCap, Paint, Path, PathBuilder, Pixmap, PixmapPaint, Rect, Stroke, StrokeDash, Transform,
};

/// An opaque RGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Rgb {
    pub r: u8,
    pub g: u8,
    pub b: u8,
}

impl Rgb {
    pub const fn new(r: u8, g: u8, b: u8) -> Self {
        Self { r, g, b }
    }

    /// The colour with opacity `alpha` (0 transparent, 255 opaque).
    fn with_alpha(self, alpha: u8) -> Color {
        Color::from_rgba8(self.r, self.g, self.b, alpha)
    }

    fn opaque(self) -> Color {
        self.with_alpha(u8::MAX)
    }
}

/// The colours of the pictures.
pub mod palette {
    use super::Rgb;

    /// Around the road.
    pub const GRASS: Rgb = Rgb::new(106, 142, 78);
    /// The road surface (arms and central square).
    pub const ROAD: Rgb = Rgb::new(74, 76, 82);
    /// Centre lines and stop lines.
    pub const MARKING: Rgb = Rgb::new(236, 236, 226);
    /// The autonomous vehicle's body.
    pub const AV: Rgb = Rgb::new(250, 250, 250);
    /// Human drivers, by style.
    pub const AGGRESSIVE: Rgb = Rgb::new(214, 48, 49);
    pub const MODERATE: Rgb = Rgb::new(240, 163, 20);
    pub const CONSERVATIVE: Rgb = Rgb::new(46, 110, 214);
    /// Vehicle outlines, the windscreen (front) mark and crash crosses.
    pub const OUTLINE: Rgb = Rgb::new(22, 22, 26);
    /// The halo of a vehicle committed to crossing.
    pub const COMMITTED_HALO: Rgb = Rgb::new(255, 255, 255);
    /// Between panels and behind the legend.
    pub const BACKDROP: Rgb = Rgb::new(32, 33, 38);
    /// Text.
    pub const TEXT: Rgb = Rgb::new(245, 245, 245);
    /// Behind the time label (drawn translucent).
    pub const LABEL_BACKGROUND: Rgb = Rgb::new(0, 0, 0);
}

/// Opacity of the time label's background.
const LABEL_BACKGROUND_ALPHA: u8 = 170;
/// Opacity of the windscreen mark.
const WINDSCREEN_ALPHA: u8 = 200;

/// The body colour of an HV of `style`.
pub fn style_colour(style: Style) -> Rgb {
    match style {
        Style::Aggressive => palette::AGGRESSIVE,
        Style::Moderate => palette::MODERATE,
        Style::Conservative => palette::CONSERVATIVE,
    }
}

/// The body colour of a vehicle: the AV's own, or its style's for an HV.
pub fn vehicle_colour(role: Role, style: Style) -> Rgb {
    match role {
        Role::Av => palette::AV,
        Role::Hv => style_colour(style),
    }
}

/// One vehicle at one instant, as drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleSnapshot {
    pub id: u32,
    pub role: Role,
    pub style: Style,
    /// Centre [m], intersection frame (x east, y north).
    pub position: Vec2,
    /// Heading [rad], counter-clockwise from east.
    pub heading: f64,
    /// Body length [m].
    pub length: f64,
    /// Body width [m].
    pub width: f64,
    /// Speed [m/s].
    pub speed: f64,
    /// Has claimed its way through the intersection.
    pub committed: bool,
    /// Has collided.
    pub crashed: bool,
}

/// The vehicles of an episode at one instant.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Frame {
    /// Simulated time [s].
    pub time: f64,
    pub vehicles: Vec<VehicleSnapshot>,
}

impl Frame {
    /// Snapshots the simulator's vehicles and time.
    pub fn capture(sim: &Simulator) -> Frame {
        let vehicles = sim
            .vehicles()
            .iter()
            .map(|v| VehicleSnapshot {
                id: v.id,
                role: v.role,
                style: v.style,
                position: v.state.position,
                heading: v.state.heading,
                length: v.length,
                width: v.width,
                speed: v.state.speed,
                committed: v.committed,
                crashed: v.crashed,
            })
            .collect();
        Frame { time: sim.time(), vehicles }
    }
}

/// How pictures are drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Scale [px/m]; must be positive and finite.
    pub pixels_per_metre: f32,
    /// Each panel shows the square of this half size around the intersection's centre [m];
    /// must be positive and finite.
    pub view_half_size: f32,
    /// Panels per row; must be at least 1.
    pub columns: usize,
}

impl Default for RenderOptions {
    fn default() -> Self {
        // The AV starts 35 ± 5 m before its 11 m entry (46 m out on average): 55 m keeps it in
        // view from the first frame.
        Self { pixels_per_metre: 5.0, view_half_size: 55.0, columns: 4 }
    }
}

/// The largest picture drawn, in either dimension [px].
pub const MAX_DIMENSION: u32 = 16_384;

/// Why a picture could not be drawn or written.
#[derive(Debug)]
pub enum RenderError {
    /// No frames to draw.
    NoFrames,
    /// `RenderOptions` unusable (the reason says which field).
    InvalidOptions(String),
    /// The layout's dimensions are unusable.
    InvalidLayout(String),
    /// The picture would exceed [`MAX_DIMENSION`] or could not be allocated.
    TooLarge { width: u64, height: u64 },
    /// PNG encoding failed.
    Encode { path: PathBuf, message: String },
    /// Writing the PNG file failed.
    Write { path: PathBuf, source: std::io::Error },
}

impl fmt::Display for RenderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RenderError::NoFrames => write!(f, "nothing to render: no frames"),
            RenderError::InvalidOptions(why) => write!(f, "invalid render options: {why}"),
            RenderError::InvalidLayout(why) => write!(f, "cannot render layout: {why}"),
            RenderError::TooLarge { width, height } => {
                write!(f, "picture of {width}×{height} px is too large (at most {MAX_DIMENSION} px a side)")
            }
            RenderError::Encode { path, message } => {
                write!(f, "cannot encode PNG for {}: {message}", path.display())
            }
            RenderError::Write { path, source } => write!(f, "cannot write PNG {}: {source}", path.display()),
        }
    }
}

impl std::error::Error for RenderError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            RenderError::Write { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Where everything goes in a strip: panel size, grid, gaps, legend, whole picture [px].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StripLayout {
    /// Side of a (square) panel.
    pub panel_px: u32,
    /// Panels per row actually used (`min(options.columns, frames)`).
    pub columns: u32,
    pub rows: u32,
    /// Backdrop between panels and around the grid.
    pub gap_px: u32,
    /// Height of the legend strip below the grid.
    pub legend_px: u32,
    pub width: u32,
    pub height: u32,
    /// Size of one bitmap-font pixel.
    pub text_scale: u32,
    pixels_per_metre: f32,
}

impl StripLayout {
    /// The arrangement of `frame_count` panels under `opts`, or why there is none.
    pub fn new(frame_count: usize, opts: &RenderOptions) -> Result<StripLayout, RenderError> {
        validate_options(opts)?;
        if frame_count == 0 {
            return Err(RenderError::NoFrames);
        }
        let side = 2.0 * f64::from(opts.view_half_size) * f64::from(opts.pixels_per_metre);
        if side.round() < 1.0 {
            return Err(RenderError::InvalidOptions(format!(
                "a panel of {side:.3} px is smaller than one pixel (raise pixels_per_metre or view_half_size)"
            )));
        }
        let too_large = |w: f64, h: f64| RenderError::TooLarge { width: w as u64, height: h as u64 };
        if side.round() > f64::from(MAX_DIMENSION) {
            return Err(too_large(side.round(), side.round()));
        }
        let panel_px = side.round() as u32;
        let columns = frame_count.min(opts.columns);
        let rows = frame_count.div_ceil(columns);
        let gap_px = (panel_px / 120).clamp(2, 8);
        let text_scale = (panel_px / 170).clamp(1, 6);
        let grid_w = columns as f64 * f64::from(panel_px + gap_px) + f64::from(gap_px);
        let grid_h = rows as f64 * f64::from(panel_px + gap_px) + f64::from(gap_px);
        if grid_w > f64::from(MAX_DIMENSION) || grid_h > f64::from(MAX_DIMENSION) {
            return Err(too_large(grid_w, grid_h));
        }
        let width = grid_w as u32;
        let legend_px = legend_height(width, text_scale);
        let height = grid_h as u32 + legend_px;
        if height > MAX_DIMENSION {
            return Err(too_large(grid_w, f64::from(height)));
        }
        Ok(StripLayout {
            panel_px,
            columns: columns as u32,
            rows: rows as u32,
            gap_px,
            legend_px,
            width,
            height,
            text_scale,
            pixels_per_metre: opts.pixels_per_metre,
        })
    }

    /// Top-left pixel of panel `index` (row-major), if the grid has that cell.
    pub fn panel_origin(&self, index: usize) -> Option<(u32, u32)> {
        let columns = self.columns as usize;
        if index >= columns * self.rows as usize {
            return None;
        }
        let step = self.panel_px + self.gap_px;
        let (col, row) = ((index % columns) as u32, (index / columns) as u32);
        Some((self.gap_px + col * step, self.gap_px + row * step))
    }

    /// Where world point `p` [m] falls in panel `index` [px, in the whole picture].
    pub fn world_to_pixel(&self, index: usize, p: Vec2) -> Option<(f32, f32)> {
        let (x0, y0) = self.panel_origin(index)?;
        let (x, y) = self.panel_transform().map_point(p);
        Some((x0 as f32 + x, y0 as f32 + y))
    }

    /// World [m] → panel pixels: centre of the intersection at the panel's centre, y up.
    fn panel_transform(&self) -> WorldTransform {
        let centre = 0.5 * self.panel_px as f32;
        WorldTransform(Transform::from_row(self.pixels_per_metre, 0.0, 0.0, -self.pixels_per_metre, centre, centre))
    }

    /// Top of the legend strip.
    fn legend_top(&self) -> u32 {
        self.height - self.legend_px
    }
}

/// The world-to-pixel transform of a panel.
#[derive(Debug, Clone, Copy)]
struct WorldTransform(Transform);

impl WorldTransform {
    fn map_point(&self, p: Vec2) -> (f32, f32) {
        let t = self.0;
        let (x, y) = (p.x as f32, p.y as f32);
        (t.sx * x + t.kx * y + t.tx, t.ky * x + t.sy * y + t.ty)
    }
}

fn validate_options(opts: &RenderOptions) -> Result<(), RenderError> {
    let positive = |v: f32| v.is_finite() && v > 0.0;
    if !positive(opts.pixels_per_metre) {
        return Err(RenderError::InvalidOptions(format!(
            "pixels_per_metre must be positive and finite, got {}",
            opts.pixels_per_metre
        )));
    }
    if !positive(opts.view_half_size) {
        return Err(RenderError::InvalidOptions(format!(
            "view_half_size must be positive and finite, got {}",
            opts.view_half_size
        )));
    }
    if opts.columns == 0 {
        return Err(RenderError::InvalidOptions("columns must be at least 1".into()));
    }
    Ok(())
}

fn validate_layout(cfg: &LayoutConfig) -> Result<(), RenderError> {
    let fields = [
        ("lane_width", cfg.lane_width),
        ("right_turn_radius", cfg.right_turn_radius),
        ("approach_length", cfg.approach_length),
        ("exit_length", cfg.exit_length),
    ];
    for (name, value) in fields {
        if !value.is_finite() || value < 0.0 {
            return Err(RenderError::InvalidLayout(format!("{name} must be finite and non-negative, got {value}")));
        }
    }
    if cfg.lane_width <= 0.0 {
        return Err(RenderError::InvalidLayout("lane_width must be positive".into()));
    }
    Ok(())
}

/// Draws `frames` as a grid of panels with a legend strip underneath; see the module docs.
pub fn render_strip(layout: &Layout, frames: &[Frame], opts: &RenderOptions) -> Result<Pixmap, RenderError> {
    let strip = StripLayout::new(frames.len(), opts)?;
    validate_layout(&layout.config)?;
    let mut picture = new_pixmap(strip.width, strip.height)?;
    picture.fill(palette::BACKDROP.opaque());
    for (index, frame) in frames.iter().enumerate() {
        let panel = draw_panel(&layout.config, frame, &strip, opts.view_half_size)?;
        // `panel_origin` is Some for every frame index by construction of the grid.
        if let Some((x, y)) = strip.panel_origin(index) {
            picture.draw_pixmap(
                x as i32,
                y as i32,
                panel.as_ref(),
                &PixmapPaint::default(),
                Transform::identity(),
                None,
            );
        }
    }
    draw_legend(&mut picture, &strip);
    Ok(picture)
}

/// Encodes `pixmap` as PNG and writes it to `path`.
pub fn save_png(pixmap: &Pixmap, path: impl AsRef<FsPath>) -> Result<(), RenderError> {
    let path = path.as_ref();
    let bytes =
        pixmap.encode_png().map_err(|e| RenderError::Encode { path: path.to_path_buf(), message: e.to_string() })?;
    std::fs::write(path, bytes).map_err(|source| RenderError::Write { path: path.to_path_buf(), source })
}

fn new_pixmap(width: u32, height: u32) -> Result<Pixmap, RenderError> {
    Pixmap::new(width, height).ok_or(RenderError::TooLarge { width: u64::from(width), height: u64::from(height) })
}

fn solid_paint(color: Color) -> Paint<'static> {
    let mut paint = Paint::default();
    paint.set_color(color);
    paint.anti_alias = true;
    paint
}

/// A closed polygon through `points` [m]; `None` if degenerate or not finite.
fn polygon(points: &[Vec2]) -> Option<Path> {
    let (first, rest) = points.split_first()?;
    let mut pb = PathBuilder::new();
    pb.move_to(first.x as f32, first.y as f32);
    for p in rest {
        pb.line_to(p.x as f32, p.y as f32);
    }
    pb.close();
    pb.finish()
}

/// An open polyline from `a` to `b` [m].
fn segment(a: Vec2, b: Vec2) -> Option<Path> {
    let mut pb = PathBuilder::new();
    pb.move_to(a.x as f32, a.y as f32);
    pb.line_to(b.x as f32, b.y as f32);
    pb.finish()
}

/// The quadrilateral of points `axis * t + across * l` for t in `along`, l in `lateral` [m].
fn strip_polygon(axis: Vec2, across: Vec2, along: (f64, f64), lateral: (f64, f64)) -> Option<Path> {
    let at = |t: f64, l: f64| axis * t + across * l;
    polygon(&[at(along.0, lateral.0), at(along.1, lateral.0), at(along.1, lateral.1), at(along.0, lateral.1)])
}

/// One panel: the intersection, the frame's vehicles, the time label.
fn draw_panel(cfg: &LayoutConfig, frame: &Frame, strip: &StripLayout, view_half: f32) -> Result<Pixmap, RenderError> {
    let mut panel = new_pixmap(strip.panel_px, strip.panel_px)?;
    panel.fill(palette::GRASS.opaque());
    let ts = strip.panel_transform().0;
    // Nothing beyond the panel's diagonal is visible; cap lengths there to keep paths short.
    let reach = f64::from(view_half) * std::f64::consts::SQRT_2 + 1.0;
    draw_road(&mut panel, cfg, ts, reach);
    draw_markings(&mut panel, cfg, ts, reach);
    let visible = |v: &&VehicleSnapshot| {
        let margin = f64::from(view_half) + v.length.abs().max(v.width.abs()) + 1.0;
        v.position.x.abs() <= margin && v.position.y.abs() <= margin
    };
    // The AV last, so that it is never hidden under an HV.
    let (avs, hvs): (Vec<&VehicleSnapshot>, Vec<&VehicleSnapshot>) =
        frame.vehicles.iter().filter(visible).partition(|v| v.role == Role::Av);
    for v in hvs.into_iter().chain(avs) {
        draw_vehicle(&mut panel, v, ts);
    }
    draw_time_label(&mut panel, frame.time, strip.text_scale);
    Ok(panel)
}

/// Road surface: the central square with kerb corners, and each arm's two lanes.
fn draw_road(panel: &mut Pixmap, cfg: &LayoutConfig, ts: Transform, reach: f64) {
    let road = solid_paint(palette::ROAD.opaque());
    let grass = solid_paint(palette::GRASS.opaque());
    let e = cfg.entry_distance();
    let w = cfg.lane_width;
    if let Some(square) = polygon(&[Vec2::new(-e, -e), Vec2::new(e, -e), Vec2::new(e, e), Vec2::new(-e, e)]) {
        panel.fill_path(&square, &road, FillRule::Winding, ts, None);
    }
    // The kerbs follow the right turns: quarter circles tangent to the arms' outer edges.
    let kerb_radius = e - w;
    if kerb_radius > 0.0 {
        for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
            if let Some(disc) = PathBuilder::from_circle((sx * e) as f32, (sy * e) as f32, kerb_radius as f32) {
                panel.fill_path(&disc, &grass, FillRule::Winding, ts, None);
            }
        }
    }
    for arm in Arm::ALL {
        let out = arm.outward();
        let inbound_right = right_of(-out);
        let outbound_right = right_of(out);
        let lanes = [(inbound_right, cfg.approach_length), (outbound_right, cfg.exit_length)];
        for (across, length) in lanes {
            let end = (e + length).min(reach.max(e));
            if end > e {
                if let Some(lane) = strip_polygon(out, across, (e, end), (0.0, w)) {
                    panel.fill_path(&lane, &road, FillRule::Winding, ts, None);
                }
            }
        }
    }
}

/// Dashed centre lines along the arms and a stop line across each approach's end.
fn draw_markings(panel: &mut Pixmap, cfg: &LayoutConfig, ts: Transform, reach: f64) {
    let paint = solid_paint(palette::MARKING.opaque());
    let e = cfg.entry_distance();
    let w = cfg.lane_width;
    let line_width = (0.06 * w).clamp(0.1, 0.3) as f32;
    let dashed = Stroke {
        width: line_width,
        line_cap: LineCap::Butt,
        dash: StrokeDash::new(vec![3.0, 3.0], 0.0),
        ..Stroke::default()
    };
    let stop_width = (0.12 * w).clamp(0.2, 0.6);
    let stop = Stroke { width: stop_width as f32, line_cap: LineCap::Butt, ..Stroke::default() };
    for arm in Arm::ALL {
        let out = arm.outward();
        let centre_end = (e + cfg.approach_length.min(cfg.exit_length)).min(reach.max(e));
        if centre_end > e {
            if let Some(line) = segment(out * e, out * centre_end) {
                panel.stroke_path(&line, &paint, &dashed, ts, None);
            }
        }
        if cfg.approach_length >= stop_width {
            let at = out * (e + 0.5 * stop_width);
            if let Some(line) = segment(at, at + right_of(-out) * w) {
                panel.stroke_path(&line, &paint, &stop, ts, None);
            }
        }
    }
}

/// A vehicle: optional committed halo, body, outline, windscreen mark, optional crash cross.
/// Vehicles with non-finite or non-positive dimensions are skipped.
fn draw_vehicle(panel: &mut Pixmap, v: &VehicleSnapshot, ts: Transform) {
    let usable = |x: f64| x.is_finite() && x > 0.0;
    if !(usable(v.length) && usable(v.width) && v.heading.is_finite()) {
        return;
    }
    let body = OrientedBox::new(v.position, v.heading, v.length, v.width);
    let Some(outline) = polygon(&body.corners()) else { return };
    if v.committed {
        let halo = Stroke { width: 1.1, ..Stroke::default() };
        panel.stroke_path(&outline, &solid_paint(palette::COMMITTED_HALO.opaque()), &halo, ts, None);
    }
    let fill = solid_paint(vehicle_colour(v.role, v.style).opaque());
    panel.fill_path(&outline, &fill, FillRule::Winding, ts, None);
    let edge_width = if v.role == Role::Av { 0.45 } else { 0.2 };
    let edge = Stroke { width: edge_width, ..Stroke::default() };
    panel.stroke_path(&outline, &solid_paint(palette::OUTLINE.opaque()), &edge, ts, None);
    if let Some(windscreen) = windscreen(&body) {
        panel.fill_path(
            &windscreen,
            &solid_paint(palette::OUTLINE.with_alpha(WINDSCREEN_ALPHA)),
            FillRule::Winding,
            ts,
            None,
        );
    }
    if v.crashed {
        draw_cross(panel, &body, ts);
    }
}

/// A dark bar across the front of the body, well clear of its centre.
fn windscreen(body: &OrientedBox) -> Option<Path> {
    let across = Vec2::new(-body.axis.y, body.axis.x);
    let (front, back) = (0.62 * body.half_length, 0.36 * body.half_length);
    let half = 0.8 * body.half_width;
    let at = |t: f64, l: f64| body.centre + body.axis * t + across * l;
    polygon(&[at(front, half), at(back, half), at(back, -half), at(front, -half)])
}

/// A cross over a crashed vehicle's body.
fn draw_cross(panel: &mut Pixmap, body: &OrientedBox, ts: Transform) {
    let [a, b, c, d] = body.corners();
    let stroke = Stroke { width: 0.5, line_cap: LineCap::Round, ..Stroke::default() };
    let paint = solid_paint(palette::OUTLINE.opaque());
    for (p, q) in [(a, c), (b, d)] {
        if let Some(line) = segment(p, q) {
            panel.stroke_path(&line, &paint, &stroke, ts, None);
        }
    }
}

/// The time ("t=3.0s") on a translucent box in the panel's top-left corner.
fn draw_time_label(panel: &mut Pixmap, time: f64, scale: u32) {
    let text = format_time(time);
    let pad = 2 * scale;
    let (w, h) = (font::text_width(&text, scale) + 2 * pad, font::GLYPH_HEIGHT * scale + 2 * pad);
    let margin = pad;
    if let Some(rect) = Rect::from_xywh(margin as f32, margin as f32, w as f32, h as f32) {
        let paint = solid_paint(palette::LABEL_BACKGROUND.with_alpha(LABEL_BACKGROUND_ALPHA));
        panel.fill_rect(rect, &paint, Transform::identity(), None);
    }
    font::draw_text(panel, &text, margin + pad, margin + pad, scale, palette::TEXT);
}

/// "t=3.0s"; "t=?" for a time that is not a number.
fn format_time(time: f64) -> String {
    if time.is_finite() { format!("t={time:.1}s") } else { "t=?".to_string() }
}

/// What the legend explains: a swatch (body colour, committed halo) and a label.
const LEGEND: [(Rgb, bool, &str); 5] = [
    (palette::AV, false, "AV"),
    (palette::AGGRESSIVE, false, "AGGRESSIVE"),
    (palette::MODERATE, false, "MODERATE"),
    (palette::CONSERVATIVE, false, "CONSERVATIVE"),
    (palette::ROAD, true, "COMMITTED"),
];

/// Sizes of the legend's parts for text scale `scale` [px].
struct LegendMetrics {
    pad: u32,
    line: u32,
    swatch_w: u32,
    swatch_h: u32,
}

impl LegendMetrics {
    fn new(scale: u32) -> Self {
        let text_h = font::GLYPH_HEIGHT * scale;
        Self { pad: 3 * scale, line: text_h + 4 * scale, swatch_w: 2 * text_h, swatch_h: text_h }
    }

    fn entry_width(&self, label: &str, scale: u32) -> u32 {
        self.swatch_w + self.pad + font::text_width(label, scale)
    }
}

/// Top-left corners of the legend entries, relative to the legend strip, flowing into rows
/// within `width`.
fn legend_positions(width: u32, scale: u32) -> Vec<(u32, u32)> {
    let m = LegendMetrics::new(scale);
    let gap = 4 * m.pad;
    let (mut x, mut y) = (m.pad, m.pad);
    let mut positions = Vec::with_capacity(LEGEND.len());
    for (_, _, label) in LEGEND {
        let w = m.entry_width(label, scale);
        if x > m.pad && x + w + m.pad > width {
            x = m.pad;
            y += m.line;
        }
        positions.push((x, y));
        x += w + gap;
    }
    positions
}

fn legend_height(width: u32, scale: u32) -> u32 {
    let m = LegendMetrics::new(scale);
    let last_row = legend_positions(width, scale).last().map_or(0, |p| p.1);
    last_row + m.line + m.pad
}

/// The legend strip at the bottom of the picture.
fn draw_legend(picture: &mut Pixmap, strip: &StripLayout) {
    let scale = strip.text_scale;
    let m = LegendMetrics::new(scale);
    let top = strip.legend_top();
    for ((colour, committed, label), (x, y)) in LEGEND.iter().zip(legend_positions(strip.width, scale)) {
        let (x, y) = (x, top + y);
        let swatch_y = y;
        if *committed {
            fill_px_rect(
                picture,
                x.saturating_sub(scale),
                swatch_y.saturating_sub(scale),
                m.swatch_w + 2 * scale,
                m.swatch_h + 2 * scale,
                palette::COMMITTED_HALO,
            );
        }
        fill_px_rect(picture, x, swatch_y, m.swatch_w, m.swatch_h, palette::OUTLINE);
        fill_px_rect(picture, x + 1, swatch_y + 1, m.swatch_w.saturating_sub(2), m.swatch_h.saturating_sub(2), *colour);
        font::draw_text(picture, label, x + m.swatch_w + m.pad, y, scale, palette::TEXT);
    }
}

/// Fills a pixel-aligned rectangle (clipped to the pixmap; empty ones are ignored).
fn fill_px_rect(pixmap: &mut Pixmap, x: u32, y: u32, w: u32, h: u32, colour: Rgb) {
    if let Some(rect) = Rect::from_xywh(x as f32, y as f32, w as f32, h as f32) {
        let mut paint = solid_paint(colour.opaque());
        paint.anti_alias = false;
        pixmap.fill_rect(rect, &paint, Transform::identity(), None);
    }
}

/// A 5×7 bitmap font: digits, upper-case letters, `s`, `t`, and `. = - : ?` and space.
/// Other lower-case letters are drawn upper-case; unknown characters as `?`.
mod font {
    use super::{Rgb, fill_px_rect};
    use tiny_skia::Pixmap;

    pub const GLYPH_WIDTH: u32 = 5;
    pub const GLYPH_HEIGHT: u32 = 7;
    /// Blank columns after each glyph.
    const SPACING: u32 = 1;

    /// Rows top to bottom; bit 4 is the leftmost column.
    fn glyph(c: char) -> [u8; 7] {
        match c {
            '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
            '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
            '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
            '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
            '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
            '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
            '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
            '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
            '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
            '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
            '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C],
            '=' => [0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00],
            '-' => [0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00],
            ':' => [0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00],
            ' ' => [0x00; 7],
            's' => [0x00, 0x00, 0x0E, 0x10, 0x0E, 0x01, 0x1E],
            't' => [0x08, 0x08, 0x1C, 0x08, 0x08, 0x09, 0x06],
            'A' => [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
            'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
            'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
            'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
            'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
            'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
            'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
            'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
            'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
            'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
            'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
            'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
            'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
            'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
            'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
            'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
            'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
            'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
            'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
            'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
            'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
            'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
            'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
            'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
            'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
            'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
            c if c.is_ascii_lowercase() => glyph(c.to_ascii_uppercase()),
            _ => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x00, 0x04],
        }
    }

    /// Width of `text` at `scale` [px] (no trailing spacing).
    pub fn text_width(text: &str, scale: u32) -> u32 {
        let n = text.chars().count() as u32;
        (n * (GLYPH_WIDTH + SPACING)).saturating_sub(SPACING) * scale
    }

    /// Draws `text` with its top-left corner at (`x`, `y`), each font pixel `scale` px square.
    pub fn draw_text(pixmap: &mut Pixmap, text: &str, x: u32, y: u32, scale: u32, colour: Rgb) {
        for (i, c) in text.chars().enumerate() {
            let gx = x + i as u32 * (GLYPH_WIDTH + SPACING) * scale;
            for (row, bits) in glyph(c).iter().enumerate() {
                for col in 0..GLYPH_WIDTH {
                    if bits & (1 << (GLYPH_WIDTH - 1 - col)) != 0 {
                        fill_px_rect(pixmap, gx + col * scale, y + row as u32 * scale, scale, scale, colour);
                    }
                }
            }
        }
    }
}
