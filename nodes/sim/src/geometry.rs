//! Planar geometry: vectors, angles, and the oriented boxes vehicles occupy.

/// A point or vector in the intersection frame [m] (x east, y north, origin at the centre).
pub type Vec2 = nalgebra::Vector2<f64>;

/// Wraps an angle to (−π, π] [rad].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut w = a % two_pi;
    if w <= -std::f64::consts::PI {
        w += two_pi;
    } else if w > std::f64::consts::PI {
        w -= two_pi;
    }
    w
}

/// Unit vector of a heading [rad].
pub fn unit(heading: f64) -> Vec2 {
    let (s, c) = heading.sin_cos();
    Vec2::new(c, s)
}

/// Rotates a vector by −90° (its right-hand side).
pub fn right_of(v: Vec2) -> Vec2 {
    Vec2::new(v.y, -v.x)
}

/// 2-D cross product (z component).
pub fn cross(a: Vec2, b: Vec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// A rectangle centred at `centre`, its long axis along `axis` (unit), of half sizes
/// `half_length` along the axis and `half_width` across it [m].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientedBox {
    pub centre: Vec2,
    pub axis: Vec2,
    pub half_length: f64,
    pub half_width: f64,
    /// Radius of the circle that encloses the box [m] (cached: overlap tests start with it).
    pub bounding_radius: f64,
}

impl OrientedBox {
    pub fn new(centre: Vec2, heading: f64, length: f64, width: f64) -> Self {
        let (half_length, half_width) = (0.5 * length, 0.5 * width);
        let bounding_radius = (half_length * half_length + half_width * half_width).sqrt();
        Self { centre, axis: unit(heading), half_length, half_width, bounding_radius }
    }

    /// Half extent of the box projected on the unit direction `d`.
    fn half_extent_along(&self, d: Vec2) -> f64 {
        let normal = Vec2::new(-self.axis.y, self.axis.x);
        self.half_length * self.axis.dot(&d).abs() + self.half_width * normal.dot(&d).abs()
    }

    /// The four corners, counter-clockwise from front-left.
    pub fn corners(&self) -> [Vec2; 4] {
        let l = self.axis * self.half_length;
        let w = Vec2::new(-self.axis.y, self.axis.x) * self.half_width;
        [self.centre + l + w, self.centre - l + w, self.centre - l - w, self.centre + l - w]
    }

    /// Whether two boxes overlap (separating-axis test over the four edge normals; touching
    /// counts as overlapping).
    pub fn overlaps(&self, other: &OrientedBox) -> bool {
        let delta = other.centre - self.centre;
        let reach = self.bounding_radius + other.bounding_radius;
        if delta.norm_squared() > reach * reach {
            return false;
        }
        let axes =
            [self.axis, Vec2::new(-self.axis.y, self.axis.x), other.axis, Vec2::new(-other.axis.y, other.axis.x)];
        axes.iter().all(|&d| delta.dot(&d).abs() <= self.half_extent_along(d) + other.half_extent_along(d))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

    #[test]
    fn wrap_angle_maps_into_half_open_interval() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-15);
        assert!((wrap_angle(-FRAC_PI_2 - 2.0 * PI) + FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn boxes_side_by_side_with_a_gap_do_not_overlap() {
        let a = OrientedBox::new(Vec2::new(0.0, 0.0), 0.0, 5.0, 2.0);
        let b = OrientedBox::new(Vec2::new(0.0, 2.1), 0.0, 5.0, 2.0);
        assert!(!a.overlaps(&b));
        let c = OrientedBox::new(Vec2::new(0.0, 1.9), 0.0, 5.0, 2.0);
        assert!(a.overlaps(&c));
    }

    #[test]
    fn rotated_box_overlap_needs_all_axes() {
        // Bounding circles and the axis-aligned projections overlap, but a 45° box's edge
        // normal separates them.
        let a = OrientedBox::new(Vec2::new(0.0, 0.0), 0.0, 2.0, 2.0);
        let b = OrientedBox::new(Vec2::new(2.3, 2.3), FRAC_PI_4, 2.0, 2.0);
        assert!(!a.overlaps(&b));
        let c = OrientedBox::new(Vec2::new(1.6, 1.6), FRAC_PI_4, 2.0, 2.0);
        assert!(a.overlaps(&c));
    }

    #[test]
    fn perpendicular_cars_at_a_crossing() {
        let a = OrientedBox::new(Vec2::new(0.0, 0.0), 0.0, 5.0, 2.0);
        // Front of a northbound car 0.4 m short of the eastbound car's flank.
        let b = OrientedBox::new(Vec2::new(0.0, -3.9), FRAC_PI_2, 5.0, 2.0);
        assert!(!a.overlaps(&b));
        let c = OrientedBox::new(Vec2::new(0.0, -3.4), FRAC_PI_2, 5.0, 2.0);
        assert!(a.overlaps(&c));
    }
}
