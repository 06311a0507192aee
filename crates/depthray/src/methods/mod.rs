//! Methods (being written).
use std::sync::Arc;
use crate::{Camera, DepthImage, DepthKind, Mesh, Result, Stats};
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method { Naive }
#[derive(Clone, Debug, Default)]
pub struct RenderOptions { pub depth: DepthKind, pub stats: bool }
pub struct Rendered { pub image: DepthImage, pub stats: Stats }
pub trait Renderer: Send + Sync { fn render(&self, camera: &Camera, opts: &RenderOptions) -> Result<Rendered>; }
pub struct Scene { mesh: Arc<Mesh> }
impl Scene {
    pub fn new(mesh: Arc<Mesh>, _m: Method) -> Result<Scene> { Ok(Scene { mesh }) }
    pub fn mesh(&self) -> &Arc<Mesh> { &self.mesh }
    pub fn render(&self, _c: &Camera, _o: &RenderOptions) -> Result<Rendered> { unimplemented!() }
}
