//! The session's reads: a tile as PNG or EXR, the bundle of tiles changed since a version,
//! and the whole atlas (or one page of it) assembled from one store snapshot, cached per
//! content version. Readers never composite: they take what `apply` committed.

use super::*;

/// A whole-atlas encoding a client can ask for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum AtlasFormat {
    /// EXR of the exact linear values.
    Exr {
        /// f16 samples (clamped to the f16 range) instead of f32.
        half: bool,
    },
    /// PNG at an exposure, kept as its bit pattern so the format can be a map key.
    Png {
        /// `f32::to_bits` of the exposure multiplier.
        exposure_bits: u32,
    },
}

impl AtlasFormat {
    /// PNG at `exposure` (not checked here: `Session::atlas` refuses an invalid one).
    pub fn png(exposure: f32) -> AtlasFormat {
        AtlasFormat::Png {
            exposure_bits: exposure.to_bits(),
        }
    }
}

/// A cached whole-atlas encoding's key: its format and page (None: every page, stacked).
pub(super) type AtlasKey = (AtlasFormat, Option<u32>);

/// Encoded bytes read at one store version.
#[derive(Clone, Debug)]
pub struct Encoded {
    /// The store version when the bytes were taken.
    pub version: u64,
    /// The version at which this content last changed (a tile's own version; for the whole
    /// atlas, the newest tile version in the snapshot). Used as the ETag.
    pub content_version: u64,
    /// The encoded file (PNG or EXR).
    pub bytes: Bytes,
}

/// The tiles whose served PNG changed after `since`, all at `version` (`Session::png_bundle`).
#[derive(Clone, Debug)]
pub struct PngBundle {
    /// The store version every tile (or the whole atlas) was read at.
    pub version: u64,
    /// The version the client holds, as asked.
    pub since: u64,
    /// The whole atlas's served PNG, when it is smaller than the tiles (`tiles` is then empty).
    pub whole: Option<Bytes>,
    /// (tile, entry), ascending by tile.
    pub tiles: Vec<(u32, Arc<TileEntry>)>,
}

impl Session {
    /// A tile's PNG: the cached encoding at the default exposure, or encoded now at another.
    pub fn tile_png(
        &self,
        tile: u32,
        exposure: Option<f32>,
    ) -> Result<Option<Encoded>, SessionError> {
        let exposure = exposure.map(validate_exposure).transpose()?;
        let Some((version, entry)) = self.tiles.tile(tile as usize) else {
            return Ok(None);
        };
        // At the default exposure the ETag is the PNG's own version (it changes only when
        // the bytes do); at another exposure, the tile's linear version.
        let (bytes, content_version) = match exposure {
            Some(e) if e.to_bits() != self.default_exposure.to_bits() => {
                let size = self.bake.atlas.tile_size;
                (
                    Bytes::from(tile_png(size, entry.rgba(), e, || format!("tile {tile}"))?),
                    entry.version,
                )
            }
            _ => (entry.png.clone(), entry.png_version),
        };
        Ok(Some(Encoded {
            version,
            content_version,
            bytes,
        }))
    }

    /// Every tile whose served PNG changed after version `since`, read at one version: what a
    /// client holding `since` fetches to be current (`docs/protocol.md`). When that would be
    /// more bytes than the whole atlas's served PNG, or a quarter of the tiles or more, or
    /// `since` is older than the change log, the answer holds that whole PNG instead.
    pub fn png_bundle(&self, since: u64) -> Result<PngBundle, SessionError> {
        let changes = self.tiles.png_changes_since(since);
        let bytes: usize = changes.tiles.iter().map(|(_, t)| t.png.len()).sum();
        // Only a bundle near the whole atlas's size can outgrow it: look at it only then (the
        // size of the last one encoded is the guide; whole atlases change size slowly).
        // A quarter of the tiles or more: one image decodes far faster than hundreds.
        let many = changes.tiles.len() * 4 > self.bake.atlas.tile_count();
        let guide = self.served_atlas_bytes.load(Ordering::Relaxed);
        if changes.complete_reload || many || bytes * 2 > guide {
            let whole = self.atlas(AtlasFormat::png(self.default_exposure))?;
            // The whole atlas read after the tiles can only be newer: it is one state too.
            if changes.complete_reload || many || bytes >= whole.bytes.len() {
                return Ok(PngBundle {
                    version: whole.version,
                    since,
                    whole: Some(whole.bytes),
                    tiles: Vec::new(),
                });
            }
        }
        Ok(PngBundle {
            version: changes.version,
            since,
            whole: None,
            tiles: changes.tiles,
        })
    }

    /// A tile's EXR (f32, or f16 if `half`), encoded on its first request and kept.
    pub fn tile_exr(&self, tile: u32, half: bool) -> Result<Option<Encoded>, SessionError> {
        let Some((version, entry)) = self.tiles.tile(tile as usize) else {
            return Ok(None);
        };
        let cell = if half { &entry.exr_half } else { &entry.exr };
        let bytes = match cell.get() {
            Some(bytes) => bytes,
            None => {
                let size = self.bake.atlas.tile_size;
                let exr = encode::encode_exr(size, size, entry.rgba(), half).map_err(|source| {
                    SessionError::Encode {
                        what: format!("tile {tile} as EXR"),
                        source,
                    }
                })?;
                // Another reader may have set it first: both encoded the same tile alike.
                let _ = cell.set(exr);
                cell.get().map(Vec::as_slice).unwrap_or_default()
            }
        };
        Ok(Some(Encoded {
            version,
            content_version: entry.version,
            bytes: Bytes::copy_from_slice(bytes),
        }))
    }

    /// The store version and content version a whole-atlas request in `format` would be
    /// answered at, without encoding anything (for `If-None-Match`).
    pub fn atlas_versions(&self, format: AtlasFormat) -> (u64, u64) {
        self.page_versions(format, None)
    }

    /// `atlas_versions` of one page (None: the whole, stacked atlas).
    pub fn page_versions(&self, format: AtlasFormat, page: Option<u32>) -> (u64, u64) {
        let snapshot = self.tiles.snapshot();
        let (_, tiles) = self.region(page);
        let tiles = snapshot.tiles.get(tiles).unwrap_or_default();
        (snapshot.version, self.content_of(format, tiles))
    }

    /// The atlas of page `page` (None: the whole atlas, every page stacked) and its tiles: a
    /// page is whole rows of tiles, so its tiles are consecutive. A page past the last is
    /// empty (callers check `page < pages` first).
    fn region(&self, page: Option<u32>) -> (crate::scene::AtlasSpec, std::ops::Range<usize>) {
        let atlas = self.bake.atlas;
        match page {
            None => (atlas, 0..atlas.tile_count()),
            Some(page) => {
                let per_page = (atlas.tiles_x() * atlas.page_tiles_y()) as usize;
                let start = (page as usize * per_page).min(atlas.tile_count());
                let end = (start + per_page).min(atlas.tile_count());
                let rows = atlas.page_height();
                (
                    crate::scene::AtlasSpec::new(atlas.width, rows, atlas.tile_size),
                    start..end,
                )
            }
        }
    }

    /// Whether `format` is the served PNG: tile PNGs' exposure, whose whole atlas is made of
    /// the tiles' served pixels (so it is the same picture as the tiles, and within the
    /// tolerance of the exact state's encoding).
    fn is_served_png(&self, format: AtlasFormat) -> bool {
        format == AtlasFormat::png(self.default_exposure)
    }

    /// The version `format`'s whole atlas last changed at: the newest tile version in it
    /// (for the served PNG, the newest PNG version).
    fn content_of(&self, format: AtlasFormat, tiles: &[Arc<TileEntry>]) -> u64 {
        let newest = if self.is_served_png(format) {
            tiles.iter().map(|t| t.png_version).max()
        } else {
            tiles.iter().map(|t| t.version).max()
        };
        newest.unwrap_or(0)
    }

    /// The whole atlas, assembled from one snapshot of the tile store (never recomposited),
    /// encoded once per content version and format.
    pub fn atlas(&self, format: AtlasFormat) -> Result<Encoded, SessionError> {
        self.page_atlas(format, None)
    }

    /// `atlas` of one page (None: every page, stacked), cached per page.
    pub fn page_atlas(
        &self,
        format: AtlasFormat,
        page: Option<u32>,
    ) -> Result<Encoded, SessionError> {
        if let Some(cached) = self.cached_page_atlas(format, page) {
            return Ok(cached);
        }
        // One encode at a time: requests that missed together wait for the first one's
        // encoding (found in the cache below) instead of each making and holding a copy.
        let _one_encode = self
            .atlas_encode
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let snapshot = self.tiles.snapshot();
        let (atlas, range) = self.region(page);
        let tiles = snapshot.tiles.get(range).unwrap_or_default();
        let content = self.content_of(format, tiles);
        if let Some(cached) = self.cached(format, page, snapshot.version, content) {
            return Ok(cached);
        }
        self.atlas_encodes.fetch_add(1, Ordering::Relaxed);
        let key = (format, page);
        if self.is_served_png(format) {
            let pixels = served_pixels(atlas, tiles);
            let bytes = encode::encode_png_pixels(atlas.width, atlas.height, &pixels).map_err(
                |source| SessionError::Encode {
                    what: "the light map".into(),
                    source,
                },
            )?;
            if page.is_none() {
                self.served_atlas_bytes
                    .store(bytes.len(), Ordering::Relaxed);
            }
            return Ok(self.cache_atlas(key, snapshot.version, content, bytes));
        }
        let map = compose::assemble(
            atlas,
            &tiles.par_iter().map(|t| t.rgba()).collect::<Vec<_>>(),
        );
        let bytes = match format {
            AtlasFormat::Exr { half } => encode::encode_exr(map.width, map.height, &map.rgba, half),
            AtlasFormat::Png { exposure_bits } => encode::encode_png(
                map.width,
                map.height,
                &map.rgba,
                validate_exposure(f32::from_bits(exposure_bits))?,
            ),
        }
        .map_err(|source| SessionError::Encode {
            what: "the light map".into(),
            source,
        })?;
        Ok(self.cache_atlas(key, snapshot.version, content, bytes))
    }

    /// `page_atlas` if it is encoded for the current content already (cheap: no encoding is
    /// made, so an async caller may ask before handing the work to a thread).
    pub fn cached_page_atlas(&self, format: AtlasFormat, page: Option<u32>) -> Option<Encoded> {
        let snapshot = self.tiles.snapshot();
        let (_, range) = self.region(page);
        let tiles = snapshot.tiles.get(range).unwrap_or_default();
        self.cached(
            format,
            page,
            snapshot.version,
            self.content_of(format, tiles),
        )
    }

    /// Whole-atlas encodings made since the start (each request that found none cached and
    /// no other encoding it at the same time makes one).
    pub fn atlas_encodes(&self) -> u64 {
        self.atlas_encodes.load(Ordering::Relaxed)
    }

    /// The cached encoding of `format` and `page` at content version `content`, answered at
    /// state `version`.
    fn cached(
        &self,
        format: AtlasFormat,
        page: Option<u32>,
        version: u64,
        content: u64,
    ) -> Option<Encoded> {
        let cache = self.lock_atlas_cache();
        let cached = cache
            .get(&(format, page))
            .filter(|c| c.content_version == content)?;
        Some(Encoded {
            version,
            ..cached.clone()
        })
    }

    /// Keeps a whole-atlas encoding for its content version (newer ones win) and answers it.
    fn cache_atlas(&self, format: AtlasKey, version: u64, content: u64, bytes: Vec<u8>) -> Encoded {
        let encoded = Encoded {
            version,
            content_version: content,
            bytes: Bytes::from(bytes),
        };
        let mut cache = self.lock_atlas_cache();
        if cache.len() >= ATLAS_CACHE_FORMATS {
            cache.clear();
        }
        let newer_is_cached = cache
            .get(&format)
            .is_some_and(|c| c.content_version > content);
        if !newer_is_cached {
            cache.insert(format, encoded.clone());
        }
        encoded
    }

    fn lock_atlas_cache(&self) -> std::sync::MutexGuard<'_, HashMap<AtlasKey, Encoded>> {
        // The cache holds only finished encodings: a poisoned lock still holds valid ones.
        self.atlas_cache
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }
}

/// The tiles' served 8-bit RGBA put together into the whole atlas.
fn served_pixels(atlas: crate::scene::AtlasSpec, tiles: &[Arc<TileEntry>]) -> Vec<u8> {
    let (width, height, size) = (
        atlas.width as usize,
        atlas.height as usize,
        atlas.tile_size as usize,
    );
    let mut pixels = vec![0u8; width * height * 4];
    for (tile, entry) in tiles.iter().enumerate() {
        let (x0, y0) = atlas.tile_origin(tile as u32);
        let (x0, y0) = (x0 as usize, y0 as usize);
        let columns = width.saturating_sub(x0).min(size);
        for row in 0..size.min(height.saturating_sub(y0)) {
            let dst = ((y0 + row) * width + x0) * 4;
            let src = row * size * 4;
            if let Some(line) = entry.png_pixels.get(src..src + columns * 4) {
                pixels[dst..dst + columns * 4].copy_from_slice(line);
            }
        }
    }
    pixels
}
