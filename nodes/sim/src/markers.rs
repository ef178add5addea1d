//! The scene as `visualization_msgs/MarkerArray`s, for RViz and Foxglove's 3D panel: what the
//! simulator node publishes and what in-process recordings write, built by one set of
//! functions so the two never differ (like [`crate::convert`]).
//!
//! - [`vehicle_markers`] (`/simulator/markers`, every sub-step, stamped like the states): a
//!   `DELETEALL` first (vehicles come and go), then one box per vehicle — the AV in namespace
//!   [`NS_AV`], white; each HV in [`NS_HV`], coloured by its driving style, which is **ground
//!   truth** that no planner sees (the namespace and the label say so) — and one label per
//!   vehicle in [`NS_LABELS`]. So a message holds `1 + 2 × vehicles` markers.
//! - [`map_markers`] (`/simulator/map_markers`, once, transient-local): the lane edges (road
//!   edges, kerb arcs of the corners, the centre line of each arm) and every conflict zone of
//!   two routes (the stretch of each route's centre line inside the zone, as wide as a car).
//!
//! Every position is in the intersection frame [`crate::convert::FRAME_ID`] (x east, y north,
//! z up) [m]; colours are RGBA in [0, 1] and match the PNG pictures' palette.

use crate::conflicts::{ConflictTable, Relation};
use crate::convert::FRAME_ID;
use crate::geometry::Vec2;
use crate::layout::{Arm, Layout, ROUTE_COUNT};
use crate::sim::Simulator;
use crate::style::Style;
use crate::vehicle::Role;
use socialdrive_msgs::builtin_interfaces::Time;
use socialdrive_msgs::geometry_msgs::{Point, Pose, Quaternion, Vector3};
use socialdrive_msgs::std_msgs::{ColorRGBA, Header};
use socialdrive_msgs::visualization_msgs::{Marker, MarkerArray};

/// Namespace of the AV's box.
pub const NS_AV: &str = "av";
/// Namespace of the HVs' boxes: coloured by driving style, which is ground truth.
pub const NS_HV: &str = "hv_style_ground_truth";
/// Namespace of the vehicles' text labels.
pub const NS_LABELS: &str = "labels";
/// Namespace of the lane edges.
pub const NS_LANE_EDGES: &str = "lane_edges";
/// Namespace of the conflict zones (one marker per pair of routes that conflict).
pub const NS_CONFLICT_ZONES: &str = "conflict_zones";

/// How the scene is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkerConfig {
    /// Height of a vehicle box [m].
    pub vehicle_height: f64,
    /// Height of a label's letters [m].
    pub label_size: f64,
    /// Width of the lane-edge lines [m].
    pub edge_width: f64,
    /// Width of a conflict zone's strips [m]; a car's width.
    pub zone_width: f64,
    /// Spacing of the points along arcs and conflict-zone strips [m].
    pub sample_step: f64,
}

impl Default for MarkerConfig {
    fn default() -> Self {
        Self { vehicle_height: 1.5, label_size: 1.2, edge_width: 0.15, zone_width: 2.0, sample_step: 0.5 }
    }
}

/// An RGBA colour in [0, 1].
pub const fn rgba(r: u8, g: u8, b: u8, a: f32) -> ColorRGBA {
    ColorRGBA { r: r as f32 / 255.0, g: g as f32 / 255.0, b: b as f32 / 255.0, a }
}

/// The marker colours (the same RGB as the PNG pictures' palette in `socialdrive::render`).
pub mod colours {
    use super::rgba;
    use socialdrive_msgs::std_msgs::ColorRGBA;

    pub const AV: ColorRGBA = rgba(250, 250, 250, 1.0);
    pub const AGGRESSIVE: ColorRGBA = rgba(214, 48, 49, 1.0);
    pub const MODERATE: ColorRGBA = rgba(240, 163, 20, 1.0);
    pub const CONSERVATIVE: ColorRGBA = rgba(46, 110, 214, 1.0);
    pub const LABEL: ColorRGBA = rgba(245, 245, 245, 1.0);
    pub const LANE_EDGE: ColorRGBA = rgba(236, 236, 226, 1.0);
    pub const CONFLICT_ZONE: ColorRGBA = rgba(214, 48, 49, 0.25);
    pub const ATTENTION: ColorRGBA = rgba(64, 224, 208, 0.9);
}

/// An HV's box colour by driving style.
pub fn style_colour(style: Style) -> ColorRGBA {
    match style {
        Style::Aggressive => colours::AGGRESSIVE,
        Style::Moderate => colours::MODERATE,
        Style::Conservative => colours::CONSERVATIVE,
    }
}

/// The style's name as labels write it.
pub fn style_name(style: Style) -> &'static str {
    match style {
        Style::Aggressive => "aggressive",
        Style::Moderate => "moderate",
        Style::Conservative => "conservative",
    }
}

/// A point [m].
pub fn point(x: f64, y: f64, z: f64) -> Point {
    Point { x, y, z }
}

/// The rotation by `heading` about z [rad, counter-clockwise from east].
pub fn yaw(heading: f64) -> Quaternion {
    let h = if heading.is_finite() { heading } else { 0.0 };
    Quaternion { x: 0.0, y: 0.0, z: (0.5 * h).sin(), w: (0.5 * h).cos() }
}

/// A marker to add in the intersection frame: namespace, id, type, stamp; identity pose, unit
/// scale, lifetime 0 (until replaced or deleted).
pub fn marker(stamp: &Time, ns: &str, id: i32, kind: i32) -> Marker {
    Marker {
        header: Header { stamp: stamp.clone(), frame_id: FRAME_ID.to_string() },
        ns: ns.to_string(),
        id,
        r#type: kind,
        action: Marker::ADD,
        scale: Vector3 { x: 1.0, y: 1.0, z: 1.0 },
        ..Marker::default()
    }
}

/// The `DELETEALL` that opens a per-frame array: everything this topic drew before goes.
pub fn delete_all(stamp: &Time) -> Marker {
    Marker { action: Marker::DELETEALL, ..marker(stamp, "", 0, Marker::CUBE) }
}

/// A marker id from a vehicle id (ids beyond `i32::MAX` wrap; they never occur in practice).
fn id_of(vehicle: u32) -> i32 {
    vehicle as i32
}

/// The vehicles of `sim` at `stamp`; see the module docs.
pub fn vehicle_markers(sim: &Simulator, stamp: &Time, cfg: &MarkerConfig) -> MarkerArray {
    let vehicles = sim.vehicles();
    let mut markers = Vec::with_capacity(1 + 2 * vehicles.len());
    markers.push(delete_all(stamp));
    let mut labels = Vec::with_capacity(vehicles.len());
    for v in vehicles {
        let (x, y) = (v.state.position.x, v.state.position.y);
        let (ns, colour, text) = match v.role {
            Role::Av => (NS_AV, colours::AV, "AV".to_string()),
            Role::Hv => (NS_HV, style_colour(v.style), format!("HV {} {} (ground truth)", v.id, style_name(v.style))),
        };
        let mut body = marker(stamp, ns, id_of(v.id), Marker::CUBE);
        body.pose = Pose { position: point(x, y, 0.5 * cfg.vehicle_height), orientation: yaw(v.state.heading) };
        body.scale = Vector3 { x: v.length, y: v.width, z: cfg.vehicle_height };
        body.color = colour;
        markers.push(body);
        let mut label = marker(stamp, NS_LABELS, id_of(v.id), Marker::TEXT_VIEW_FACING);
        label.pose.position = point(x, y, cfg.vehicle_height + cfg.label_size);
        label.scale.z = cfg.label_size;
        label.color = colours::LABEL;
        label.text = text;
        labels.push(label);
    }
    markers.extend(labels);
    MarkerArray { markers }
}

/// Points along the arc of `radius` around `centre` from direction `from` to direction `to`
/// (unit vectors a quarter turn apart), about every `step` metres, as consecutive segments.
fn arc_segments(centre: Vec2, radius: f64, from: Vec2, to: Vec2, step: f64, out: &mut Vec<Point>) {
    let n = ((std::f64::consts::FRAC_PI_2 * radius / step).ceil() as usize).clamp(1, 1000);
    let at = |k: usize| {
        let t = std::f64::consts::FRAC_PI_2 * k as f64 / n as f64;
        let d = from * t.cos() + to * t.sin();
        centre + d * radius
    };
    for k in 0..n {
        let (a, b) = (at(k), at(k + 1));
        out.push(point(a.x, a.y, 0.0));
        out.push(point(b.x, b.y, 0.0));
    }
}

/// The lane edges and conflict zones of `layout` (zones from `conflicts`); see the module docs.
pub fn map_markers(layout: &Layout, conflicts: &ConflictTable, stamp: &Time, cfg: &MarkerConfig) -> MarkerArray {
    let c = &layout.config;
    let step = if cfg.sample_step.is_finite() && cfg.sample_step > 0.0 { cfg.sample_step } else { 0.5 };
    let (d0, d1) = (c.entry_distance(), c.entry_distance() + c.approach_length.max(c.exit_length));
    let mut edges = marker(stamp, NS_LANE_EDGES, 0, Marker::LINE_LIST);
    edges.scale.x = cfg.edge_width;
    edges.color = colours::LANE_EDGE;
    for arm in Arm::ALL {
        let out = arm.outward();
        let side = Vec2::new(-out.y, out.x);
        // The two road edges and the centre line between the arm's two lanes.
        for lateral in [-c.lane_width, 0.0, c.lane_width] {
            let (a, b) = (out * d0 + side * lateral, out * d1 + side * lateral);
            edges.points.push(point(a.x, a.y, 0.0));
            edges.points.push(point(b.x, b.y, 0.0));
        }
        // The kerb of the corner between this arm and the next one counter-clockwise: around
        // the right turn's centre, one lane width inside its centre line.
        let next = Arm::from_index(arm.index() + 1).outward();
        let centre = (out + next) * d0;
        let radius = c.right_turn_radius - 0.5 * c.lane_width;
        if radius > 0.0 {
            arc_segments(centre, radius, -next, -out, step, &mut edges.points);
        }
    }
    let mut markers = vec![edges];
    let mut id = 0;
    for a in 0..ROUTE_COUNT {
        for b in (a + 1)..ROUTE_COUNT {
            let Relation::Conflict(z) = conflicts.relation(a, b) else { continue };
            let mut zone = marker(stamp, NS_CONFLICT_ZONES, id, Marker::LINE_LIST);
            id += 1;
            zone.scale.x = cfg.zone_width;
            zone.color = colours::CONFLICT_ZONE;
            for (route, from, to) in [(a, z.a_in, z.a_out), (b, z.b_in, z.b_out)] {
                let route = layout.route(route);
                let n = (((to - from) / step).ceil() as usize).clamp(1, 1000);
                for k in 0..n {
                    let p = route.pose(from + (to - from) * k as f64 / n as f64).position;
                    let q = route.pose(from + (to - from) * (k + 1) as f64 / n as f64).position;
                    zone.points.push(point(p.x, p.y, 0.01));
                    zone.points.push(point(q.x, q.y, 0.01));
                }
            }
            markers.push(zone);
        }
    }
    MarkerArray { markers }
}

/// The map markers of `sim`'s layout and conflict table.
pub fn sim_map_markers(sim: &Simulator, stamp: &Time, cfg: &MarkerConfig) -> MarkerArray {
    map_markers(sim.layout(), sim.conflicts(), stamp, cfg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convert::time_from_secs;
    use crate::{NoAv, SimConfig};

    fn sim_after(steps: usize) -> Simulator {
        let mut sim = Simulator::new(SimConfig::default()).unwrap();
        sim.reset(4);
        for _ in 0..steps {
            sim.step(&mut NoAv);
        }
        sim
    }

    #[test]
    fn one_box_and_one_label_per_vehicle_after_a_delete_all() {
        let sim = sim_after(10);
        let stamp = time_from_secs(2.0);
        let m = vehicle_markers(&sim, &stamp, &MarkerConfig::default()).markers;
        let n = sim.vehicles().len();
        assert!(n > 2, "the episode has traffic");
        assert_eq!(m.len(), 1 + 2 * n);
        assert_eq!(m[0].action, Marker::DELETEALL);
        assert!(m.iter().all(|k| k.header.frame_id == FRAME_ID && k.header.stamp == stamp));
        let boxes: Vec<&Marker> = m.iter().filter(|k| k.r#type == Marker::CUBE && k.action == Marker::ADD).collect();
        assert_eq!(boxes.len(), n);
        for (v, b) in sim.vehicles().iter().zip(&boxes) {
            assert_eq!(b.id, v.id as i32);
            assert_eq!((b.pose.position.x, b.pose.position.y), (v.state.position.x, v.state.position.y));
            assert_eq!((b.scale.x, b.scale.y), (v.length, v.width));
            // The box's x axis points along the heading.
            let q = &b.pose.orientation;
            let rotated = (1.0 - 2.0 * q.z * q.z, 2.0 * q.z * q.w);
            assert!((rotated.0 - v.state.heading.cos()).abs() < 1e-12);
            assert!((rotated.1 - v.state.heading.sin()).abs() < 1e-12);
            match v.role {
                Role::Av => assert_eq!((b.ns.as_str(), b.color.clone()), (NS_AV, colours::AV)),
                Role::Hv => assert_eq!((b.ns.as_str(), b.color.clone()), (NS_HV, style_colour(v.style))),
            }
        }
        let labels: Vec<&Marker> = m.iter().filter(|k| k.ns == NS_LABELS).collect();
        assert_eq!(labels.len(), n);
        let hv = sim.vehicles().iter().find(|v| v.role == Role::Hv).unwrap();
        let label = labels.iter().find(|l| l.id == hv.id as i32).unwrap();
        assert!(label.text.contains(style_name(hv.style)) && label.text.contains("ground truth"), "{}", label.text);
    }

    #[test]
    fn the_av_stands_out_and_styles_differ() {
        for s in Style::ALL {
            assert_ne!(style_colour(s), colours::AV, "{s:?}");
            for t in Style::ALL.iter().filter(|&&t| t != s) {
                assert_ne!(style_colour(s), style_colour(*t));
            }
        }
    }

    #[test]
    fn lane_edges_run_along_the_arms_and_every_conflict_has_a_zone() {
        let sim = sim_after(0);
        let m = sim_map_markers(&sim, &time_from_secs(0.0), &MarkerConfig::default()).markers;
        let conflicts = (0..ROUTE_COUNT)
            .flat_map(|a| ((a + 1)..ROUTE_COUNT).map(move |b| (a, b)))
            .filter(|&(a, b)| matches!(sim.conflicts().relation(a, b), Relation::Conflict(_)))
            .count();
        assert!(conflicts > 10);
        assert_eq!(m.len(), 1 + conflicts);
        let edges = &m[0];
        assert_eq!((edges.ns.as_str(), edges.r#type), (NS_LANE_EDGES, Marker::LINE_LIST));
        assert_eq!(edges.points.len() % 2, 0);
        // The east edge of the south arm: x = +lane width, from the entry 11 m out to 111 m.
        let c = &sim.layout().config;
        let d0 = c.entry_distance();
        let found = edges.points.chunks(2).any(|s| {
            (s[0].x - c.lane_width).abs() < 1e-9
                && (s[1].x - c.lane_width).abs() < 1e-9
                && (s[0].y + d0).abs() < 1e-9
                && (s[1].y + d0 + c.approach_length).abs() < 1e-9
        });
        assert!(found, "the south arm's east road edge");
        // The kerb arcs join the road edges: every point lies on an edge line or a kerb arc,
        // and no point is on the road inside the square (closer than 4 m to the centre).
        assert!(edges.points.iter().all(|p| p.x.hypot(p.y) > c.lane_width - 1e-9 || p.x.abs() < 1e-9));
        let zones = &m[1..];
        assert!(zones.iter().all(|z| z.ns == NS_CONFLICT_ZONES && !z.points.is_empty()));
        let ids: std::collections::BTreeSet<i32> = zones.iter().map(|z| z.id).collect();
        assert_eq!(ids.len(), zones.len(), "unique ids");
        // Zones start at most a car length (5 m) and the margin before the entry (±11 m): a
        // car whose centre is there already reaches into the square.
        let far = zones.iter().flat_map(|z| &z.points).map(|p| p.x.abs().max(p.y.abs())).fold(0.0, f64::max);
        assert!(far > d0 - 1.0 && far < d0 + 5.0 + 0.5 + 1e-9, "{far}");
    }
}
