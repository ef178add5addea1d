//! Pictures of episodes: checks on the pixels themselves.

// The module is compiled straight from its source so that these tests do not depend on how
// `src/lib.rs` is wired up (it is a plain, self-contained module).
use socialdrive::render;

use render::{Frame, RenderError, RenderOptions, Rgb, StripLayout, VehicleSnapshot, palette, render_strip, save_png};
use socialdrive_planner::PlannerDriver;
use socialdrive_sim::geometry::Vec2;
use socialdrive_sim::layout::{Layout, LayoutConfig};
use socialdrive_sim::style::Style;
use socialdrive_sim::vehicle::Role;
use socialdrive_sim::{SimConfig, Simulator};
use std::f64::consts::FRAC_PI_2;
use tiny_skia::Pixmap;

fn layout() -> Layout {
    Layout::new(LayoutConfig::default())
}

fn small_options(columns: usize) -> RenderOptions {
    RenderOptions { pixels_per_metre: 4.0, view_half_size: 40.0, columns }
}

fn rgb_at(pixmap: &Pixmap, x: f32, y: f32) -> Rgb {
    let p = pixmap.pixel(x as u32, y as u32).expect("pixel inside the picture");
    assert_eq!(p.alpha(), 255, "the picture is opaque");
    Rgb::new(p.red(), p.green(), p.blue())
}

fn car(id: u32, role: Role, style: Style, x: f64, y: f64, heading: f64) -> VehicleSnapshot {
    VehicleSnapshot {
        id,
        role,
        style,
        position: Vec2::new(x, y),
        heading,
        length: 5.0,
        width: 2.0,
        speed: 5.0,
        committed: false,
        crashed: false,
    }
}

fn empty_frame(time: f64) -> Frame {
    Frame { time, vehicles: Vec::new() }
}

#[test]
fn road_at_the_centre_and_grass_in_the_corner() {
    let opts = small_options(1);
    let pic = render_strip(&layout(), &[empty_frame(0.0)], &opts).unwrap();
    let strip = StripLayout::new(1, &opts).unwrap();
    let (cx, cy) = strip.world_to_pixel(0, Vec2::new(0.0, 0.0)).unwrap();
    assert_eq!(rgb_at(&pic, cx, cy), palette::ROAD);
    // An approach lane, away from the markings: the inbound lane of the south arm.
    let (lx, ly) = strip.world_to_pixel(0, Vec2::new(1.0, -30.0)).unwrap();
    assert_eq!(rgb_at(&pic, lx, ly), palette::ROAD);
    // The bottom-right corner of the panel (the time label is top-left), and a kerb corner.
    let (x0, y0) = strip.panel_origin(0).unwrap();
    let corner = (x0 + strip.panel_px - 3, y0 + strip.panel_px - 3);
    assert_eq!(rgb_at(&pic, corner.0 as f32, corner.1 as f32), palette::GRASS);
    let (kx, ky) = strip.world_to_pixel(0, Vec2::new(10.0, 10.0)).unwrap();
    assert_eq!(rgb_at(&pic, kx, ky), palette::GRASS);
}

#[test]
fn north_is_at_the_top() {
    let opts = small_options(1);
    let strip = StripLayout::new(1, &opts).unwrap();
    let (_, north_y) = strip.world_to_pixel(0, Vec2::new(0.0, 20.0)).unwrap();
    let (_, south_y) = strip.world_to_pixel(0, Vec2::new(0.0, -20.0)).unwrap();
    let (east_x, _) = strip.world_to_pixel(0, Vec2::new(20.0, 0.0)).unwrap();
    let (west_x, _) = strip.world_to_pixel(0, Vec2::new(-20.0, 0.0)).unwrap();
    assert!(north_y < south_y && west_x < east_x);
    assert!((south_y - north_y - 40.0 * opts.pixels_per_metre).abs() < 1e-3);
}

#[test]
fn vehicles_show_their_colour_at_their_centre() {
    let opts = small_options(1);
    let strip = StripLayout::new(1, &opts).unwrap();
    let vehicles = vec![
        car(0, Role::Av, Style::Moderate, 2.0, -25.0, FRAC_PI_2),
        car(1, Role::Hv, Style::Aggressive, -25.0, -2.0, 0.0),
        car(2, Role::Hv, Style::Moderate, 25.0, 2.0, std::f64::consts::PI),
        car(3, Role::Hv, Style::Conservative, -2.0, 25.0, -FRAC_PI_2),
        car(4, Role::Hv, Style::Aggressive, 3.0, 3.0, 0.7),
    ];
    let expected = [palette::AV, palette::AGGRESSIVE, palette::MODERATE, palette::CONSERVATIVE, palette::AGGRESSIVE];
    let frame = Frame { time: 1.0, vehicles: vehicles.clone() };
    let pic = render_strip(&layout(), &[frame], &opts).unwrap();
    for (v, colour) in vehicles.iter().zip(expected) {
        let (x, y) = strip.world_to_pixel(0, v.position).unwrap();
        assert_eq!(rgb_at(&pic, x, y), colour, "vehicle {} at {:?}", v.id, v.position);
    }
    // Just behind the AV (it heads north) is road again, 4 m behind its rear bumper.
    let (x, y) = strip.world_to_pixel(0, Vec2::new(2.0, -31.5)).unwrap();
    assert_eq!(rgb_at(&pic, x, y), palette::ROAD);
}

#[test]
fn the_front_end_is_marked() {
    let opts = RenderOptions { pixels_per_metre: 8.0, ..small_options(1) };
    let strip = StripLayout::new(1, &opts).unwrap();
    let frame = Frame { time: 0.0, vehicles: vec![car(1, Role::Hv, Style::Conservative, -25.0, -2.0, 0.0)] };
    let pic = render_strip(&layout(), &[frame], &opts).unwrap();
    // Heading east: the windscreen bar lies 1.2 m ahead of the centre, not behind it.
    let (fx, fy) = strip.world_to_pixel(0, Vec2::new(-25.0 + 1.25, -2.0)).unwrap();
    let (bx, by) = strip.world_to_pixel(0, Vec2::new(-25.0 - 1.25, -2.0)).unwrap();
    assert_ne!(rgb_at(&pic, fx, fy), palette::CONSERVATIVE);
    assert_eq!(rgb_at(&pic, bx, by), palette::CONSERVATIVE);
}

#[test]
fn the_av_stands_out_from_every_human_driver() {
    let av = render::vehicle_colour(Role::Av, Style::Moderate);
    for style in Style::ALL {
        let hv = render::vehicle_colour(Role::Hv, style);
        assert_ne!(av, hv, "{style:?}");
        assert_eq!(hv, render::style_colour(style));
    }
    for background in [palette::ROAD, palette::GRASS] {
        assert_ne!(av, background);
    }
}

#[test]
fn panel_grid_follows_columns_and_frames() {
    let opts = small_options(3);
    let frames: Vec<Frame> = (0..7).map(|k| empty_frame(k as f64)).collect();
    let pic = render_strip(&layout(), &frames, &opts).unwrap();
    let strip = StripLayout::new(frames.len(), &opts).unwrap();
    assert_eq!(strip.panel_px, 320);
    assert_eq!((strip.columns, strip.rows), (3, 3));
    assert_eq!(pic.width(), 3 * strip.panel_px + 4 * strip.gap_px);
    assert_eq!(pic.height(), 3 * strip.panel_px + 4 * strip.gap_px + strip.legend_px);
    assert_eq!((pic.width(), pic.height()), (strip.width, strip.height));
    // Every panel that holds a frame shows road at its centre; the two empty cells of the last
    // row are backdrop.
    for index in 0..9 {
        let (cx, cy) = strip.world_to_pixel(index, Vec2::new(0.0, 0.0)).unwrap();
        let expected = if index < 7 { palette::ROAD } else { palette::BACKDROP };
        assert_eq!(rgb_at(&pic, cx, cy), expected, "panel {index}");
    }
    assert!(strip.panel_origin(9).is_none());
    // Fewer frames than columns: the picture is only as wide as the frames need.
    let two = render_strip(&layout(), &frames[..2], &opts).unwrap();
    assert_eq!(two.width(), 2 * strip.panel_px + 3 * strip.gap_px);
}

#[test]
fn the_time_label_is_drawn() {
    let opts = small_options(1);
    let strip = StripLayout::new(1, &opts).unwrap();
    let pic = render_strip(&layout(), &[empty_frame(3.0)], &opts).unwrap();
    let (x0, y0) = strip.panel_origin(0).unwrap();
    let label_text = (0..40u32)
        .flat_map(|dy| (0..80u32).map(move |dx| (dx, dy)))
        .filter(|&(dx, dy)| rgb_at(&pic, (x0 + dx) as f32, (y0 + dy) as f32) == palette::TEXT)
        .count();
    assert!(label_text > 20, "only {label_text} text pixels in the label area");
}

#[test]
fn degenerate_input_gives_errors_not_panics() {
    let l = layout();
    let frames = [empty_frame(0.0)];
    assert!(matches!(render_strip(&l, &[], &RenderOptions::default()), Err(RenderError::NoFrames)));
    let bad = [
        RenderOptions { columns: 0, ..RenderOptions::default() },
        RenderOptions { pixels_per_metre: 0.0, ..RenderOptions::default() },
        RenderOptions { pixels_per_metre: -3.0, ..RenderOptions::default() },
        RenderOptions { pixels_per_metre: f32::NAN, ..RenderOptions::default() },
        RenderOptions { view_half_size: 0.0, ..RenderOptions::default() },
        RenderOptions { view_half_size: f32::INFINITY, ..RenderOptions::default() },
        RenderOptions { pixels_per_metre: 0.001, view_half_size: 1.0, columns: 1 },
    ];
    for opts in bad {
        let err = render_strip(&l, &frames, &opts).unwrap_err();
        assert!(matches!(err, RenderError::InvalidOptions(_)), "{opts:?}: {err}");
    }
    let huge = RenderOptions { pixels_per_metre: 1000.0, view_half_size: 45.0, columns: 1 };
    assert!(matches!(render_strip(&l, &frames, &huge), Err(RenderError::TooLarge { .. })));
    let wide = RenderOptions { columns: 100, ..RenderOptions::default() };
    let many: Vec<Frame> = (0..100).map(|k| empty_frame(k as f64)).collect();
    assert!(matches!(render_strip(&l, &many, &wide), Err(RenderError::TooLarge { .. })));
    let broken =
        Layout { config: LayoutConfig { lane_width: f64::NAN, ..LayoutConfig::default() }, routes: Vec::new() };
    assert!(matches!(render_strip(&broken, &frames, &small_options(1)), Err(RenderError::InvalidLayout(_))));
}

#[test]
fn odd_vehicles_and_times_are_drawn_or_skipped_quietly() {
    let mut weird = vec![
        car(1, Role::Hv, Style::Aggressive, f64::NAN, 0.0, 0.0),
        car(2, Role::Hv, Style::Moderate, 1e300, -1e300, 0.0),
        car(3, Role::Hv, Style::Conservative, 0.0, 0.0, f64::INFINITY),
        car(4, Role::Hv, Style::Aggressive, 5.0, 5.0, 0.0),
        car(5, Role::Av, Style::Moderate, -5.0, -5.0, 1.0),
    ];
    weird[3].length = 0.0;
    weird[4].committed = true;
    weird[4].crashed = true;
    let frames = [Frame { time: f64::NAN, vehicles: weird }, empty_frame(-1.5), empty_frame(1e12)];
    let pic = render_strip(&layout(), &frames, &small_options(3)).unwrap();
    assert!(pic.width() > 0);
    // Panels too small for the label or the legend still render: text is clipped.
    let tiny = RenderOptions { pixels_per_metre: 0.05, view_half_size: 20.0, columns: 2 };
    let pic = render_strip(&layout(), &frames, &tiny).unwrap();
    assert_eq!(StripLayout::new(3, &tiny).unwrap().panel_px, 2);
    assert!(pic.height() > pic.width(), "the legend wraps into rows");
    // A layout without approaches still renders (just the square).
    let stub = Layout::new(LayoutConfig { approach_length: 0.0, exit_length: 0.0, ..LayoutConfig::default() });
    render_strip(&stub, &frames, &small_options(2)).unwrap();
}

#[test]
fn save_png_round_trips_and_names_the_path_on_failure() {
    let dir = tempfile::tempdir().unwrap();
    let opts = small_options(2);
    let pic = render_strip(&layout(), &[empty_frame(0.0), empty_frame(1.0)], &opts).unwrap();
    let path = dir.path().join("strip.png");
    save_png(&pic, &path).unwrap();
    let back = Pixmap::load_png(&path).unwrap();
    assert_eq!((back.width(), back.height()), (pic.width(), pic.height()));
    assert_eq!(back.data(), pic.data());

    let missing = dir.path().join("no").join("such").join("dir").join("strip.png");
    let err = save_png(&pic, &missing).unwrap_err();
    assert!(matches!(err, RenderError::Write { .. }));
    let message = err.to_string();
    assert!(message.contains(&missing.display().to_string()), "{message}");
    assert!(std::error::Error::source(&err).is_some());
}

/// Runs an episode with the rule-based AV and captures a frame at each of `times` [s].
fn episode_frames(times: &[f64]) -> (Simulator, Vec<Frame>) {
    let mut sim = Simulator::new(SimConfig::default()).unwrap();
    let mut driver = PlannerDriver::new(&sim);
    let mut frames = vec![Frame::capture(&sim)];
    for &t in times {
        while sim.time() < t - 1e-9 && !sim.is_done() {
            sim.step(&mut driver);
        }
        frames.push(Frame::capture(&sim));
    }
    (sim, frames)
}

#[test]
fn renders_an_actual_episode() {
    let (sim, frames) = episode_frames(&[2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0]);
    assert_eq!(frames.len(), 8);
    let first = &frames[0];
    assert_eq!(first.time, 0.0);
    let av = first.vehicles.iter().find(|v| v.role == Role::Av).expect("the episode has an AV");
    assert!(first.vehicles.len() > 1, "the episode has traffic");
    assert!(frames.windows(2).all(|w| w[0].time <= w[1].time));

    let opts = RenderOptions::default();
    let pic = render_strip(sim.layout(), &frames, &opts).unwrap();
    let strip = StripLayout::new(frames.len(), &opts).unwrap();
    assert_eq!((pic.width(), pic.height()), (strip.width, strip.height));
    let half = f64::from(opts.view_half_size) - 3.0;
    assert!(av.position.x.abs() < half && av.position.y.abs() < half, "AV out of view at {:?}", av.position);
    let (x, y) = strip.world_to_pixel(0, av.position).unwrap();
    assert_eq!(rgb_at(&pic, x, y), palette::AV, "the AV at {:?}", av.position);
    // Every HV in view that no other vehicle overlaps shows its style's colour.
    for v in first.vehicles.iter().filter(|v| v.role == Role::Hv) {
        let alone = first.vehicles.iter().all(|o| o.id == v.id || (o.position - v.position).norm() > 6.0);
        let in_view = v.position.x.abs() < 40.0 && v.position.y.abs() < 40.0;
        if alone && in_view {
            let (x, y) = strip.world_to_pixel(0, v.position).unwrap();
            assert_eq!(rgb_at(&pic, x, y), render::style_colour(v.style), "HV {}", v.id);
        }
    }

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episode.png");
    save_png(&pic, &path).unwrap();
    let back = Pixmap::load_png(&path).unwrap();
    assert_eq!((back.width(), back.height()), (pic.width(), pic.height()));
    if let Ok(sample) = std::env::var("SOCIALDRIVE_RENDER_SAMPLE") {
        save_png(&pic, sample).unwrap();
    }
}

// ---- Animations (`socialdrive render --gif`) ----

use socialdrive::animate::{self, AnimateError, GifOptions};

/// Decodes a GIF: (width, height, per frame (delay [cs], RGBA pixels)).
fn decode_gif(bytes: &[u8]) -> (u16, u16, Vec<(u16, Vec<u8>)>) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options.read_info(bytes).expect("a GIF");
    let (w, h) = (decoder.width(), decoder.height());
    let mut frames = Vec::new();
    while let Some(f) = decoder.read_next_frame().unwrap() {
        assert_eq!((f.width, f.height, f.left, f.top), (w, h, 0, 0), "full frames");
        frames.push((f.delay, f.buffer.to_vec()));
    }
    (w, h, frames)
}

fn close_to(pixels: &[u8], width: u16, (x, y): (f32, f32), want: Rgb) -> bool {
    let i = 4 * (y as usize * width as usize + x as usize);
    let got = &pixels[i..i + 3];
    got.iter().zip([want.r, want.g, want.b]).all(|(&g, w)| (i16::from(g) - i16::from(w)).abs() <= 16)
}

#[test]
fn a_gif_has_one_frame_per_period_in_real_time_and_shows_the_av() {
    let config = SimConfig::default();
    let times = animate::frame_times(4.0, 0.2).unwrap();
    assert_eq!(times.len(), 21);
    let frames = socialdrive::run::capture_episode(config.clone(), 0, &times).unwrap();
    let options = GifOptions::default();
    let bytes = animate::encode_gif(&Layout::new(config.layout), &frames, &options).unwrap();
    let (w, h, decoded) = decode_gif(&bytes);
    let strip = StripLayout::new(1, &options.render).unwrap();
    assert_eq!((u32::from(w), u32::from(h)), (strip.width, strip.height));
    assert_eq!(decoded.len(), frames.len());
    assert!(decoded.iter().all(|(delay, _)| *delay == 20), "0.2 s a frame");
    // The AV is where each frame says, in its colour (after colour quantisation).
    for (frame, (_, pixels)) in frames.iter().zip(&decoded).step_by(5) {
        let av = frame.vehicles.iter().find(|v| v.role == Role::Av).unwrap();
        let (x, y) = strip.world_to_pixel(0, av.position).unwrap();
        assert!(close_to(pixels, w, (x, y), palette::AV), "AV at t = {}", frame.time);
    }
    // The frames differ: the traffic moves.
    assert_ne!(decoded[0].1, decoded[20].1);
}

#[test]
fn a_bag_animates_the_episode_it_recorded() {
    use socialdrive_planner::lockstep::AvPlanner;
    use socialdrive_planner::rule_based::DEFAULT_CRUISE_BAND;
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    let config = SimConfig { seed: 2, ..SimConfig::default() };
    let mut planner = AvPlanner::rule(&config, DEFAULT_CRUISE_BAND);
    let (reports, _) =
        socialdrive::rollout::rollout(config.clone(), 1, &mut planner, None, &bag, Default::default()).unwrap();
    let from_bag = animate::frames_from_bag(&bag, 0.4).unwrap();
    // A frame every 0.4 s of the episode's states (the last states precede its end).
    let duration = f64::from(reports[0].steps) * 0.2;
    assert_eq!(from_bag.len(), (duration / 0.4 - 1e-9).ceil() as usize);
    let times: Vec<f64> = from_bag.iter().map(|f| f.time).collect();
    let simulated = socialdrive::run::capture_episode(config, 2, &times).unwrap();
    for (b, s) in from_bag.iter().zip(&simulated) {
        assert!((b.time - s.time).abs() < 1e-6, "{} vs {}", b.time, s.time);
        assert_eq!(b.vehicles.len(), s.vehicles.len(), "t = {}", b.time);
        for (vb, vs) in b.vehicles.iter().zip(&s.vehicles) {
            assert_eq!((vb.id, vb.role, vb.style), (vs.id, vs.role, vs.style), "t = {}", b.time);
            assert_eq!((vb.position, vb.heading), (vs.position, vs.heading));
        }
    }
    let out = dir.path().join("episode.gif");
    animate::save_gif(&Layout::new(LayoutConfig::default()), &from_bag, &GifOptions::default(), &out).unwrap();
    assert_eq!(decode_gif(&std::fs::read(&out).unwrap()).2.len(), from_bag.len());
}

#[test]
fn animation_input_errors_say_what_is_wrong() {
    for period in [0.0, -0.2, 0.015, f64::NAN, 1e9] {
        let err = animate::frame_times(10.0, period).unwrap_err();
        assert!(matches!(err, AnimateError::InvalidOptions(_)), "{period}: {err}");
        assert!(err.to_string().contains("frame period"), "{err}");
    }
    let err = animate::frame_times(1000.0, 0.02).unwrap_err();
    assert!(err.to_string().contains("raise the frame period"), "{err}");
    let missing = std::path::Path::new("/nonexistent/bag");
    let err = animate::frames_from_bag(missing, 0.2).unwrap_err();
    assert!(matches!(err, AnimateError::Bag { .. }) && err.to_string().contains("/nonexistent/bag"), "{err}");
    let layout = layout();
    assert!(matches!(
        animate::encode_gif(&layout, &[], &GifOptions::default()),
        Err(AnimateError::Render(RenderError::NoFrames))
    ));
    let slow = GifOptions { quantiser_speed: 0, ..GifOptions::default() };
    assert!(matches!(animate::encode_gif(&layout, &[empty_frame(0.0)], &slow), Err(AnimateError::InvalidOptions(_))));
    let dir = tempfile::tempdir().unwrap();
    let nowhere = dir.path().join("no/such/dir/x.gif");
    let err = animate::save_gif(&layout, &[empty_frame(0.0)], &GifOptions::default(), &nowhere).unwrap_err();
    assert!(err.to_string().contains("no/such/dir/x.gif"), "{err}");
}

#[test]
fn the_scene_markers_use_the_pictures_colours() {
    use socialdrive_sim::markers;
    let rgb = |c: socialdrive_msgs::std_msgs::ColorRGBA| {
        Rgb::new((c.r * 255.0).round() as u8, (c.g * 255.0).round() as u8, (c.b * 255.0).round() as u8)
    };
    assert_eq!(rgb(markers::colours::AV), render::vehicle_colour(Role::Av, Style::Moderate));
    for style in Style::ALL {
        assert_eq!(rgb(markers::style_colour(style)), render::style_colour(style), "{style:?}");
    }
}
