//! The registry of methods: [`Method`] names every method, parses and lists the names,
//! states each one's [`Exactness`], resolves `auto`, and makes a method's [`Renderer`] by
//! name. The only place that knows every method: adding one is a variant and its arms here
//! (see `docs/extending.md`).

use std::sync::Arc;

use super::auto::{self, Plan};
use super::interface::{Exactness, Renderer};
use super::{bvh, enhanced, enhanced_fast, naive, raster, zbuffer_naive};
use crate::error::{Error, Result};
use crate::mesh::Mesh;

/// Declares [`Method`] and its names from one list, so that [`Method::ALL`] and
/// [`Method::name`] cannot miss a variant.
macro_rules! methods {
    ($($(#[$doc:meta])* $variant:ident => $name:literal,)*) => {
        /// A method, by name.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum Method {
            $($(#[$doc])* $variant,)*
        }

        impl Method {
            /// Every method, in the order of this list (the order of `--method`'s choices).
            pub const ALL: [Method; [$($name),*].len()] = [$(Method::$variant),*];

            /// The method's name, as `parse` takes it and the command line shows it.
            pub fn name(self) -> &'static str {
                match self {
                    $(Method::$variant => $name,)*
                }
            }
        }
    };
}

methods! {
    Naive => "naive",
    Enhanced => "enhanced",
    EnhancedFast => "enhanced-fast",
    ZbufferNaive => "zbuffer-naive",
    Raster => "raster",
    Bvh => "bvh",
    /// Chooses `bvh` or `raster` for the job (see [`auto`]); the default.
    Auto => "auto",
}

impl Method {
    pub fn parse(s: &str) -> Result<Method> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Method::ALL.iter().map(|m| m.name()).collect();
                Error::arg(format!(
                    "unknown method {s:?} (expected one of {})",
                    names.join(", ")
                ))
            })
    }

    /// How the method's image relates to `naive`'s.
    pub fn exactness(self) -> Exactness {
        match self {
            Method::Naive | Method::Enhanced | Method::EnhancedFast | Method::Bvh => {
                Exactness::Bitwise
            }
            Method::ZbufferNaive => Exactness::Holes,
            // Depth from the shared ray test of the winning triangle: bit-identical wherever
            // the same triangle wins (see `raster`'s module docs).
            Method::Raster => Exactness::Coverage { depth_rel_tol: 0.0 },
            // `bvh` (bitwise) or `raster`: no weaker than raster.
            Method::Auto => Exactness::Coverage { depth_rel_tol: 0.0 },
        }
    }

    /// The concrete method a scene of `triangles` triangles uses for `plan`: `auto` resolved
    /// (see [`super::auto`]), every other method itself.
    pub fn resolve(self, triangles: usize, plan: &Plan) -> Method {
        match self {
            Method::Auto if auto::prefers_bvh(triangles, plan) => Method::Bvh,
            Method::Auto => Method::Raster,
            m => m,
        }
    }

    /// A renderer of this method prepared for `mesh`, `auto` resolved for `plan` (per-mesh
    /// work, such as a BVH build, happens here).
    pub fn renderer(self, mesh: Arc<Mesh>, plan: &Plan) -> Box<dyn Renderer> {
        self.prepare(mesh, plan).0
    }

    /// [`Method::renderer`], with the BVH the renderer traces where it has one (`bvh`), for
    /// ray queries to share rather than build again.
    pub fn prepare(
        self,
        mesh: Arc<Mesh>,
        plan: &Plan,
    ) -> (Box<dyn Renderer>, Option<Arc<bvh::Bvh>>) {
        let r: Box<dyn Renderer> = match self.resolve(mesh.num_triangles(), plan) {
            Method::Auto => unreachable!("resolve never returns auto"),
            Method::Naive => Box::new(naive::Naive::new(mesh)),
            Method::Enhanced => Box::new(enhanced::Enhanced::new(mesh)),
            Method::EnhancedFast => Box::new(enhanced_fast::EnhancedFast::new(mesh)),
            Method::ZbufferNaive => Box::new(zbuffer_naive::ZbufferNaive::new(mesh)),
            Method::Raster => Box::new(raster::Raster::for_plan(mesh, plan)),
            Method::Bvh => {
                let m = bvh::BvhMethod::new(mesh);
                let tree = m.bvh().clone();
                return (Box::new(m), Some(tree));
            }
        };
        (r, None)
    }

    /// Whether the method gives `naive`'s image bit for bit ([`Exactness::Bitwise`]).
    pub fn is_exact(self) -> bool {
        matches!(self.exactness(), Exactness::Bitwise)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_parses_back_and_is_unique() {
        for (i, m) in Method::ALL.into_iter().enumerate() {
            assert_eq!(Method::parse(m.name()).unwrap(), m);
            assert!(Method::ALL[..i].iter().all(|o| o.name() != m.name()));
        }
        let e = Method::parse("nope").unwrap_err().to_string();
        assert!(e.contains("naive, enhanced") && e.contains("auto"), "{e}");
    }
}
