//! The scene as the baker sees it: world-space triangles with light-map UVs in atlas space,
//! the mesh instances and toggleable objects they belong to, and the lights.
//!
//! `gltf` reads glTF 2.0 into this form (`error` is every way it can refuse a file);
//! `uv_layout` places per-mesh light-map UV squares into one atlas; `unwrap` makes light-map
//! UVs for meshes without TEXCOORD_1 (the `uvunwrap` crate); `marks` reads the
//! `relight_*` flags from node extras; `rewrite` writes the file back with the scene's
//! light-map UVs as TEXCOORD_1 (`relight unwrap`), in `glb`'s container. Nothing here knows
//! about baking: this is the first stage of scene → bake → store → cache → compose.

pub mod error;
pub mod glb;
pub mod gltf;
pub mod light;
pub mod marks;
pub mod rewrite;
pub mod surface;
pub mod unwrap;
pub mod uv_layout;

use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

pub use error::SceneError;
pub use gltf::{load_scene, load_scene_with_source, SceneOverrides, SceneSource};
pub use light::{Light, LightKind};
pub use surface::{SurfaceMaterial, TriangleSurface};
pub use unwrap::{UnwrapReport, UvSource};
pub use uv_layout::UvLayout;

/// Largest atlas side the baker accepts; larger ones are refused before any allocation.
pub const MAX_ATLAS_SIZE: u32 = 4096;
/// Smallest atlas side.
pub const MIN_ATLAS_SIZE: u32 = 8;
/// Smallest tile side.
pub const MIN_TILE_SIZE: u32 = 4;

/// Index of a toggleable object in `Scene::objects`.
pub type ObjectId = u32;

/// One world-space triangle with its light-map UVs already mapped into the atlas ([0,1]²).
#[derive(Clone, Debug)]
pub struct SceneTriangle {
    /// Corners in world space (scene units, metres in glTF), counter-clockwise seen from the
    /// front face; a mirrored node's corners 1 and 2 are swapped to keep it.
    pub positions: [Vec3; 3],
    /// Unit shading normal at each corner, world space: the file's NORMAL through the normal
    /// matrix, or the geometric normal where the file has none (or a zero one).
    pub normals: [Vec3; 3],
    /// Light-map UV of each corner in the atlas, [0,1]²: TEXCOORD_1 (or the unwrap's UV)
    /// through the mesh's `uv_scale_offset`.
    pub atlas_uv: [Vec2; 3],
    /// Index into `Scene::meshes`.
    pub mesh: u32,
    /// Emitted luminance in cd/m² (emissiveFactor × emissive strength); zero if not emissive.
    pub emission: Vec3,
    /// Whether its material is `doubleSided`: an emissive triangle emits from both faces,
    /// and bounced light reaches and leaves both (back cells, `bake::cells`).
    pub double_sided: bool,
    /// For an alpha-tested, textured or vertex-coloured triangle, its index in
    /// `Scene::surfaces`.
    pub surface: Option<u32>,
    /// Its material's albedo (base colour factor × the texture's mean), linear RGB: what a
    /// plain triangle reflects with, where a mesh has several materials.
    pub albedo: Vec3,
}

impl SceneTriangle {
    /// Geometric normal by winding (counter-clockwise front face, as glTF), not normalised.
    pub fn cross(&self) -> Vec3 {
        (self.positions[1] - self.positions[0]).cross(self.positions[2] - self.positions[0])
    }

    /// World-space area: |(p1 − p0) × (p2 − p0)| / 2.
    pub fn area(&self) -> f32 {
        0.5 * self.cross().length()
    }

    /// Barycentric weights (w0, w1, w2) of a point on (or near) the triangle's plane:
    /// w1 = ((p − p0)·(e1 (e2·e2) − e2 (e1·e2))) / D, w2 likewise, D = |e1|²|e2|² − (e1·e2)²
    /// (least squares in the plane, so a point a rounding error off the plane still maps).
    pub fn barycentric(&self, point: Vec3) -> Vec3 {
        barycentric(&self.positions, point)
    }

    /// Light-map UV (atlas, [0,1]²) at barycentric weights.
    pub fn atlas_uv_at(&self, weights: Vec3) -> Vec2 {
        self.atlas_uv[0] * weights.x + self.atlas_uv[1] * weights.y + self.atlas_uv[2] * weights.z
    }

    /// Whether the triangle has no area to speak of: |e1 × e2| (twice its area) at most
    /// f32::EPSILON × the square of its longest edge, so its height is below float precision
    /// next to its own size, at any scale (a 2 cm model's triangles are as whole as a 20 m
    /// room's); or a corner is not finite. Counted in `SceneReport::degenerate_triangles`;
    /// the baker skips such triangles (they hold no surface).
    pub fn is_degenerate(&self) -> bool {
        let [a, b, c] = self.positions;
        let longest = (b - a)
            .length_squared()
            .max((c - b).length_squared())
            .max((a - c).length_squared());
        let twice_area = self.cross().length();
        !(twice_area.is_finite() && longest.is_finite()) || twice_area <= f32::EPSILON * longest
    }
}

/// Barycentric weights of `point` in the triangle `positions` (see `SceneTriangle::barycentric`).
pub fn barycentric(positions: &[Vec3; 3], point: Vec3) -> Vec3 {
    let e1 = positions[1] - positions[0];
    let e2 = positions[2] - positions[0];
    let d = point - positions[0];
    let (d11, d12, d22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
    let (d1, d2) = (d.dot(e1), d.dot(e2));
    let denominator = d11 * d22 - d12 * d12;
    if denominator <= 0.0 || !denominator.is_finite() {
        return Vec3::new(1.0, 0.0, 0.0);
    }
    let w1 = (d22 * d1 - d12 * d2) / denominator;
    let w2 = (d11 * d2 - d12 * d1) / denominator;
    Vec3::new(1.0 - w1 - w2, w1, w2)
}

/// A node's mesh: the unit that owns light-map texels, addressed by its node name.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MeshInstance {
    /// The node's unique name (`name[i]` for the i-th instance of EXT_mesh_gpu_instancing).
    pub name: String,
    /// The toggleable object this mesh belongs to, if any.
    pub object: Option<ObjectId>,
    /// Mean albedo (base colour factor × mean base colour texture × mean COLOR_0, weighted
    /// by area), linear RGB.
    pub albedo: [f32; 3],
    /// TEXCOORD_1 → atlas UV: `atlas = uv · (su, sv) + (ou, ov)`.
    pub uv_scale_offset: [f32; 4],
    /// World surface area in scene units².
    pub area: f32,
    /// Range of this mesh's triangles in `Scene::triangles`.
    pub first_triangle: u32,
    /// Number of triangles in that range.
    pub triangle_count: u32,
}

/// An object a user can show or hide: a node marked `relight_toggleable` and its subtree.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ToggleableObject {
    /// The marked node's unique name, by which states and the API address the object.
    pub name: String,
    /// Indices into `Scene::meshes` of the meshes in the node's subtree.
    pub meshes: Vec<u32>,
}

/// Atlas resolution in texels and the tile size the cache cuts it into.
///
/// A scene whose charts do not fit one page is laid out on `pages` pages of `width` ×
/// `height / pages` texels, stacked top to bottom: page p is rows [p·h, (p + 1)·h) of the
/// atlas, with h = `page_height()` a whole number of tiles. Everything below the scene (bake,
/// cache, compose, live) works on the stacked atlas as on any other; pages are a matter of
/// the layout and of how the atlas is addressed (`page_of_tile`, `page_tile`). One page is
/// today's atlas: the field is then left out of every record.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct AtlasSpec {
    /// Atlas width in texels.
    pub width: u32,
    /// Atlas height in texels, every page included.
    pub height: u32,
    /// Side of a square tile in texels; tiles at the right and bottom edges may be cut short.
    pub tile_size: u32,
    /// Number of pages stacked in `height` (1 for a one-page atlas).
    #[serde(default = "one_page", skip_serializing_if = "is_one_page")]
    pub pages: u32,
}

fn one_page() -> u32 {
    1
}

fn is_one_page(pages: &u32) -> bool {
    *pages == 1
}

impl AtlasSpec {
    /// A one-page atlas.
    pub fn new(width: u32, height: u32, tile_size: u32) -> AtlasSpec {
        AtlasSpec {
            width,
            height,
            tile_size,
            pages: 1,
        }
    }

    /// Rows of one page.
    pub fn page_height(&self) -> u32 {
        self.height / self.pages.max(1)
    }

    /// Tile rows of one page.
    pub fn page_tiles_y(&self) -> u32 {
        self.page_height().div_ceil(self.tile_size)
    }

    /// The page tile `tile` is on.
    pub fn page_of_tile(&self, tile: u32) -> u32 {
        self.tile_coords(tile)[1] / self.page_tiles_y().max(1)
    }

    /// The tile in column `tx`, row `ty` of page `page`, if there is one.
    pub fn page_tile(&self, page: u32, tx: u32, ty: u32) -> Option<u32> {
        if page >= self.pages || ty >= self.page_tiles_y() {
            return None;
        }
        self.tile_at(tx, page * self.page_tiles_y() + ty)
    }

    /// Tile columns: ⌈width / tile_size⌉.
    pub fn tiles_x(&self) -> u32 {
        self.width.div_ceil(self.tile_size)
    }
    /// Tile rows over every page: ⌈height / tile_size⌉.
    pub fn tiles_y(&self) -> u32 {
        self.height.div_ceil(self.tile_size)
    }
    /// Tiles in the atlas: `tiles_x · tiles_y`.
    pub fn tile_count(&self) -> usize {
        self.tiles_x() as usize * self.tiles_y() as usize
    }
    /// Texels in the atlas: `width · height`.
    pub fn texel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// The number of the tile in column `tx`, row `ty` (row-major: `ty · tiles_x + tx`), if it
    /// is inside the atlas. Tile numbers are what the bake, the cache and the API's change
    /// lists count in; `[tx, ty]` is what the API shows.
    pub fn tile_at(&self, tx: u32, ty: u32) -> Option<u32> {
        (tx < self.tiles_x() && ty < self.tiles_y()).then(|| ty * self.tiles_x() + tx)
    }

    /// `[tx, ty]` of a tile number.
    pub fn tile_coords(&self, tile: u32) -> [u32; 2] {
        [tile % self.tiles_x(), tile / self.tiles_x()]
    }

    /// The texel `(x, y)` at a tile's top-left corner.
    pub fn tile_origin(&self, tile: u32) -> (u32, u32) {
        let [tx, ty] = self.tile_coords(tile);
        (tx * self.tile_size, ty * self.tile_size)
    }

    /// The number of the tile holding texel `(x, y)`.
    pub fn tile_of(&self, x: u32, y: u32) -> u32 {
        (y / self.tile_size) * self.tiles_x() + x / self.tile_size
    }
}

/// Things the loader noticed that are not errors but that a user should hear about.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct SceneReport {
    /// Which light-map UV layout was used, and why.
    pub uv_layout: String,
    /// Triangles with (near) zero world area, skipped by the baker.
    pub degenerate_triangles: usize,
    /// Triangles with zero area in light-map UV space (they get no texels).
    pub zero_uv_area_triangles: usize,
    /// The share of the scene's surface (world area) on those triangles: light that no
    /// texel holds.
    #[serde(default)]
    pub zero_uv_area_fraction: f64,
    /// Static lights that a toggleable object can shadow (they keep their own terms).
    pub notes: Vec<String>,
    /// What the unwrap made, when meshes were unwrapped (`--uv`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unwrap: Option<unwrap::UnwrapReport>,
    /// Seconds the unwrap took (a measurement, never part of a bake's record).
    #[serde(skip)]
    pub unwrap_seconds: Option<f64>,
}

/// A loaded scene ready to bake.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Every triangle of every mesh instance, world space, mesh by mesh in `meshes` order.
    pub triangles: Vec<SceneTriangle>,
    /// The mesh instances, in the order the node walk met them (depth first).
    pub meshes: Vec<MeshInstance>,
    /// The toggleable objects, indexed by `ObjectId`.
    pub objects: Vec<ToggleableObject>,
    /// Punctual lights and the area lights of emissive meshes.
    pub lights: Vec<Light>,
    /// The light-map atlas the triangles' `atlas_uv` map into.
    pub atlas: AtlasSpec,
    /// Smallest corner of the world-space box around every triangle and point or spot light.
    pub bounds_min: Vec3,
    /// Largest corner of that box.
    pub bounds_max: Vec3,
    /// xxh3-64 of the scene file and every file it references, as hex.
    pub content_hash: String,
    /// What the loader noticed on the way (notes, skipped triangles, the unwrap).
    pub report: SceneReport,
    /// Materials of alpha-tested, textured and vertex-coloured triangles
    /// (`TriangleSurface::material`).
    pub materials: Vec<SurfaceMaterial>,
    /// Texture coordinates and vertex colours of those triangles (`SceneTriangle::surface`).
    pub surfaces: Vec<TriangleSurface>,
}

impl Scene {
    /// Length of the bounding box diagonal: the scene's scale, for scale-free epsilons.
    pub fn extent(&self) -> f32 {
        (self.bounds_max - self.bounds_min)
            .length()
            .max(f32::MIN_POSITIVE)
    }

    /// Whether a ray reaching `point` on triangle `triangle` passes through it: the triangle
    /// is alpha-tested and alpha there (factor × texture) is below the cutoff.
    pub fn cut_out(&self, triangle: usize, point: Vec3) -> bool {
        let triangle = &self.triangles[triangle];
        let Some(surface) = triangle.surface.and_then(|s| self.surfaces.get(s as usize)) else {
            return false;
        };
        let Some(material) = self.materials.get(surface.material as usize) else {
            return false;
        };
        surface::cut_out(material, surface, &triangle.positions, point)
    }

    /// The toggleable object a triangle belongs to, if any.
    pub fn triangle_object(&self, triangle: usize) -> Option<ObjectId> {
        self.meshes[self.triangles[triangle].mesh as usize].object
    }
}

/// A scene is addressed as its bake will be (`rebake` resolves `--set` against the scene):
/// the same names, in the same order, as `Bake`'s.
impl crate::state::StateNames for Scene {
    fn light_names(&self) -> Vec<(&str, bool)> {
        self.lights
            .iter()
            .map(|l| (l.name.as_str(), l.is_static))
            .collect()
    }
    fn object_names(&self) -> Vec<&str> {
        self.objects.iter().map(|o| o.name.as_str()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn triangle(positions: [Vec3; 3]) -> SceneTriangle {
        SceneTriangle {
            positions,
            normals: [Vec3::Z; 3],
            atlas_uv: [Vec2::ZERO, Vec2::X, Vec2::Y],
            mesh: 0,
            emission: Vec3::ZERO,
            double_sided: false,
            surface: None,
            albedo: Vec3::splat(0.5),
        }
    }

    #[test]
    fn degeneracy_is_judged_against_the_triangles_own_size_at_every_scale() {
        let shape = [
            Vec3::ZERO,
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.3, 0.8, 0.0),
        ];
        // Far from the origin too: the test looks at edges, not coordinates.
        for offset in [Vec3::ZERO, Vec3::splat(1.0e3)] {
            for scale in [1.0e-5f32, 1.0e-3, 0.02, 1.0, 1.0e3, 1.0e5] {
                let t = triangle(shape.map(|p| p * scale + offset * scale));
                assert!(!t.is_degenerate(), "a whole triangle at scale {scale}");
            }
        }
        // A sliver 1e-4 of its length high is still a triangle; collinear corners, a
        // repeated corner, or a non-finite one are not.
        let sliver = triangle([Vec3::ZERO, Vec3::X, Vec3::new(0.5, 1.0e-4, 0.0)]);
        assert!(!sliver.is_degenerate());
        let collinear = triangle([Vec3::ZERO, Vec3::X, Vec3::new(2.0, 0.0, 0.0)]);
        let repeated = triangle([Vec3::ZERO, Vec3::X, Vec3::X]);
        let broken = triangle([Vec3::ZERO, Vec3::X, Vec3::new(f32::NAN, 1.0, 0.0)]);
        for (what, t) in [
            ("collinear", collinear),
            ("repeated", repeated),
            ("NaN", broken),
        ] {
            assert!(t.is_degenerate(), "{what}");
        }
    }
}
