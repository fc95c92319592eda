//! The JSON the API speaks: request bodies (with unknown fields refused, so a misspelt field
//! is an error and not a silent no-op), response views, and the two extractors that turn a
//! body or a query string into them with `{"error"}` refusals (`JsonBody`, `QueryParams`).
//!
//! `JsonBody` takes a body sent as `Content-Type: application/json` (parameters such as
//! `; charset=utf-8` allowed; anything else is 415: a cross-site form cannot send JSON without
//! the browser asking first), within the guard's body deadline (408), and answers 400 for
//! malformed JSON (its syntax), 422 for well-formed JSON of the wrong shape or out of range
//! (a wrong type, `1e999`, four intensity channels), 413 over the body limit.

use std::collections::BTreeMap;

use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Query, Request};
use axum::http::request::Parts;
use axum::http::{header, HeaderMap, StatusCode};
use serde::de::{DeserializeOwned, IgnoredAny};
use serde::{Deserialize, Deserializer, Serialize};

use super::error::ApiError;
use super::guard::BodyDeadline;
use relight_core::encode::Exposure;
use relight_core::live::{Applied, NamedChange, Session, VersionedState};
use relight_core::state::Change;

// ---- request bodies -------------------------------------------------------------------

/// `PATCH /api/lights/{name}`, and one light of `POST /api/state`.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightPatch {
    /// Switches the light on or off (absent: left as it is).
    pub on: Option<bool>,
    /// The new multiplier of the light's authored emission, per channel: `[r, g, b]`, or one
    /// number for all three (absent: left as it is). Each channel must be finite, ≥ 0 and at
    /// most `MAX_INTENSITY` (1e6), else 422.
    #[serde(default, deserialize_with = "three_channels")]
    pub intensity: Option<[f32; 3]>,
}

/// `[r, g, b]`, or one number for all three (as `--set NAME.intensity=2` takes), naming the
/// length when there are more or fewer channels (serde's own array reader calls a fourth
/// element "trailing characters").
fn three_channels<'de, D: Deserializer<'de>>(
    deserializer: D,
) -> Result<Option<[f32; 3]>, D::Error> {
    struct Channels;
    impl<'de> serde::de::Visitor<'de> for Channels {
        type Value = Option<[f32; 3]>;

        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("3 channels [r, g, b] or one number")
        }

        fn visit_none<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }

        fn visit_unit<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }

        fn visit_f64<E: serde::de::Error>(self, value: f64) -> Result<Self::Value, E> {
            Ok(Some([value as f32; 3]))
        }

        fn visit_i64<E: serde::de::Error>(self, value: i64) -> Result<Self::Value, E> {
            Ok(Some([value as f32; 3]))
        }

        fn visit_u64<E: serde::de::Error>(self, value: u64) -> Result<Self::Value, E> {
            Ok(Some([value as f32; 3]))
        }

        fn visit_seq<A: serde::de::SeqAccess<'de>>(
            self,
            mut seq: A,
        ) -> Result<Self::Value, A::Error> {
            let mut channels: Vec<f32> = Vec::with_capacity(3);
            while let Some(channel) = seq.next_element::<f32>()? {
                channels.push(channel);
            }
            <[f32; 3]>::try_from(channels)
                .map(Some)
                .map_err(|channels| {
                    serde::de::Error::invalid_length(channels.len(), &"3 channels [r, g, b]")
                })
        }
    }
    deserializer.deserialize_any(Channels)
}

/// `PATCH /api/objects/{name}`, and one object of `POST /api/state`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectPatch {
    /// Shows (true) or hides (false) the object; required.
    pub visible: bool,
}

/// `POST /api/state`: many changes applied as one atomic step.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StatePatch {
    /// Changes to lights, by name (absent: none).
    #[serde(default)]
    pub lights: BTreeMap<String, LightPatch>,
    /// Changes to toggleable objects, by name (absent: none).
    #[serde(default)]
    pub objects: BTreeMap<String, ObjectPatch>,
}

impl LightPatch {
    /// The session changes this patch makes to the light `name`; 422 if it gives neither
    /// `on` nor `intensity`.
    pub fn changes(&self, name: &str) -> Result<Vec<NamedChange>, ApiError> {
        let mut changes = Vec::new();
        if let Some(on) = self.on {
            changes.push(NamedChange::new(name, Change::LightOn(on)));
        }
        if let Some(intensity) = self.intensity {
            changes.push(NamedChange::new(name, Change::LightIntensity(intensity)));
        }
        if changes.is_empty() {
            return Err(ApiError::unprocessable(format!(
                "nothing to change for light {name:?}: give \"on\" and/or \"intensity\""
            )));
        }
        Ok(changes)
    }
}

impl ObjectPatch {
    /// The session change this patch makes to the object `name`.
    pub fn change(&self, name: &str) -> NamedChange {
        NamedChange::new(name, Change::ObjectVisible(self.visible))
    }
}

impl StatePatch {
    /// Every change of the patch, lights first, to be applied as one step; 422 for a light
    /// patch that changes nothing.
    pub fn changes(&self) -> Result<Vec<NamedChange>, ApiError> {
        let mut changes = Vec::new();
        for (name, patch) in &self.lights {
            changes.extend(patch.changes(name)?);
        }
        changes.extend(self.objects.iter().map(|(name, patch)| patch.change(name)));
        Ok(changes)
    }
}

// ---- response views -------------------------------------------------------------------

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

// ---- extractors -----------------------------------------------------------------------

/// A JSON request body of type `T`, sent as `application/json`.
pub struct JsonBody<T>(pub T);

/// Whether the Content-Type is `application/json` (any parameters).
fn is_json(headers: &HeaderMap) -> Result<(), ApiError> {
    let given = headers.get(header::CONTENT_TYPE).map(|v| v.to_str());
    let essence = match given {
        Some(Ok(value)) => value.split(';').next().unwrap_or_default().trim(),
        Some(Err(_)) => "(not text)",
        None => {
            return Err(ApiError::new(
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "a change must be sent with Content-Type: application/json (none was given)",
            ))
        }
    };
    if essence.eq_ignore_ascii_case("application/json") {
        Ok(())
    } else {
        Err(ApiError::new(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            format!("a change must be sent with Content-Type: application/json, not {essence:?}"),
        ))
    }
}

impl<S, T> FromRequest<S> for JsonBody<T>
where
    S: Send + Sync,
    T: DeserializeOwned,
{
    type Rejection = ApiError;

    async fn from_request(request: Request, state: &S) -> Result<Self, ApiError> {
        is_json(request.headers())?;
        let deadline = request.extensions().get::<BodyDeadline>().copied();
        let bytes = match deadline {
            Some(deadline) => {
                tokio::time::timeout_at(deadline.at, Bytes::from_request(request, state))
                    .await
                    .map_err(|_| {
                        ApiError::new(
                            StatusCode::REQUEST_TIMEOUT,
                            format!(
                                "the request body did not arrive within {} s",
                                deadline.timeout.as_secs_f64()
                            ),
                        )
                    })??
            }
            None => Bytes::from_request(request, state).await?,
        };
        // Syntax first, skipping over values without converting them (so 1e999 is well-formed
        // JSON here): malformed is 400, and whatever fails after that is the shape, 422.
        if let Err(error) = serde_json::from_slice::<IgnoredAny>(&bytes) {
            return Err(ApiError::from_json(&error));
        }
        // serde takes a JSON array for a struct too (`[true]` as `{"on": true}`): refuse it.
        if bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'[') {
            return Err(ApiError::unprocessable(
                "the request body must be a JSON object, not an array",
            ));
        }
        serde_json::from_slice(&bytes)
            .map(JsonBody)
            .map_err(|e| ApiError::unprocessable(format!("invalid request body: {e}")))
    }
}

/// The query string as name=value pairs; each handler takes the parameters it knows and
/// `finish` refuses any left over, naming them.
pub struct QueryParams(Vec<(String, String)>);

impl<S: Send + Sync> FromRequestParts<S> for QueryParams {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, ApiError> {
        let Query(pairs) = Query::<Vec<(String, String)>>::from_request_parts(parts, state).await?;
        Ok(QueryParams(pairs))
    }
}

impl QueryParams {
    fn take(&mut self, name: &str) -> Result<Option<String>, ApiError> {
        let mut found = None;
        while let Some(position) = self.0.iter().position(|(n, _)| n == name) {
            if found.is_some() {
                return Err(ApiError::bad_request(format!(
                    "query parameter {name:?} is given twice"
                )));
            }
            found = Some(self.0.remove(position).1);
        }
        Ok(found)
    }

    /// `exposure=E`: a finite number > 0.
    pub fn exposure(&mut self) -> Result<Option<f32>, ApiError> {
        self.take("exposure")?
            .map(|text| match text.trim().parse::<f32>() {
                Ok(e) if Exposure::new(e).is_some() => Ok(e),
                _ => Err(ApiError::bad_request(format!(
                    "exposure {text:?} must be a finite number greater than 0"
                ))),
            })
            .transpose()
    }

    /// `half=true|false|1|0` (absent: false).
    pub fn half(&mut self) -> Result<bool, ApiError> {
        match self.take("half")?.as_deref() {
            None | Some("false") | Some("0") => Ok(false),
            Some("true") | Some("1") | Some("") => Ok(true),
            Some(other) => Err(ApiError::bad_request(format!(
                "half {other:?} must be true or false"
            ))),
        }
    }

    /// `since=V`, required: a non-negative integer version.
    pub fn since(&mut self) -> Result<u64, ApiError> {
        let text = self.take("since")?.ok_or_else(|| {
            ApiError::bad_request(
                "missing query parameter \"since\": the version you hold (0 for everything)",
            )
        })?;
        text.trim().parse::<u64>().map_err(|_| {
            ApiError::bad_request(format!(
                "since {text:?} must be a non-negative integer version"
            ))
        })
    }

    /// `page=P`: one page of an atlas of `pages` (absent: every page, stacked top to
    /// bottom, which is the whole atlas when it has one page).
    pub fn page(&mut self, pages: u32) -> Result<Option<u32>, ApiError> {
        let Some(text) = self.take("page")? else {
            return Ok(None);
        };
        match text.trim().parse::<u32>() {
            Ok(page) if page < pages => Ok(Some(page)),
            Ok(page) => Err(ApiError::not_found(format!(
                "page {page} is past the atlas's {pages} page{} (pages count from 0)",
                if pages == 1 { "" } else { "s" }
            ))),
            Err(_) => Err(ApiError::bad_request(format!(
                "page {text:?} must be a non-negative integer"
            ))),
        }
    }

    /// Refuses parameters no one took.
    pub fn finish(self) -> Result<(), ApiError> {
        match self.0.first() {
            None => Ok(()),
            Some((name, _)) => Err(ApiError::bad_request(format!(
                "unknown query parameter {name:?}"
            ))),
        }
    }
}
