//! Where a fall's real lying frames go: turned so that the trunk lies flat along the fall
//! direction, rolled about it (on the back, the side or face down), the pelvis a body's
//! thickness above the floor where the fall ended, nothing below the floor.

use super::rotate_about;
use crate::floor::pelvis;
use crate::skeleton::{vec3, Joint, Point, Skeleton};

fn cross(a: Point, b: Point) -> Point {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: Point, b: Point) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn unit(p: Point) -> Point {
    let n = vec3::norm(p).max(1e-12);
    [p[0] / n, p[1] / n, p[2] / n]
}

/// The rotation (about `pivot`) that takes direction `from` to `to`.
fn align(p: Point, pivot: Point, from: Point, to: Point) -> Point {
    let (f, t) = (unit(from), unit(to));
    let axis = cross(f, t);
    let s = vec3::norm(axis);
    let c = dot(f, t).clamp(-1.0, 1.0);
    if s < 1e-9 {
        if c > 0.0 {
            return p;
        }
        // opposite: half a turn about any axis perpendicular to `from`
        let any = if f[1].abs() < 0.9 {
            [0.0, 1.0, 0.0]
        } else {
            [1.0, 0.0, 0.0]
        };
        return rotate_about(p, pivot, unit(cross(f, any)), std::f64::consts::PI);
    }
    rotate_about(p, pivot, unit(axis), s.atan2(c))
}

/// The rigid placement of the lying frames on the floor.
pub(super) struct Landing {
    /// Trunk of the first lying frame, and the pelvis it turns about.
    pub(super) trunk: Point,
    pub(super) pivot: Point,
    /// The fall direction (horizontal unit vector).
    pub(super) dir: Point,
    /// Roll about the trunk, radians (after the hips are made level).
    pub(super) roll: f64,
    /// The pelvis's place after the turn.
    pub(super) target: Point,
    pub(super) floor_y: f64,
}

impl Landing {
    pub(super) fn place(&self, s: &Skeleton) -> Skeleton {
        let flat = s.map_points(|p| align(p, self.pivot, self.trunk, self.dir));
        // level the hips (on the back), then roll by the kind's angle
        let hips = vec3::sub(
            flat.joint_or_closest(Joint::LeftHip),
            flat.joint_or_closest(Joint::RightHip),
        );
        let across = [
            hips[0] - dot(hips, self.dir) * self.dir[0],
            hips[1],
            hips[2] - dot(hips, self.dir) * self.dir[2],
        ];
        let level = cross(self.dir, [0.0, 1.0, 0.0]);
        let lean = dot(cross(unit(across), level), self.dir).atan2(dot(unit(across), level));
        let rolled = flat.map_points(|p| rotate_about(p, self.pivot, self.dir, lean + self.roll));
        let lift = if self.roll.abs() > 0.3 && self.roll.abs() < 2.8 {
            0.18
        } else {
            0.12
        };
        let from = pelvis(&rolled);
        let shift = [
            self.target[0] - from[0],
            self.floor_y + lift - from[1],
            self.target[2] - from[2],
        ];
        rolled.map_points(|p| {
            let y = (p[1] + shift[1]).max(self.floor_y + 0.02);
            [p[0] + shift[0], y, p[2] + shift[2]]
        })
    }
}
