//! The clap argument groups several commands share: scene overrides, bake options, and the
//! state-and-output pair of `compose` and `rebake`; and `serve`'s network settings.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;

use relight_core::bake::BakeOptions;
use relight_core::encode;
use relight_core::lightmap::LightMap;
use relight_core::scene::{SceneOverrides, UvLayout, UvSource};
use relight_server::{ServeConfig, Token, TOKEN_ENV};

#[derive(Args, Clone)]
pub struct SceneArgs {
    /// Exactly these mesh nodes are toggleable (replaces the file's marks; empty for none).
    #[arg(long, value_delimiter = ',', num_args = 0..)]
    toggleable: Option<Vec<String>>,
    /// Exactly these lights are static (replaces the file's marks; empty for none).
    #[arg(long = "static", value_delimiter = ',', num_args = 0..)]
    static_lights: Option<Vec<String>>,
    /// Atlas side in texels (default: the scene's relight_atlas_size, else 512; for eval, 256,
    /// or 64 with --quick).
    #[arg(long)]
    atlas_size: Option<u32>,
    /// Tile side in texels (default: the scene's relight_tile_size, else 32).
    #[arg(long)]
    tile_size: Option<u32>,
    /// atlas (TEXCOORD_1 is one shared atlas) or per_mesh (one UV square per mesh, packed).
    #[arg(long)]
    uv_layout: Option<UvLayout>,
    /// Light-map UVs: texcoord1 (the file's only; meshes without are refused) or auto (unwrap
    /// every mesh). Default: the file's where every mesh has TEXCOORD_1, else the meshes
    /// without it are unwrapped.
    #[arg(long)]
    uv: Option<UvSource>,
    /// Texel density of unwrapped meshes, in texels per scene unit, the same everywhere
    /// (default: the highest at which every chart fits one page). Charts that do not fit
    /// one page at it go on as many pages as they need; refused, naming the density that
    /// fits, if one chart is larger than a page.
    #[arg(long, value_name = "TEXELS")]
    texels_per_unit: Option<f32>,
    /// Lay unwrapped meshes out on K atlas pages of --atlas-size², at the highest texel
    /// density that fits K pages (instead of the highest that fits one).
    #[arg(long, value_name = "K", conflicts_with = "texels_per_unit")]
    pages: Option<u32>,
}

impl SceneArgs {
    pub fn overrides(&self) -> SceneOverrides {
        let clean = |list: &Option<Vec<String>>| {
            list.as_ref()
                .map(|names| names.iter().filter(|n| !n.is_empty()).cloned().collect())
        };
        SceneOverrides {
            toggleable: clean(&self.toggleable),
            static_lights: clean(&self.static_lights),
            atlas_size: self.atlas_size,
            tile_size: self.tile_size,
            uv_layout: self.uv_layout,
            uv: self.uv,
            texels_per_unit: self.texels_per_unit,
            pages: self.pages,
        }
    }
}

#[derive(Args, Clone)]
pub struct BakeArgs {
    /// Sub-texel samples per side (n² per texel).
    #[arg(long, default_value_t = BakeOptions::default().subsamples)]
    subsamples: u32,
    /// Samples per sub-texel sample of every area light.
    #[arg(long, default_value_t = BakeOptions::default().area_samples)]
    area_samples: u32,
    /// Samples of a directional light with an angular radius.
    #[arg(long, default_value_t = BakeOptions::default().directional_samples)]
    directional_samples: u32,
    #[arg(long, default_value_t = BakeOptions::default().seed)]
    seed: u32,
    /// Texels of dilation into chart gutters.
    #[arg(long, default_value_t = BakeOptions::default().dilation)]
    dilation: u32,
    /// Drop term tiles whose peak is at most this fraction of their light's peak (0 keeps all).
    #[arg(long, default_value_t = 0.0)]
    prune: f32,
    /// Diffuse bounces of indirect light (0: direct light only).
    #[arg(long, default_value_t = BakeOptions::default().bounces)]
    bounces: u32,
    /// Bounce rays per indirect cell.
    #[arg(long, default_value_t = BakeOptions::default().indirect_samples)]
    indirect_samples: u32,
    /// Side, in texels, of the atlas blocks indirect cells are cut from.
    #[arg(long, default_value_t = BakeOptions::default().indirect_cell)]
    indirect_cell: u32,
    /// Side of the centred square a texel's sub-texel samples cover, as a fraction of the
    /// texel (1: its whole area; 0.5: what Blender's bake covers).
    #[arg(long, default_value_t = BakeOptions::default().texel_footprint)]
    texel_footprint: f32,
}

impl BakeArgs {
    pub fn options(&self) -> BakeOptions {
        BakeOptions {
            subsamples: self.subsamples,
            area_samples: self.area_samples,
            directional_samples: self.directional_samples,
            seed: self.seed,
            dilation: self.dilation,
            prune_threshold: self.prune,
            bounces: self.bounces,
            indirect_samples: self.indirect_samples,
            indirect_cell: self.indirect_cell,
            texel_footprint: self.texel_footprint,
            ..BakeOptions::default()
        }
    }
}

/// A state to produce and where to write its light map.
#[derive(Args, Clone)]
pub struct StateOutput {
    /// NAME.FIELD=VALUE: lamp.on=false, box_a.visible=false, ceiling.intensity=2,1.5,1
    #[arg(long = "set")]
    pub sets: Vec<String>,
    /// .exr (linear) or .png (tone-mapped)
    #[arg(short, long)]
    output: PathBuf,
    #[command(flatten)]
    output_args: OutputArgs,
}

#[derive(Args, Clone)]
struct OutputArgs {
    /// EXR as f16 (values above 65504 clamp to it).
    #[arg(long)]
    half: bool,
    /// PNG exposure multiplier (default: the median lit texel maps to 0.5).
    #[arg(long)]
    exposure: Option<f32>,
}

impl StateOutput {
    /// Refuses an output that cannot be written (not .exr or .png) or a bad exposure before
    /// any work is done.
    pub fn check(&self) -> Result<()> {
        let extension = self
            .output
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if !matches!(extension.as_deref(), Some("exr" | "png")) {
            bail!(
                "the output {} must end in .exr or .png",
                self.output.display()
            );
        }
        if let Some(e) = self.output_args.exposure {
            if encode::Exposure::new(e).is_none() {
                bail!("--exposure {e} must be a positive number");
            }
        }
        Ok(())
    }

    /// Writes `map` as EXR or PNG by the output's extension, and says so on stderr.
    pub fn write(&self, map: &LightMap) -> Result<()> {
        let (output, args) = (&self.output, &self.output_args);
        let exposure = match args.exposure {
            Some(e) if encode::Exposure::new(e).is_some() => e,
            Some(e) => bail!("--exposure {e} must be a positive number"),
            None => encode::auto_exposure(&map.rgba),
        };
        encode::write_lightmap(map, output, args.half, exposure)
            .with_context(|| format!("writing {}", output.display()))?;
        eprintln!("wrote {}", output.display());
        Ok(())
    }
}

/// `serve`'s network settings: who may change the state, how many connections, how long.
#[derive(Args, Clone)]
pub struct HttpArgs {
    /// File holding the bearer token every change must carry (trimmed; at least 16 bytes).
    /// Without it, the environment variable RELIGHT_TOKEN; a non-loopback --addr needs one.
    #[arg(long, value_name = "PATH")]
    token_file: Option<PathBuf>,
    /// Another name the Host header may carry (repeatable): NAME (any port) or NAME:PORT.
    #[arg(long = "allow-host", value_name = "NAME")]
    allowed_hosts: Vec<String>,
    /// An origin whose pages may call the API (repeatable), e.g. https://app.example: CORS
    /// headers for it, and its changes accepted. None by default.
    #[arg(long = "cors-origin", value_name = "ORIGIN")]
    cors_origins: Vec<String>,
    /// Connections open at once; past it the oldest idle one is closed, or the new one.
    #[arg(long, default_value_t = relight_server::DEFAULT_MAX_CONNECTIONS)]
    max_connections: usize,
    /// Seconds a client has to send a request's headers (and to keep an idle connection).
    #[arg(long, value_name = "SECONDS", default_value_t = relight_server::DEFAULT_TIMEOUT.as_secs())]
    header_timeout: u64,
    /// Seconds a change's body has to arrive in (408 after).
    #[arg(long, value_name = "SECONDS", default_value_t = relight_server::DEFAULT_TIMEOUT.as_secs())]
    body_timeout: u64,
}

impl HttpArgs {
    /// The server's configuration for `addr`, refused (before anything is baked) if it must
    /// not start so: a non-loopback address without a token, a bad name or origin.
    pub fn config(&self, addr: std::net::SocketAddr) -> Result<ServeConfig> {
        let token = match &self.token_file {
            Some(path) => Some(Token::from_file(path).map_err(anyhow::Error::msg)?),
            None => match std::env::var(TOKEN_ENV) {
                Ok(text) => {
                    Some(Token::new(&text).map_err(|e| anyhow::anyhow!("{}: {e}", TOKEN_ENV))?)
                }
                Err(std::env::VarError::NotPresent) => None,
                Err(e) => bail!("{}: {e}", TOKEN_ENV),
            },
        };
        let config = ServeConfig {
            token,
            allowed_hosts: self.allowed_hosts.clone(),
            cors_origins: self.cors_origins.clone(),
            max_connections: self.max_connections,
            header_timeout: std::time::Duration::from_secs(self.header_timeout),
            body_timeout: std::time::Duration::from_secs(self.body_timeout),
        };
        if let Some(reason) = config.refusal(addr) {
            bail!("{reason}");
        }
        Ok(config)
    }
}

/// `--addr`: an IP address and port, or a host name and port resolved now (an IPv4 address
/// first, where the name has one, as `localhost` usually has both).
pub fn socket_address(text: &str) -> std::result::Result<std::net::SocketAddr, String> {
    use std::net::ToSocketAddrs;
    if let Ok(address) = text.parse() {
        return Ok(address);
    }
    let resolved: Vec<std::net::SocketAddr> = text
        .to_socket_addrs()
        .map_err(|e| format!("{text:?} is not HOST:PORT that resolves here: {e}"))?
        .collect();
    resolved
        .iter()
        .find(|a| a.is_ipv4())
        .or(resolved.first())
        .copied()
        .ok_or_else(|| format!("{text:?} resolves to no address"))
}

#[cfg(test)]
mod tests {
    use super::socket_address;

    #[test]
    fn an_address_may_name_its_host() {
        let ip = socket_address("127.0.0.1:8090").expect("an IP address");
        assert_eq!(ip.to_string(), "127.0.0.1:8090");
        let named = socket_address("localhost:8090").expect("localhost resolves");
        assert!(named.ip().is_loopback() && named.port() == 8090, "{named}");
        assert!(named.is_ipv4(), "IPv4 first where the name has it: {named}");
        for bad in [
            "localhost",
            "no-such-host.invalid:80",
            "127.0.0.1:99999",
            "",
        ] {
            let error = socket_address(bad).expect_err(bad);
            assert!(error.contains(&format!("{bad:?}")), "{bad}: {error}");
        }
    }
}
