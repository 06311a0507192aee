//! Near-plane and guard-band clipping of one triangle in camera space (Sutherland–Hodgman).
//!
//! Sutherland, Hodgman, "Reentrant Polygon Clipping", CACM 17(1), 1974. Only triangles with a
//! vertex outside some plane come here (rare: straddling the camera plane, or reaching far
//! outside the image). Crack-free across shared edges: an edge crossing a plane is always cut
//! at `inside + (outside - inside) * (d_in / (d_in - d_out))`, computed from its inside end, so
//! the two triangles sharing the edge get the same new vertex bit for bit, and the same snapped
//! position.

use super::frame::Frame;
use crate::geom::DVec3;

/// Most vertices a triangle clipped by five planes can have (3 + 5).
pub const MAX_POLY: usize = 8;

/// A small polygon on the stack.
#[derive(Clone, Copy, Debug)]
pub struct Poly {
    pub len: usize,
    pub p: [DVec3; MAX_POLY],
}

impl Poly {
    fn push(&mut self, q: DVec3) {
        // Clipping a convex polygon by a plane adds at most one vertex; MAX_POLY bounds it.
        self.p[self.len] = q;
        self.len += 1;
    }
}

/// Clips triangle `t` (camera space) against every plane of `frame`. The result (possibly
/// empty) is convex and lies inside every plane, up to rounding of the cut points.
pub fn clip_triangle(frame: &Frame, t: [DVec3; 3]) -> Poly {
    let mut cur = Poly {
        len: 3,
        p: [DVec3::default(); MAX_POLY],
    };
    cur.p[..3].copy_from_slice(&t);
    for plane in &frame.planes {
        let mut d = [0.0f64; MAX_POLY];
        for (di, p) in d.iter_mut().zip(&cur.p[..cur.len]) {
            *di = Frame::plane_value(plane, *p);
        }
        if d[..cur.len].iter().all(|&v| v >= 0.0) {
            continue;
        }
        let mut next = Poly {
            len: 0,
            p: [DVec3::default(); MAX_POLY],
        };
        for i in 0..cur.len {
            let j = (i + 1) % cur.len;
            let (a, b, da, db) = (cur.p[i], cur.p[j], d[i], d[j]);
            let (ina, inb) = (da >= 0.0, db >= 0.0);
            if ina {
                next.push(a);
            }
            if ina != inb {
                // Always from the inside end (see the module docs).
                let (pi, po, di, dout) = if ina { (a, b, da, db) } else { (b, a, db, da) };
                let s = di / (di - dout);
                next.push(pi + (po - pi) * s);
            }
            if next.len == MAX_POLY {
                break;
            }
        }
        cur = next;
        if cur.len < 3 {
            cur.len = 0;
            break;
        }
    }
    cur
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, Pose};

    fn frame() -> Frame {
        let pose = Pose::IDENTITY;
        Frame::new(&Camera::perspective_fov(64, 64, 60.0, pose).unwrap(), 1e-3)
    }

    #[test]
    fn straddling_triangle_is_cut_at_the_near_plane() {
        let f = frame();
        let t = [
            DVec3::new(-1.0, -1.0, -1.0),
            DVec3::new(1.0, -1.0, 2.0),
            DVec3::new(0.0, 1.0, 2.0),
        ];
        let p = clip_triangle(&f, t);
        assert!(p.len >= 3);
        for q in &p.p[..p.len] {
            assert!(q.z >= 1e-3 * (1.0 - 1e-12), "{q:?}");
            let ([x, y], _) = f.snap(*q);
            assert!((x as i64).abs() < 1 << 30 && (y as i64).abs() < 1 << 30);
        }
        let behind = [
            DVec3::new(-1.0, -1.0, -1.0),
            DVec3::new(1.0, -1.0, -2.0),
            DVec3::new(0.0, 1.0, -2.0),
        ];
        assert_eq!(clip_triangle(&f, behind).len, 0);
    }

    #[test]
    fn shared_edge_gets_the_same_cut_point() {
        let f = frame();
        let (a, b) = (DVec3::new(0.3, -0.2, -1.0), DVec3::new(-0.1, 0.4, 3.0));
        let p = clip_triangle(&f, [a, b, DVec3::new(1.0, 1.0, 2.0)]);
        let q = clip_triangle(&f, [b, a, DVec3::new(-1.0, -1.0, 2.0)]);
        // Both keep b and the cut point(s) of the shared edge a-b, bit for bit.
        let common = p.p[..p.len]
            .iter()
            .filter(|v| q.p[..q.len].contains(v))
            .count();
        assert!(common >= 2, "{p:?} {q:?}");
    }
}
