//! View presets: deterministic sets of viewing directions, each turned into a camera fitted to
//! the mesh's bounding sphere.
//!
//! Directions are defined in a canonical frame (right = +x, up = +y, front = +z, the side a
//! viewer of the `front` view stands on) and mapped to the world by the chosen [`UpAxis`].
//!
//! | preset | views | layout |
//! |---|---|---|
//! | `front` | 1 | the paper's figures: looking along -front (-Z for y-up) at the model |
//! | `cube` | 6 | along the six axes |
//! | `icosahedron` | 12 | the icosahedron's vertices |
//! | `dodecahedron` | 20 | the dodecahedron's vertices (the Light Field Descriptor layout) |
//! | `fibonacci:N` | N | a Fibonacci lattice on the sphere |
//! | `ring:N` | N | around the up axis at 30° elevation, first view from the front (MVCNN) |

use crate::camera::{Camera, Projection};
use crate::error::{Error, Result};
use crate::geom::DVec3;
use crate::mesh::{BoundingSphere, Mesh};

/// Digits of a view number among `count` views: at least 3, and enough for `count - 1`, so
/// that `view_1000` sorts after `view_0999`.
pub fn view_number_width(count: usize) -> usize {
    count.saturating_sub(1).max(1).to_string().len().max(3)
}

/// Which world axis is up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum UpAxis {
    /// +Y up, front +Z (OBJ, PLY scans, SHREC). The default.
    #[default]
    Y,
    /// +Z up, front -Y (ModelNet, CAD, Blender).
    Z,
}

impl UpAxis {
    pub fn parse(s: &str) -> Result<UpAxis> {
        match s {
            "y" | "+y" | "Y" => Ok(UpAxis::Y),
            "z" | "+z" | "Z" => Ok(UpAxis::Z),
            _ => Err(Error::arg(format!(
                "unknown up axis {s:?} (expected y or z)"
            ))),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            UpAxis::Y => "y",
            UpAxis::Z => "z",
        }
    }

    /// (right, up, front) in world coordinates.
    fn basis(self) -> (DVec3, DVec3, DVec3) {
        match self {
            UpAxis::Y => (
                DVec3::new(1.0, 0.0, 0.0),
                DVec3::new(0.0, 1.0, 0.0),
                DVec3::new(0.0, 0.0, 1.0),
            ),
            UpAxis::Z => (
                DVec3::new(1.0, 0.0, 0.0),
                DVec3::new(0.0, 0.0, 1.0),
                DVec3::new(0.0, -1.0, 0.0),
            ),
        }
    }

    fn to_world(self, c: DVec3) -> DVec3 {
        let (r, u, f) = self.basis();
        r * c.x + u * c.y + f * c.z
    }
}

/// A set of views, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ViewPreset {
    Front,
    Cube,
    Icosahedron,
    Dodecahedron,
    Fibonacci(usize),
    Ring(usize),
}

/// One view direction: where the eye sits (unit vector from the model's centre) and the image's
/// up vector.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewDirection {
    pub name: String,
    /// Unit vector from the bounding sphere's centre towards the eye.
    pub eye_dir: DVec3,
    pub up: DVec3,
}

/// A named camera of a preset.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    pub name: String,
    pub camera: Camera,
}

/// Largest N accepted by `fibonacci:N` and `ring:N`.
pub const MAX_VIEWS: usize = 10_000;

impl ViewPreset {
    pub fn parse(s: &str) -> Result<ViewPreset> {
        let count = |n: &str| -> Result<usize> {
            match n.parse::<usize>() {
                Ok(k) if (1..=MAX_VIEWS).contains(&k) => Ok(k),
                _ => Err(Error::arg(format!(
                    "view preset {s:?}: the count must be an integer in 1..={MAX_VIEWS}"
                ))),
            }
        };
        match s.split_once(':') {
            None => match s {
                "front" => Ok(ViewPreset::Front),
                "cube" => Ok(ViewPreset::Cube),
                "icosahedron" => Ok(ViewPreset::Icosahedron),
                "dodecahedron" => Ok(ViewPreset::Dodecahedron),
                _ => Err(Error::arg(format!(
                    "unknown view preset {s:?} (expected front, cube, icosahedron, dodecahedron, \
                     fibonacci:N or ring:N)"
                ))),
            },
            Some(("fibonacci", n)) => Ok(ViewPreset::Fibonacci(count(n)?)),
            Some(("ring", n)) => Ok(ViewPreset::Ring(count(n)?)),
            Some(_) => Err(Error::arg(format!("unknown view preset {s:?}"))),
        }
    }

    pub fn name(&self) -> String {
        match self {
            ViewPreset::Front => "front".into(),
            ViewPreset::Cube => "cube".into(),
            ViewPreset::Icosahedron => "icosahedron".into(),
            ViewPreset::Dodecahedron => "dodecahedron".into(),
            ViewPreset::Fibonacci(n) => format!("fibonacci:{n}"),
            ViewPreset::Ring(n) => format!("ring:{n}"),
        }
    }

    /// Eye directions in the canonical frame, with names.
    fn canonical(&self) -> Vec<(String, DVec3)> {
        let phi = (1.0 + 5f64.sqrt()) / 2.0;
        // Numbered names pad to the count's width (at least 3 digits), so they sort in order.
        let numbered = |v: Vec<DVec3>| -> Vec<(String, DVec3)> {
            let width = view_number_width(v.len());
            v.into_iter()
                .enumerate()
                .map(|(i, d)| (format!("view_{i:0width$}"), d))
                .collect()
        };
        let signs = [1.0, -1.0];
        match *self {
            ViewPreset::Front => vec![("front".into(), DVec3::new(0.0, 0.0, 1.0))],
            ViewPreset::Cube => vec![
                ("front".into(), DVec3::new(0.0, 0.0, 1.0)),
                ("back".into(), DVec3::new(0.0, 0.0, -1.0)),
                ("right".into(), DVec3::new(1.0, 0.0, 0.0)),
                ("left".into(), DVec3::new(-1.0, 0.0, 0.0)),
                ("top".into(), DVec3::new(0.0, 1.0, 0.0)),
                ("bottom".into(), DVec3::new(0.0, -1.0, 0.0)),
            ],
            ViewPreset::Icosahedron => {
                let mut v = Vec::new();
                for &a in &signs {
                    for &b in &signs {
                        v.push(DVec3::new(0.0, a, b * phi));
                        v.push(DVec3::new(a, b * phi, 0.0));
                        v.push(DVec3::new(a * phi, 0.0, b));
                    }
                }
                numbered(v)
            }
            ViewPreset::Dodecahedron => {
                let mut v = Vec::new();
                for &a in &signs {
                    for &b in &signs {
                        for &c in &signs {
                            v.push(DVec3::new(a, b, c));
                        }
                    }
                }
                for &a in &signs {
                    for &b in &signs {
                        v.push(DVec3::new(0.0, a / phi, b * phi));
                        v.push(DVec3::new(a / phi, b * phi, 0.0));
                        v.push(DVec3::new(a * phi, 0.0, b / phi));
                    }
                }
                numbered(v)
            }
            ViewPreset::Fibonacci(n) => {
                let golden_angle = std::f64::consts::PI * (3.0 - 5f64.sqrt());
                numbered(
                    (0..n)
                        .map(|i| {
                            let y = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                            let r = (1.0 - y * y).max(0.0).sqrt();
                            let a = golden_angle * i as f64;
                            DVec3::new(r * a.sin(), y, r * a.cos())
                        })
                        .collect(),
                )
            }
            ViewPreset::Ring(n) => {
                let el = 30f64.to_radians();
                numbered(
                    (0..n)
                        .map(|k| {
                            let az = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                            DVec3::new(el.cos() * az.sin(), el.sin(), el.cos() * az.cos())
                        })
                        .collect(),
                )
            }
        }
    }

    /// The preset's directions in world coordinates. The image's up is the world up axis, except
    /// for views within ~8° of straight above or below, which use the back (above) or front
    /// (below) direction instead, so that look-at is never degenerate.
    pub fn directions(&self, up_axis: UpAxis) -> Vec<ViewDirection> {
        self.canonical()
            .into_iter()
            .map(|(name, d)| {
                let d = d.normalized();
                let up = if d.y > 0.99 {
                    DVec3::new(0.0, 0.0, -1.0)
                } else if d.y < -0.99 {
                    DVec3::new(0.0, 0.0, 1.0)
                } else {
                    DVec3::new(0.0, 1.0, 0.0)
                };
                ViewDirection {
                    name,
                    eye_dir: up_axis.to_world(d),
                    up: up_axis.to_world(up),
                }
            })
            .collect()
    }

    /// Cameras fitted to `mesh` (its bounding sphere fills each image).
    pub fn cameras(
        &self,
        mesh: &Mesh,
        width: u32,
        height: u32,
        projection: Projection,
        fov_y_degrees: f64,
    ) -> Result<Vec<View>> {
        self.cameras_up(mesh, width, height, projection, fov_y_degrees, UpAxis::Y)
    }

    /// [`ViewPreset::cameras`] with a chosen up axis.
    pub fn cameras_up(
        &self,
        mesh: &Mesh,
        width: u32,
        height: u32,
        projection: Projection,
        fov_y_degrees: f64,
        up_axis: UpAxis,
    ) -> Result<Vec<View>> {
        let sphere = mesh
            .world_bounding_sphere()
            .ok_or_else(|| Error::arg("cannot fit a camera to a mesh with no triangles"))?;
        self.cameras_for_sphere(sphere, width, height, projection, fov_y_degrees, up_axis)
    }

    /// The preset's cameras fitted to a bounding sphere (see [`ViewPreset::cameras_up`]).
    pub fn cameras_for_sphere(
        &self,
        sphere: BoundingSphere,
        width: u32,
        height: u32,
        projection: Projection,
        fov_y_degrees: f64,
        up_axis: UpAxis,
    ) -> Result<Vec<View>> {
        self.directions(up_axis)
            .into_iter()
            .map(|d| {
                let camera = Camera::fit(
                    sphere,
                    -d.eye_dir,
                    d.up,
                    width,
                    height,
                    projection,
                    fov_y_degrees,
                )?;
                Ok(View {
                    name: d.name,
                    camera,
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbered_names_sort_in_view_order() {
        assert_eq!(view_number_width(1), 3);
        assert_eq!(view_number_width(1000), 3);
        assert_eq!(view_number_width(1001), 4);
        let names: Vec<String> = ViewPreset::Fibonacci(1001)
            .directions(UpAxis::Y)
            .into_iter()
            .map(|v| v.name)
            .collect();
        assert_eq!(names[0], "view_0000");
        assert_eq!(names[1000], "view_1000");
        let mut sorted = names.clone();
        sorted.sort();
        assert_eq!(sorted, names);
    }

    #[test]
    fn counts_and_unit_directions() {
        for (s, n) in [
            ("front", 1),
            ("cube", 6),
            ("icosahedron", 12),
            ("dodecahedron", 20),
            ("fibonacci:50", 50),
            ("ring:12", 12),
        ] {
            let p = ViewPreset::parse(s).unwrap();
            assert_eq!(p.name(), s);
            let d = p.directions(UpAxis::Y);
            assert_eq!(d.len(), n, "{s}");
            for v in &d {
                assert!((v.eye_dir.length() - 1.0).abs() < 1e-12);
                assert!(
                    v.eye_dir.cross(v.up).length() > 0.1,
                    "{s} {} degenerate",
                    v.name
                );
            }
        }
        assert!(ViewPreset::parse("fibonacci:0").is_err());
        assert!(ViewPreset::parse("ring:x").is_err());
        assert!(ViewPreset::parse("sideways").is_err());
    }

    #[test]
    fn front_looks_down_minus_z_and_z_up_maps() {
        let d = &ViewPreset::Front.directions(UpAxis::Y)[0];
        assert_eq!(d.eye_dir, DVec3::new(0.0, 0.0, 1.0));
        let d = &ViewPreset::Front.directions(UpAxis::Z)[0];
        assert_eq!(d.eye_dir, DVec3::new(0.0, -1.0, 0.0));
        assert_eq!(d.up, DVec3::new(0.0, 0.0, 1.0));
    }
}
