//! How every pair of routes interacts, computed once from the geometry.
//!
//! A *conflict zone* of two routes is the stretch of each route where a vehicle centred on it
//! could touch a vehicle centred anywhere on the other (boxes inflated by a margin for tracking
//! error). Because vehicles follow their routes, constant-speed prediction of a pair reduces to
//! two time windows: when each centre enters and leaves its side of the zone.

use crate::geometry::OrientedBox;
use crate::layout::{Layout, ROUTE_COUNT, Route, RouteId};

/// The stretch of two routes, `a` and `b`, that conflict [m of arc length on each].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Zone {
    pub a_in: f64,
    pub a_out: f64,
    pub b_in: f64,
    pub b_out: f64,
    /// Both routes end on the same exit lane: after the zone they follow each other.
    pub merge: bool,
}

impl Zone {
    fn swapped(self) -> Zone {
        Zone { a_in: self.b_in, a_out: self.b_out, b_in: self.a_in, b_out: self.a_out, merge: self.merge }
    }
}

/// How two routes relate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Relation {
    /// The same route: the one ahead is the leader everywhere.
    Same,
    /// Same approach, different exits: the one ahead leads until it has left the other's path
    /// (`a_until`, `b_until`: arc length on each route where the paths separate).
    Diverge { a_until: f64, b_until: f64 },
    /// Different approaches whose paths cross or merge.
    Conflict(Zone),
    /// Paths never come close.
    Free,
}

/// Sizes used to find conflict zones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZoneGeometry {
    /// Vehicle length [m].
    pub length: f64,
    /// Vehicle width [m].
    pub width: f64,
    /// Clearance added on every side of each box [m].
    pub margin: f64,
    /// Sampling step along the routes [m].
    pub step: f64,
}

impl ZoneGeometry {
    /// Clearance around each vehicle [m]: covers the route tracker's worst measured error
    /// (0.19 m) with room to spare.
    pub const DEFAULT_MARGIN: f64 = 0.5;

    /// Zones for vehicles of the given body, with the default margin and a 0.25 m step.
    pub fn for_body(length: f64, width: f64) -> Self {
        Self { length, width, margin: Self::DEFAULT_MARGIN, step: 0.25 }
    }
}

/// The relation of every ordered pair of routes, plus each route's stop line.
#[derive(Debug, Clone, PartialEq)]
pub struct ConflictTable {
    relations: Vec<Relation>,
    /// First arc length on each route at which it can conflict with another route [m].
    stop_lines: Vec<f64>,
    /// Last arc length on each route inside any conflict zone [m].
    clear_lines: Vec<f64>,
}

impl ConflictTable {
    pub fn new(layout: &Layout, geo: ZoneGeometry) -> ConflictTable {
        let mut relations = vec![Relation::Free; ROUTE_COUNT * ROUTE_COUNT];
        for a in 0..ROUTE_COUNT {
            relations[a * ROUTE_COUNT + a] = Relation::Same;
            for b in (a + 1)..ROUTE_COUNT {
                let (ra, rb) = (layout.route(a), layout.route(b));
                let (ab, ba) = if ra.from == rb.from {
                    let (a_until, b_until) = divergence(ra, rb, geo);
                    (Relation::Diverge { a_until, b_until }, Relation::Diverge { a_until: b_until, b_until: a_until })
                } else {
                    match conflict_zone(ra, rb, geo) {
                        Some(z) => (Relation::Conflict(z), Relation::Conflict(z.swapped())),
                        None => (Relation::Free, Relation::Free),
                    }
                };
                relations[a * ROUTE_COUNT + b] = ab;
                relations[b * ROUTE_COUNT + a] = ba;
            }
        }
        let mut stop_lines = Vec::with_capacity(ROUTE_COUNT);
        let mut clear_lines = Vec::with_capacity(ROUTE_COUNT);
        for a in 0..ROUTE_COUNT {
            let zones = (0..ROUTE_COUNT).filter_map(|b| match relations[a * ROUTE_COUNT + b] {
                Relation::Conflict(z) => Some(z),
                _ => None,
            });
            let (first, last) =
                zones.fold((f64::INFINITY, f64::NEG_INFINITY), |(f, l), z| (f.min(z.a_in), l.max(z.a_out)));
            let route = layout.route(a);
            stop_lines.push(if first.is_finite() { first } else { route.connector_start });
            clear_lines.push(if last.is_finite() { last } else { route.exit_start });
        }
        ConflictTable { relations, stop_lines, clear_lines }
    }

    /// How route `a` relates to route `b` (fields named from `a`'s side).
    #[inline]
    pub fn relation(&self, a: RouteId, b: RouteId) -> Relation {
        self.relations[a * ROUTE_COUNT + b]
    }

    /// Where a vehicle on `route` must stop to stay out of every conflict zone [m].
    pub fn stop_line(&self, route: RouteId) -> f64 {
        self.stop_lines[route]
    }

    /// Past this arc length a vehicle on `route` is clear of every conflict zone [m].
    pub fn clear_line(&self, route: RouteId) -> f64 {
        self.clear_lines[route]
    }
}

fn boxes_along(route: &Route, from: f64, to: f64, geo: ZoneGeometry) -> Vec<(f64, OrientedBox)> {
    let n = ((to - from) / geo.step).ceil() as usize;
    (0..=n)
        .map(|k| {
            let s = (from + k as f64 * geo.step).min(to);
            let pose = route.pose(s);
            (
                s,
                OrientedBox::new(
                    pose.position,
                    pose.heading,
                    geo.length + 2.0 * geo.margin,
                    geo.width + 2.0 * geo.margin,
                ),
            )
        })
        .collect()
}

/// The zone where two routes from different arms can touch, if any. Approach lanes never
/// touch each other, so only the connectors and one vehicle length either side are sampled;
/// for a merge the zone ends one vehicle length into the shared exit, after which the
/// vehicles simply follow one another.
fn conflict_zone(a: &Route, b: &Route, geo: ZoneGeometry) -> Option<Zone> {
    let merge = a.to == b.to;
    let reach = geo.length;
    let a_end = if merge { a.exit_start } else { a.exit_start + reach };
    let b_end = if merge { b.exit_start } else { b.exit_start + reach };
    let sa = boxes_along(a, a.connector_start - reach, a_end, geo);
    let sb = boxes_along(b, b.connector_start - reach, b_end, geo);
    let mut zone: Option<Zone> = None;
    for (s_a, box_a) in &sa {
        for (s_b, box_b) in &sb {
            if box_a.overlaps(box_b) {
                let z = zone.get_or_insert(Zone { a_in: *s_a, a_out: *s_a, b_in: *s_b, b_out: *s_b, merge });
                z.a_in = z.a_in.min(*s_a);
                z.a_out = z.a_out.max(*s_a);
                z.b_in = z.b_in.min(*s_b);
                z.b_out = z.b_out.max(*s_b);
            }
        }
    }
    if merge && let Some(z) = zone.as_mut() {
        z.a_out = a.exit_start + reach;
        z.b_out = b.exit_start + reach;
    }
    zone
}

/// Where two routes from the same approach stop touching: the first sample along each
/// connector whose box overlaps no box of the other route's connector.
fn divergence(a: &Route, b: &Route, geo: ZoneGeometry) -> (f64, f64) {
    let until = |p: &Route, q: &Route| {
        let sp = boxes_along(p, p.connector_start, p.exit_start + geo.length, geo);
        let sq = boxes_along(q, q.connector_start, q.exit_start + geo.length, geo);
        sp.iter().find(|(_, bp)| !sq.iter().any(|(_, bq)| bp.overlaps(bq))).map_or(p.exit_start, |(s, _)| *s)
    };
    (until(a, b), until(b, a))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::{Arm, LayoutConfig, Turn, route_id};

    fn table() -> (Layout, ConflictTable) {
        let layout = Layout::new(LayoutConfig::default());
        let geo = ZoneGeometry { length: 5.0, width: 2.0, margin: 0.5, step: 0.25 };
        let t = ConflictTable::new(&layout, geo);
        (layout, t)
    }

    #[test]
    fn opposite_right_turns_never_conflict() {
        let (_, t) = table();
        let a = route_id(Arm::South, Turn::Right);
        let b = route_id(Arm::North, Turn::Right);
        assert_eq!(t.relation(a, b), Relation::Free);
    }

    #[test]
    fn crossing_straights_conflict_near_the_centre() {
        let (layout, t) = table();
        let a = route_id(Arm::South, Turn::Straight);
        let b = route_id(Arm::East, Turn::Straight);
        let Relation::Conflict(z) = t.relation(a, b) else { panic!("no conflict") };
        assert!(!z.merge);
        let ra = layout.route(a);
        // Southbound-from-south crosses the westbound lane at y = +2, i.e. 13 m into its
        // 22 m connector; the zone spans it by about a vehicle length and a width.
        let centre = ra.connector_start + 13.0;
        assert!(z.a_in < centre && centre < z.a_out, "{z:?}");
        assert!(z.a_out - z.a_in > 5.0 && z.a_out - z.a_in < 12.0, "{z:?}");
        // The mirror entry agrees.
        let Relation::Conflict(m) = t.relation(b, a) else { panic!() };
        assert_eq!((m.a_in, m.b_in), (z.b_in, z.a_in));
    }

    #[test]
    fn merges_are_marked_and_diverges_separate() {
        let (layout, t) = table();
        let left_from_south = route_id(Arm::South, Turn::Left);
        let straight_from_east = route_id(Arm::East, Turn::Straight);
        let Relation::Conflict(z) = t.relation(left_from_south, straight_from_east) else { panic!() };
        assert!(z.merge);
        let r = layout.route(left_from_south);
        assert!((z.a_out - (r.exit_start + 5.0)).abs() < 1e-9);
        let Relation::Diverge { a_until, .. } = t.relation(left_from_south, route_id(Arm::South, Turn::Right)) else {
            panic!()
        };
        assert!(a_until > r.connector_start && a_until < r.exit_start);
    }

    #[test]
    fn stop_lines_lie_before_the_connector_end() {
        let (layout, t) = table();
        for r in &layout.routes {
            let stop = t.stop_line(r.id);
            assert!(stop > r.connector_start - 6.0 && stop < r.exit_start, "route {} stop {stop}", r.id);
            assert!(t.clear_line(r.id) > stop);
        }
    }
}
