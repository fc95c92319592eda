//! The light colours (linear RGB) the shipped scenes, `cornell` and `gallery`, share: for
//! emissive panels, point lamps and spots.

pub(crate) const WARM_WHITE: [f32; 3] = [1.0, 0.85, 0.65];
pub(crate) const LAMP_COLOR: [f32; 3] = [1.0, 0.9, 0.75];
pub(crate) const WHITE: [f32; 3] = [1.0, 1.0, 1.0];
