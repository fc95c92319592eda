//! Edges of what a surface sees: cells are cut where the first bounce's gather jumps, so
//! bounced light keeps an edge that direct light does not show.

use crate::support;

use std::ops::Sub;

use relight_core::bake::BakeOptions;
use relight_scenegen::{quad_facing, SceneBuilder, Transform};

use super::{add_room, mesh_texels, rgb, total_and_direct, write};

/// A 4 × 2.5 × 4 m white room lit by a one-sided 1 m panel hung 1 cm under its ceiling,
/// facing down. The ceiling gets no direct light; over the panel it sees only the panel's
/// black back, beside it the lit room, so its bounced light jumps at the panel's outline.
/// With 8² cells cut only where direct light jumps, the cells over the outline gave both
/// sides one value (the ring round cornell_area's panel was most of its error against
/// Cycles). Cut where the gather jumps, the ceiling's bounced light round the outline is
/// close to a bake on 2² cells everywhere, on both sides of it, with a tenth of the cells.
#[test]
fn the_ceiling_round_a_hung_panel_gets_the_bounced_light_of_fine_cells() {
    let mut builder = SceneBuilder::new();
    let white = builder.material("white", [0.8, 0.8, 0.8, 1.0]);
    add_room(&mut builder, "", [4.0, 2.5, 4.0], [0.0; 3], white);
    let glow = builder.emissive_material("glow", [0.8; 4], [1.0; 3], 200.0, false);
    let panel = builder.mesh("panel", &quad_facing(1.0, 1.0, [0.0, -1.0, 0.0]), glow);
    builder.node("panel", panel, Transform::at([0.0, 2.49, 0.0]), None);
    let case = write(&builder);
    let scene = support::load(&case.path, 256, 16);
    let options = |indirect_cell| BakeOptions {
        subsamples: 1,
        area_samples: 16,
        bounces: 2,
        indirect_samples: 256,
        indirect_cell,
        ..BakeOptions::default()
    };
    let coarse = support::bake_scene(&scene, &options(8));
    let fine = support::bake_scene(&scene, &options(2));
    let cells = |bake: &relight_core::bake::Bake| {
        bake.indirect
            .as_ref()
            .expect("bounced light")
            .field
            .cell_count()
    };
    let bounced = |bake| {
        let (total, direct) = total_and_direct(bake);
        move |texel: usize| (rgb(&total, texel)[1] - rgb(&direct, texel)[1]) as f64
    };
    let (coarse_bounced, fine_bounced) = (bounced(&coarse), bounced(&fine));
    // The ceiling within 0.4 m of the panel's outline (its UV spans the 4 m ceiling; the
    // outline is at 0.5 ± 0.125), on each side of it: (inside, outside).
    let mut bands: [Vec<usize>; 2] = [Vec::new(), Vec::new()];
    for (texel, uv) in mesh_texels(&coarse, "ceiling") {
        let off = uv[0].sub(0.5).abs().max(uv[1].sub(0.5).abs()) - 0.125;
        if off.abs() < 0.1 {
            bands[usize::from(off > 0.0)].push(texel);
        }
    }
    let mut report = Vec::new();
    for band in &bands {
        assert!(band.len() > 200, "{} texels in a band", band.len());
        let (mut squared, mut coarse_sum, mut fine_sum) = (0.0f64, 0.0f64, 0.0f64);
        for &t in band {
            let (c, f) = (coarse_bounced(t), fine_bounced(t));
            squared += (c - f) * (c - f);
            coarse_sum += c;
            fine_sum += f;
        }
        let mean = fine_sum / band.len() as f64;
        let rel_rmse = (squared / band.len() as f64).sqrt() / mean;
        report.push((mean, coarse_sum / fine_sum, rel_rmse));
    }
    println!(
        "ceiling round the panel, (fine cells' bounced lux, coarse/fine, relative RMSE) inside \
         the outline {:.3?}, outside {:.3?}; cells {} against {}",
        report[0],
        report[1],
        cells(&coarse),
        cells(&fine)
    );
    // Without the gather's cut (measured): inside 1.98× the fine cells' light, relative
    // RMSE 1.47; outside 0.913×, 0.134. With it: 1.14×, 0.51 and 0.98×, 0.052. Inside, the
    // light is a few lux over the black back, so relative errors are large.
    let [(inside_mean, inside_ratio, inside_rmse), (outside_mean, outside_ratio, outside_rmse)] =
        [report[0], report[1]];
    assert!(inside_mean > 0.5 && outside_mean > 5.0, "{report:?}");
    assert!(
        (inside_ratio - 1.0).abs() < 0.25 && inside_rmse < 0.8,
        "inside the outline, 8² cells miss the edge: {:?}",
        report[0]
    );
    assert!(
        (outside_ratio - 1.0).abs() < 0.05 && outside_rmse < 0.09,
        "outside the outline, 8² cells miss the edge: {:?}",
        report[1]
    );
    // The cut is local: far fewer cells than 2² everywhere.
    assert!(
        cells(&coarse) * 4 < cells(&fine),
        "{} cells against {}",
        cells(&coarse),
        cells(&fine)
    );
}
