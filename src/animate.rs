//! Animated episodes: `socialdrive render --gif`.
//!
//! Frames come from a simulation of a seed (the rule-based AV, as the PNG strip) or from a
//! bag: its `/simulator/vehicle_states`, with each HV's style from `/simulator/ground_truth`
//! (a bag records neither commitment nor crashes per vehicle, so frames from a bag draw no
//! halos or crosses). Each frame is one panel of [`crate::render`] with its legend, and the
//! GIF plays in real time: one frame every `frame_period` seconds of simulated time, shown
//! for as long.

use crate::render::{self, Frame, RenderError, RenderOptions, VehicleSnapshot};
use socialdrive_bags::BagReader;
use socialdrive_msgs::msg::{self, GroundTruthArray, HvGroundTruth, VehicleStateArray};
use socialdrive_sim::convert::nanos_from_time;
use socialdrive_sim::geometry::Vec2;
use socialdrive_sim::layout::Layout;
use socialdrive_sim::style::Style;
use socialdrive_sim::vehicle::Role;
use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// How an animation is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GifOptions {
    /// Simulated time between two frames, and how long each is shown [s]; a multiple of
    /// 0.01 s (GIF delays are in hundredths), at least 0.02 s.
    pub frame_period: f64,
    /// How each frame is drawn (`columns` is ignored: one panel per frame).
    pub render: RenderOptions,
    /// Colour quantisation speed, 1 (best, slowest) to 30 (fastest) [-].
    pub quantiser_speed: i32,
}

impl Default for GifOptions {
    fn default() -> Self {
        Self {
            frame_period: 0.2,
            render: RenderOptions { pixels_per_metre: 4.0, view_half_size: 55.0, columns: 1 },
            quantiser_speed: 10,
        }
    }
}

/// The most frames one animation holds (100 s at the default period).
pub const MAX_FRAMES: usize = 500;

/// Why an animation could not be made.
#[derive(Debug)]
pub enum AnimateError {
    /// Unusable options (the reason says which).
    InvalidOptions(String),
    /// The bag could not be read, or lacks what an animation needs.
    Bag { path: PathBuf, message: String },
    /// Drawing a frame failed.
    Render(RenderError),
    /// GIF encoding or writing failed.
    Write { path: PathBuf, message: String },
}

impl fmt::Display for AnimateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AnimateError::InvalidOptions(why) => write!(f, "invalid animation options: {why}"),
            AnimateError::Bag { path, message } => write!(f, "bag {}: {message}", path.display()),
            AnimateError::Render(e) => write!(f, "{e}"),
            AnimateError::Write { path, message } => write!(f, "cannot write GIF {}: {message}", path.display()),
        }
    }
}

impl std::error::Error for AnimateError {}

impl From<RenderError> for AnimateError {
    fn from(e: RenderError) -> Self {
        AnimateError::Render(e)
    }
}

/// The GIF delay of `frame_period` [1/100 s], or why there is none.
pub fn delay_centiseconds(frame_period: f64) -> Result<u16, AnimateError> {
    let cs = frame_period * 100.0;
    if !cs.is_finite() || cs.round() < 2.0 || cs.round() > f64::from(u16::MAX) || (cs - cs.round()).abs() > 1e-6 {
        return Err(AnimateError::InvalidOptions(format!(
            "frame period {frame_period} s must be a multiple of 0.01 s between 0.02 s and 655 s"
        )));
    }
    Ok(cs.round() as u16)
}

/// The times of the frames of an episode that lasts `duration` [s]: 0, p, 2p, … ≤ duration.
pub fn frame_times(duration: f64, frame_period: f64) -> Result<Vec<f64>, AnimateError> {
    delay_centiseconds(frame_period)?;
    let n = (duration.max(0.0) / frame_period + 1e-9).floor() as usize + 1;
    if n > MAX_FRAMES {
        return Err(AnimateError::InvalidOptions(format!(
            "{n} frames of {frame_period} s is more than {MAX_FRAMES}: raise the frame period"
        )));
    }
    Ok((0..n).map(|k| k as f64 * frame_period).collect())
}

fn style_of(code: u8) -> Style {
    match code {
        HvGroundTruth::STYLE_AGGRESSIVE => Style::Aggressive,
        HvGroundTruth::STYLE_CONSERVATIVE => Style::Conservative,
        _ => Style::Moderate,
    }
}

/// A frame of the states, time `time` [s], HV styles from `styles` (id → style code; an HV
/// without one is drawn as moderate).
pub fn frame_of_states(states: &VehicleStateArray, styles: &HashMap<u32, u8>, time: f64) -> Frame {
    let vehicles = states
        .vehicles
        .iter()
        .map(|v| {
            let role = if v.role == msg::VehicleState::ROLE_AV { Role::Av } else { Role::Hv };
            VehicleSnapshot {
                id: v.id,
                role,
                style: styles.get(&v.id).map_or(Style::Moderate, |&s| style_of(s)),
                position: Vec2::new(v.x, v.y),
                heading: v.heading,
                length: v.length,
                width: v.width,
                speed: v.speed,
                committed: false,
                crashed: false,
            }
        })
        .collect();
    Frame { time, vehicles }
}

/// Frames from the bag at `path`: the first states at or after each multiple of
/// `frame_period` from the first states' stamp; times are relative to it.
pub fn frames_from_bag(path: &Path, frame_period: f64) -> Result<Vec<Frame>, AnimateError> {
    delay_centiseconds(frame_period)?;
    let bag_err = |message: String| AnimateError::Bag { path: path.to_path_buf(), message };
    let bag = BagReader::open(path).map_err(|e| bag_err(e.to_string()))?;
    let states_topic = "/simulator/vehicle_states";
    if bag.topic(states_topic).is_none() {
        return Err(bag_err(format!("it has no {states_topic} topic to animate")));
    }
    let mut truth: Vec<(u64, GroundTruthArray)> = Vec::new();
    if bag.topic("/simulator/ground_truth").is_some() {
        for m in bag.messages::<GroundTruthArray>("/simulator/ground_truth") {
            truth.push(m.map_err(|e| bag_err(e.to_string()))?);
        }
    }
    let mut styles: HashMap<u32, u8> = HashMap::new();
    let mut next_truth = 0;
    let period_ns = (frame_period * 1e9).round() as u64;
    let (mut start, mut next_ns) = (None, 0u64);
    let mut frames = Vec::new();
    for m in bag.messages::<VehicleStateArray>(states_topic) {
        let (_, states) = m.map_err(|e| bag_err(e.to_string()))?;
        let stamp = nanos_from_time(&states.header.stamp);
        while next_truth < truth.len() && nanos_from_time(&truth[next_truth].1.header.stamp) <= stamp {
            styles.extend(truth[next_truth].1.vehicles.iter().map(|g| (g.id, g.style)));
            next_truth += 1;
        }
        let t0 = *start.get_or_insert(stamp);
        if stamp < next_ns {
            continue;
        }
        if frames.len() == MAX_FRAMES {
            return Err(AnimateError::InvalidOptions(format!(
                "the bag holds more than {MAX_FRAMES} frames of {frame_period} s: raise the frame period"
            )));
        }
        frames.push(frame_of_states(&states, &styles, (stamp - t0) as f64 * 1e-9));
        next_ns = t0 + period_ns * frames.len() as u64;
    }
    if frames.is_empty() {
        return Err(bag_err(format!("{states_topic} holds no messages")));
    }
    Ok(frames)
}

/// Draws `frames` (one panel each) and encodes them as an endlessly looping GIF.
pub fn encode_gif(layout: &Layout, frames: &[Frame], options: &GifOptions) -> Result<Vec<u8>, AnimateError> {
    let delay = delay_centiseconds(options.frame_period)?;
    if !(1..=30).contains(&options.quantiser_speed) {
        return Err(AnimateError::InvalidOptions(format!(
            "quantiser speed {} must be in 1..=30",
            options.quantiser_speed
        )));
    }
    if frames.is_empty() {
        return Err(RenderError::NoFrames.into());
    }
    if frames.len() > MAX_FRAMES {
        return Err(AnimateError::InvalidOptions(format!("{} frames is more than {MAX_FRAMES}", frames.len())));
    }
    let opts = RenderOptions { columns: 1, ..options.render };
    let gif_err =
        |e: gif::EncodingError| AnimateError::Write { path: PathBuf::from("(memory)"), message: e.to_string() };
    // One frame as GIF input: its size and RGBA pixels (the pictures are opaque, so
    // tiny-skia's premultiplied RGBA is plain RGBA).
    let draw = |frame: &Frame| -> Result<(u16, u16, Vec<u8>), AnimateError> {
        let pixmap = render::render_strip(layout, std::slice::from_ref(frame), &opts)?;
        let (w, h) = (pixmap.width(), pixmap.height());
        match (u16::try_from(w), u16::try_from(h)) {
            (Ok(w16), Ok(h16)) => Ok((w16, h16, pixmap.take())),
            _ => Err(RenderError::TooLarge { width: u64::from(w), height: u64::from(h) }.into()),
        }
    };
    let mut out = Vec::new();
    let (w, h, first) = draw(&frames[0])?;
    {
        let mut encoder = gif::Encoder::new(&mut out, w, h, &[]).map_err(gif_err)?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;
        let mut pixels = Some(first);
        for frame in frames {
            let mut rgba = match pixels.take() {
                Some(p) => p,
                None => draw(frame)?.2,
            };
            let mut g = gif::Frame::from_rgba_speed(w, h, &mut rgba, options.quantiser_speed);
            g.delay = delay;
            encoder.write_frame(&g).map_err(gif_err)?;
        }
    }
    Ok(out)
}

/// [`encode_gif`], written to `path`.
pub fn save_gif(layout: &Layout, frames: &[Frame], options: &GifOptions, path: &Path) -> Result<(), AnimateError> {
    let bytes = encode_gif(layout, frames, options)?;
    std::fs::write(path, bytes).map_err(|e| AnimateError::Write { path: path.to_path_buf(), message: e.to_string() })
}
