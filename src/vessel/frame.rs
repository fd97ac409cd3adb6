//! The canonical vessel frame: z along the rotational axis from base to mouth, z = 0 on the
//! base plane, profiles in the (r, z) half plane.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Two unit vectors completing the unit vector `c` to a right-handed orthonormal basis
/// `(t1, t2, c)`, chosen deterministically: `t1` is the world axis least aligned with `c`, made
/// perpendicular to it.
pub fn orthonormal_basis(c: DVec3) -> (DVec3, DVec3) {
    let a = c.abs();
    let seed = if a.x <= a.y && a.x <= a.z {
        DVec3::X
    } else if a.y <= a.z {
        DVec3::Y
    } else {
        DVec3::Z
    };
    let t1 = (seed - c * seed.dot(c)).normalize();
    (t1, c.cross(t1))
}

/// A vessel frame in scan coordinates (millimetres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Where the axis meets the base plane (z = 0), in scan coordinates.
    pub origin: DVec3,
    /// Unit direction of the axis, from the base towards the mouth.
    pub axis: DVec3,
    /// Unit reference direction perpendicular to the axis (the frame's x; angle 0).
    pub x: DVec3,
}

impl Frame {
    /// A frame from an origin and an axis direction; `x` is chosen deterministically
    /// perpendicular to the axis. `None` when the axis has no direction.
    pub fn new(origin: DVec3, axis: DVec3) -> Option<Frame> {
        let axis = axis.try_normalize()?;
        let (x, _) = orthonormal_basis(axis);
        x.is_finite().then_some(Frame { origin, axis, x })
    }

    /// The frame's y (axis × x).
    pub fn y(&self) -> DVec3 {
        self.axis.cross(self.x)
    }

    /// Scan coordinates → frame coordinates (x, y, z).
    pub fn to_local(&self, p: DVec3) -> DVec3 {
        let d = p - self.origin;
        DVec3::new(d.dot(self.x), d.dot(self.y()), d.dot(self.axis))
    }

    /// Frame coordinates → scan coordinates.
    pub fn to_world(&self, q: DVec3) -> DVec3 {
        self.origin + self.x * q.x + self.y() * q.y + self.axis * q.z
    }

    /// Cylindrical coordinates `(r, z, theta)` of a scan point (theta in radians from x
    /// towards y, in (-π, π]).
    pub fn to_cylindrical(&self, p: DVec3) -> (f64, f64, f64) {
        let q = self.to_local(p);
        (q.x.hypot(q.y), q.z, q.y.atan2(q.x))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_cylindrical() {
        let f = Frame::new(DVec3::new(1.0, 2.0, 3.0), DVec3::new(0.0, 0.0, 2.0)).unwrap();
        assert!((f.axis - DVec3::Z).length() < 1e-15);
        assert!(f.x.dot(f.axis).abs() < 1e-15);
        let p = DVec3::new(4.0, -2.0, 10.0);
        assert!((f.to_world(f.to_local(p)) - p).length() < 1e-12);
        let (r, z, _) = f.to_cylindrical(DVec3::new(4.0, 6.0, 8.0));
        assert!((r - 5.0).abs() < 1e-12 && (z - 5.0).abs() < 1e-12);
        assert!(Frame::new(DVec3::ZERO, DVec3::ZERO).is_none());
    }
}
