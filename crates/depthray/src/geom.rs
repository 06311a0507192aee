//! Small vector types: `Vec3` (f32) for rays and triangles, `DVec3` (f64) for camera construction.

use std::ops::{Add, Mul, Neg, Sub};

macro_rules! vec3_type {
    ($name:ident, $t:ty) => {
        #[derive(Clone, Copy, Debug, PartialEq, Default)]
        pub struct $name {
            pub x: $t,
            pub y: $t,
            pub z: $t,
        }

        impl $name {
            pub const fn new(x: $t, y: $t, z: $t) -> Self {
                Self { x, y, z }
            }
            pub fn from_array(a: [$t; 3]) -> Self {
                Self::new(a[0], a[1], a[2])
            }
            pub fn to_array(self) -> [$t; 3] {
                [self.x, self.y, self.z]
            }
            pub fn dot(self, o: Self) -> $t {
                self.x * o.x + self.y * o.y + self.z * o.z
            }
            pub fn cross(self, o: Self) -> Self {
                Self::new(
                    self.y * o.z - self.z * o.y,
                    self.z * o.x - self.x * o.z,
                    self.x * o.y - self.y * o.x,
                )
            }
            pub fn length(self) -> $t {
                self.dot(self).sqrt()
            }
            /// Unit vector in the same direction; the zero vector stays zero.
            pub fn normalized(self) -> Self {
                let l = self.length();
                if l > 0.0 {
                    self * (1.0 / l)
                } else {
                    self
                }
            }
            pub fn min(self, o: Self) -> Self {
                Self::new(self.x.min(o.x), self.y.min(o.y), self.z.min(o.z))
            }
            pub fn max(self, o: Self) -> Self {
                Self::new(self.x.max(o.x), self.y.max(o.y), self.z.max(o.z))
            }
            /// Component by axis index 0, 1, 2.
            #[inline(always)]
            pub fn axis(self, i: usize) -> $t {
                match i {
                    0 => self.x,
                    1 => self.y,
                    _ => self.z,
                }
            }
        }

        impl Add for $name {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                Self::new(self.x + o.x, self.y + o.y, self.z + o.z)
            }
        }
        impl Sub for $name {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                Self::new(self.x - o.x, self.y - o.y, self.z - o.z)
            }
        }
        impl Mul<$t> for $name {
            type Output = Self;
            #[inline(always)]
            fn mul(self, s: $t) -> Self {
                Self::new(self.x * s, self.y * s, self.z * s)
            }
        }
        impl Neg for $name {
            type Output = Self;
            fn neg(self) -> Self {
                Self::new(-self.x, -self.y, -self.z)
            }
        }
    };
}

vec3_type!(Vec3, f32);
vec3_type!(DVec3, f64);

impl DVec3 {
    pub fn as_f32(self) -> Vec3 {
        Vec3::new(self.x as f32, self.y as f32, self.z as f32)
    }
}

impl Vec3 {
    pub fn as_f64(self) -> DVec3 {
        DVec3::new(self.x as f64, self.y as f64, self.z as f64)
    }
}
