//! Response views: the JSON shapes of `/api/scene`, `/api/state`, a change's answer and
//! `/api/changes`, each made from what the engine answers.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use relight_core::live::{Applied, Session, VersionedState};

/// `/api/scene`'s `atlas`: the light map's size in texels, its tiles and its pages.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AtlasView {
    /// Texels across.
    pub width: u32,
    /// Every page's rows, stacked (`pages × page_height`).
    pub height: u32,
    /// Texels along a side of a tile, the unit the tile routes and change lists count in.
    pub tile_size: u32,
    /// Tile columns.
    pub tiles_x: u32,
    /// Tile rows of the whole stacked atlas (every page); `ty` without `?page` counts these.
    pub tiles_y: u32,
    /// Pages of `width × page_height` texels, stacked top to bottom in the whole atlas;
    /// `?page=P` on the light map and tile routes addresses one (tile rows then count within
    /// it, `page_tiles_y` of them).
    #[serde(default = "one")]
    pub pages: u32,
    /// Texel rows of one page (`height` for a one-page atlas).
    #[serde(default)]
    pub page_height: u32,
    /// Tile rows of one page: what `ty` counts within with `?page=P`.
    #[serde(default)]
    pub page_tiles_y: u32,
}

fn one() -> u32 {
    1
}

/// One light of `/api/scene` and `/api/lights`: what the bake made of it and its setting now.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LightView {
    /// The light's name (its glTF node's), as `/api/lights/{name}` addresses it.
    pub name: String,
    /// point, spot, directional or area.
    pub kind: String,
    /// Whether the light is on in the current state.
    pub on: bool,
    /// The current multiplier of `emission`, per channel (`[1, 1, 1]`: as authored); kept
    /// while the light is off.
    pub intensity: [f32; 3],
    /// Static lights cannot be changed.
    #[serde(rename = "static")]
    pub is_static: bool,
    /// Static and shadowed by no toggleable object: wholly folded into the base map.
    pub in_base: bool,
    /// Authored colour × intensity (cd or lux; 1 for area lights, whose strength is the mesh's).
    pub emission: [f32; 3],
    /// Where the light is, in world space (point and spot lights; absent for the others).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position: Option<[f32; 3]>,
    /// The unit vector the light points along, in world space: its node's −Z (spot and
    /// directional lights; absent for the others).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub direction: Option<[f32; 3]>,
    /// The toggleable object whose mesh emits this (area) light.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub emitter_object: Option<String>,
}

/// One toggleable object of `/api/scene` and `/api/objects`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ObjectView {
    /// The object's name (its node's), as `/api/objects/{name}` addresses it.
    pub name: String,
    /// Whether it is shown in the current state.
    pub visible: bool,
    /// The names of the meshes it is made of (as `meshes` lists them).
    pub meshes: Vec<String>,
    /// The tiles holding the object's own texels, as [tx, ty].
    pub tiles: Vec<[u32; 2]>,
}

/// One light-mapped mesh of `/api/scene`: where its texels are in the atlas.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MeshView {
    /// The mesh's name (its node's).
    pub name: String,
    /// `[su, sv, ou, ov]`: the mesh's TEXCOORD_1 to atlas UV, `atlas = uv · (su, sv) + (ou, ov)`.
    pub uv_scale_offset: [f32; 4],
    /// The atlas pages its texels are on (`[0]` for a one-page atlas).
    #[serde(default)]
    pub pages: Vec<u32>,
    /// The toggleable object it belongs to (absent: it belongs to none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub object: Option<String>,
}

/// `GET /api/scene`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SceneView {
    /// The version of the state the view shows.
    pub version: u64,
    /// The compose model served: `exact` or `paper` (`--model`).
    pub model: String,
    /// The atlas's size, tiles and pages.
    pub atlas: AtlasView,
    /// The exposure tile PNGs are encoded at.
    pub png_exposure: f32,
    /// A served PNG texel is within this many 8-bit steps of the exact state's encoding
    /// (`--png-tolerance`; docs/protocol.md).
    pub png_tolerance: u8,
    /// Every light of the bake, static ones included.
    pub lights: Vec<LightView>,
    /// Every toggleable object.
    pub objects: Vec<ObjectView>,
    /// Every light-mapped mesh.
    pub meshes: Vec<MeshView>,
    /// How many terms the bake holds (the summed samples of one light under one condition).
    pub terms: usize,
    /// Diffuse bounces of indirect light in the light map (0: direct light only).
    pub bounces: u32,
    /// Covered texels over atlas texels (whatever made the UVs: unwrapped or the file's).
    pub fill_ratio: f64,
    /// When meshes were unwrapped: how many, into how many charts, at what texel density.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unwrap: Option<UnwrapView>,
}

/// `/api/scene`'s `unwrap`: what the unwrap made.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct UnwrapView {
    /// The unwrapper and version (`uvunwrap 0.3`).
    pub unwrapper: String,
    /// Meshes whose UVs were unwrapped (the others' TEXCOORD_1 islands were repacked).
    pub meshes: u32,
    /// Charts packed into the atlas, unwrapped and repacked.
    pub charts: u32,
    /// Texels per world unit along a surface, the same everywhere.
    pub texels_per_unit: f32,
    /// Whether `texels_per_unit` was asked for (`--texels-per-unit`), not the highest that fits.
    pub density_fixed: bool,
}

impl SceneView {
    /// The scene `session` serves: its bake and its current state.
    pub fn new(session: &Session) -> SceneView {
        let bake = session.bake();
        let current = session.current();
        let state = &current.state;
        let object_name = |object: u32| bake.objects.get(object as usize).map(|o| o.name.clone());
        let atlas = bake.atlas;
        SceneView {
            version: current.version,
            model: session.model().name().to_string(),
            atlas: AtlasView {
                width: atlas.width,
                height: atlas.height,
                tile_size: atlas.tile_size,
                tiles_x: atlas.tiles_x(),
                tiles_y: atlas.tiles_y(),
                pages: atlas.pages,
                page_height: atlas.page_height(),
                page_tiles_y: atlas.page_tiles_y(),
            },
            png_exposure: session.default_exposure(),
            png_tolerance: session.options().png_tolerance,
            bounces: bake.indirect.as_ref().map_or(0, |i| i.bounces),
            fill_ratio: bake.report.fill_ratio(atlas),
            unwrap: bake.report.unwrap.as_ref().map(|unwrap| UnwrapView {
                unwrapper: unwrap.unwrapper.clone(),
                meshes: unwrap.meshes,
                charts: unwrap.charts,
                texels_per_unit: unwrap.texels_per_unit,
                density_fixed: unwrap.density_fixed,
            }),
            lights: bake
                .lights
                .iter()
                .zip(&state.lights)
                .map(|(light, setting)| LightView {
                    name: light.name.clone(),
                    kind: light.kind.clone(),
                    on: setting.on,
                    intensity: setting.intensity,
                    is_static: light.is_static,
                    in_base: light.in_base,
                    emission: light.emission,
                    position: light.position,
                    direction: light.direction,
                    emitter_object: light.emitter_object.and_then(object_name),
                })
                .collect(),
            objects: bake
                .objects
                .iter()
                .enumerate()
                .map(|(i, object)| ObjectView {
                    name: object.name.clone(),
                    visible: state.visible[i],
                    meshes: object
                        .meshes
                        .iter()
                        .filter_map(|&m| bake.meshes.get(m as usize).map(|mesh| mesh.name.clone()))
                        .collect(),
                    tiles: session.index().object_tiles[i]
                        .iter()
                        .map(|&t| session.bake().atlas.tile_coords(t))
                        .collect(),
                })
                .collect(),
            meshes: bake
                .meshes
                .iter()
                .zip(session.mesh_pages())
                .map(|(mesh, pages)| MeshView {
                    name: mesh.name.clone(),
                    uv_scale_offset: mesh.uv_scale_offset,
                    pages: pages.clone(),
                    object: mesh.object.and_then(object_name),
                })
                .collect(),
            terms: bake.terms.len(),
        }
    }
}

/// One light of `/api/state`: its setting, as `PATCH /api/lights/{name}` takes it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LightStateView {
    /// Whether the light is on.
    pub on: bool,
    /// The multiplier of the light's authored emission, per channel (`[1, 1, 1]`: as
    /// authored); kept while the light is off.
    pub intensity: [f32; 3],
}

/// One object of `/api/state`, as `PATCH /api/objects/{name}` takes it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectStateView {
    /// Whether the object is shown.
    pub visible: bool,
}

/// `GET /api/state`: the same shape `POST /api/state` takes (static lights are left out:
/// nobody can set them), plus the version.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateView {
    /// The version that names this state.
    pub version: u64,
    /// Every light that is not static, by name.
    pub lights: BTreeMap<String, LightStateView>,
    /// Every toggleable object, by name.
    pub objects: BTreeMap<String, ObjectStateView>,
}

impl StateView {
    /// The view of `versioned`, a state of `session`'s bake.
    pub fn new(session: &Session, versioned: &VersionedState) -> StateView {
        let bake = session.bake();
        let state = &versioned.state;
        StateView {
            version: versioned.version,
            lights: bake
                .lights
                .iter()
                .zip(&state.lights)
                .filter(|(light, _)| !light.is_static)
                .map(|(light, s)| {
                    (
                        light.name.clone(),
                        LightStateView {
                            on: s.on,
                            intensity: s.intensity,
                        },
                    )
                })
                .collect(),
            objects: bake
                .objects
                .iter()
                .zip(&state.visible)
                .map(|(object, &visible)| (object.name.clone(), ObjectStateView { visible }))
                .collect(),
        }
    }
}

/// The answer to every change: `{"version", "dirty_tiles", "recomposite_ms"}`, plus whether
/// anything changed, which of the dirty tiles' PNG changed (`png_tiles`: a client showing
/// PNGs fetches only these) and the state the version names.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AppliedView {
    /// The version after the change (the same as before when nothing changed).
    pub version: u64,
    /// Whether the state changed: false for a change that left it as it was.
    pub changed: bool,
    /// The tiles whose linear values changed, as `[tx, ty]` in the stacked atlas.
    pub dirty_tiles: Vec<[u32; 2]>,
    /// Those of them whose served PNG changed (a texel left the `--png-tolerance` band).
    pub png_tiles: Vec<[u32; 2]>,
    /// The server's time for the change, in milliseconds: weights, dirty set, recomposite
    /// (bounced light included), encode and swap.
    pub recomposite_ms: f64,
    /// How the bounced light was found: "propagated", "new_vector" or "summed" (absent
    /// without bounced light or change).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bounce_method: Option<String>,
    /// The whole state `version` names.
    pub state: StateView,
}

impl AppliedView {
    /// The answer to `applied`, a change `session` made.
    pub fn new(session: &Session, applied: &Applied) -> AppliedView {
        AppliedView {
            version: applied.version,
            changed: applied.changed,
            dirty_tiles: applied
                .dirty_tiles
                .iter()
                .map(|&t| session.bake().atlas.tile_coords(t))
                .collect(),
            png_tiles: applied
                .png_tiles
                .iter()
                .map(|&t| session.bake().atlas.tile_coords(t))
                .collect(),
            recomposite_ms: applied.recomposite_ms,
            bounce_method: applied.bounce_method.map(|m| m.name().to_string()),
            state: StateView::new(session, &applied.state),
        }
    }
}

/// `GET /api/changes?since=V`, and every change event of `GET /api/events`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChangesView {
    /// The version the listed tiles bring a client to: the newest for `/api/changes`, the
    /// change's own in an event.
    pub version: u64,
    /// Tiles whose linear values (EXR) changed.
    pub tiles: Vec<[u32; 2]>,
    /// Those of them whose PNG at the default exposure changed.
    #[serde(default)]
    pub png_tiles: Vec<[u32; 2]>,
    /// True when `since` was older than the change log (or from the future): every tile is
    /// listed and a client should reload them all.
    #[serde(default)]
    pub complete_reload: bool,
}

impl ChangesView {
    /// The view of what changed up to `version`, tile numbers turned into `[tx, ty]`.
    pub fn new(
        session: &Session,
        version: u64,
        tiles: &[u32],
        png_tiles: &[u32],
        complete_reload: bool,
    ) -> ChangesView {
        ChangesView {
            version,
            tiles: tiles
                .iter()
                .map(|&t| session.bake().atlas.tile_coords(t))
                .collect(),
            png_tiles: png_tiles
                .iter()
                .map(|&t| session.bake().atlas.tile_coords(t))
                .collect(),
            complete_reload,
        }
    }
}
