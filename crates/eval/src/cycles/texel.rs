//! What a Cycles bake's texel is, seen from relight: the patch of surface it averages over
//! (its footprint, which `eval::run` gives relight's bake too on the atlas layout) and the
//! unit it stores (lux per texel value), so both bakers' atlases compare texel by texel.

/// The footprint of a Blender Cycles bake's texel, as a fraction of the texel's side (see
/// `BakeOptions::texel_footprint`): Blender jitters its samples over the central half.
pub const CYCLES_TEXEL_FOOTPRINT: f32 = 0.5;

/// Lux per Cycles texel: the oracle's DIFFUSE bake stores E/π in Blender watts, 683 lm/W
/// (`cycles_bake.py`'s UNITS), so E [lx] = texel · 683 · π.
pub const LUX_PER_CYCLES_TEXEL: f64 = 683.0 * std::f64::consts::PI;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cycles::fixtures::per_mesh_dir;
    use crate::measure::compare_atlases;

    #[test]
    fn atlas_comparison_is_texel_by_texel_in_lux() {
        let root =
            std::env::temp_dir().join(format!("relight-cycles-atlas-{}", std::process::id()));
        let (reference, candidate) = (root.join("ref"), root.join("cand"));
        // The reference in Cycles texels (1 = 683π lx), relight's atlas in lux, 5 % low
        // inside; relight has no alpha of its own (its A says nothing to the comparison).
        per_mesh_dir(&reference, |_, _| 1.0);
        per_mesh_dir(&candidate, |x, _| {
            if x < 5 {
                0.95 * LUX_PER_CYCLES_TEXEL as f32
            } else {
                0.0
            }
        });
        let (rel_rmse, ratio) = compare_atlases(
            &candidate.join("m.exr"),
            1.0,
            &reference.join("m.exr"),
            LUX_PER_CYCLES_TEXEL,
            None,
            None,
        )
        .expect("compares");
        let mismatched = compare_atlases(
            &candidate.join("m.exr"),
            1.0,
            &reference.join("m.exr"),
            1.0,
            None,
            None,
        )
        .expect("compares");
        std::fs::remove_dir_all(&root).ok();
        assert!((rel_rmse - 0.05).abs() < 1e-5, "{rel_rmse}");
        assert!((ratio - 0.95).abs() < 1e-5, "{ratio}");
        // The same images without the unit: wildly off, so the scale is what made it agree.
        assert!(mismatched.1 > 1000.0, "{mismatched:?}");
    }
}
