//! Test fixtures of the Cycles comparison: a per-mesh folder of one mesh, as the oracle's
//! `cycles_bake.py --per-mesh` writes it.

use std::path::Path;

/// Only the covered texels' interiors count: a 12 × 12 map, covered on its left 8
/// columns, whose right 4 are far off; and a relative error of 0.05 is 0.05.
/// A per-mesh folder of one 8 × 8 mesh: covered where `covered(x, y)`, value `value`.
pub(super) fn per_mesh_dir(dir: &Path, value: impl Fn(usize, usize) -> f32) {
    std::fs::create_dir_all(dir).expect("dir");
    let mut rgba = Vec::new();
    for y in 0..8 {
        for x in 0..8 {
            let v = value(x, y);
            rgba.extend([v, v, v, if x < 7 { 1.0 } else { 0.0 }]);
        }
    }
    let exr = relight_core::encode::exr_codec::encode_exr(8, 8, &rgba, false).expect("exr");
    std::fs::write(dir.join("m.exr"), exr).expect("write");
    std::fs::write(
        dir.join("bake.json"),
        r#"{"meshes": {"m": {"file": "m.exr"}}}"#,
    )
    .expect("write");
}
