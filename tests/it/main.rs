//! The integration tests, as one test binary (one link of the crate instead of thirteen):
//! one module per area, and `support` for what they share.
//!
//! Run one area with its module name as the filter: `cargo test --test it http_api`.

mod support;

mod alpha_mask;
mod bad_input;
mod bake_cornell;
mod bake_units;
mod base_colour;
mod bounce;
mod browser;
mod cache_sequence;
mod cli;
mod compressed;
mod crash_safety;
mod emissive_texture;
mod eval;
mod export;
mod fuzz_bake;
mod fuzz_gltf;
mod http_api;
mod http_concurrency;
mod http_guard;
mod layering;
mod near_field;
mod pages;
mod ray_skip;
mod restart;
mod scene_loading;
mod serve_bake_cache;
mod shard;
mod shard_layout;
mod shipped_scenes;
mod slurm;
mod stability;
mod unwrap;
mod unwrap_bad_uv;
mod unwrap_density;
mod unwrap_file;
