//! The command line end to end, as a user runs it: bake, compose (EXR and PNG, both models),
//! rebake, export, inspect, on the shipped cornell scene at a small atlas; and the errors a
//! user sees for bad flags.

use crate::support;

use std::path::Path;
use std::process::Output;

fn relight(args: &[&str]) -> Output {
    support::run_relight(args)
}

fn ok(args: &[&str]) -> String {
    let output = relight(args);
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success(),
        "relight {args:?} failed:\n{}\n{stdout}",
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

fn read_exr(path: &Path) -> relight_core::lightmap::LightMap {
    let (width, height, rgba) =
        relight_core::encode::decode_exr(&std::fs::read(path).unwrap()).unwrap();
    relight_core::lightmap::LightMap {
        width,
        height,
        rgba,
    }
}

#[test]
fn bake_compose_rebake_export_inspect() {
    let dir = support::temp_dir();
    let dir = dir.path();
    let scene = support::repo_path("scenes/cornell.gltf")
        .to_string_lossy()
        .into_owned();
    let sample_flags = [
        "--atlas-size",
        "128",
        "--tile-size",
        "16",
        "--area-samples",
        "4",
    ];

    let mut args = vec!["bake", scene.as_str(), "-o"];
    let bake_dir = out_path(dir, "cornell.bake");
    args.push(&bake_dir);
    args.extend(sample_flags);
    let summary = ok(&args);
    assert!(
        summary.contains("shadow rays") && summary.contains("4 toggleable objects"),
        "{summary}"
    );

    let (composed, reference) = compose_and_rebake_agree(dir, &scene, &bake_dir, &sample_flags);
    check_alpha_is_coverage(&bake_dir, &composed, &reference);
    check_compare(dir, &bake_dir, &composed, &reference);
    check_png_half_export_and_inspect(dir, &bake_dir);
}

/// `DIR/name`, as an argument.
fn out_path(dir: &Path, name: &str) -> String {
    dir.join(name).to_string_lossy().into_owned()
}

/// A state composed from the bake and rebaked from the scene agree through the command line;
/// returns the two EXR files (composed, rebaked).
fn compose_and_rebake_agree(
    dir: &Path,
    scene: &str,
    bake_dir: &str,
    sample_flags: &[&str],
) -> (String, String) {
    let sets = [
        "--set",
        "lamp.on=false",
        "--set",
        "box_a.visible=false",
        "--set",
        "ceiling.intensity=2,1.5,1",
    ];
    let composed = out_path(dir, "state.exr");
    let mut args = vec!["compose", bake_dir, "-o", composed.as_str()];
    args.extend(sets);
    ok(&args);
    let reference = out_path(dir, "ref.exr");
    let mut args = vec!["rebake", scene, "-o", reference.as_str()];
    args.extend(sets);
    args.extend(sample_flags);
    ok(&args);
    let (worst, _) = support::worst_relative_error(
        &read_exr(Path::new(&reference)),
        &read_exr(Path::new(&composed)),
        1e-6,
    );
    assert!(
        worst <= 1e-5,
        "compose and rebake disagree through the CLI: {worst}"
    );
    (composed, reference)
}

/// The EXR's alpha is coverage: 1 on charts and their gutters, 0 where no chart is and on the
/// hidden box's texels, in the composed and the rebaked map alike.
fn check_alpha_is_coverage(bake_dir: &str, composed: &str, reference: &str) {
    let (baked, _) = relight_core::store::load(Path::new(bake_dir)).expect("the bake loads");
    let box_a = baked
        .meshes
        .iter()
        .position(|m| m.name == "box_a")
        .expect("box_a") as u32;
    for map in [
        read_exr(Path::new(composed)),
        read_exr(Path::new(reference)),
    ] {
        let mut empty = 0;
        for (texel, &mesh) in baked.texel_mesh.iter().enumerate() {
            let alpha = map.rgba[texel * 4 + 3];
            let expected = if mesh == u32::MAX || mesh == box_a {
                0.0
            } else {
                1.0
            };
            assert_eq!(alpha, expected, "texel {texel} of mesh {mesh}");
            empty += (mesh == u32::MAX) as usize;
        }
        assert!(empty > 0, "the atlas has texels no chart covers");
    }
}

/// `relight compare`: eval's measure between two light maps. A map against itself is 0 and 1;
/// every modifiable light doubled is a ratio of means above 1.5 (static light stays); a
/// Cycles reference's texels are 683·π lux each (and a Cycles candidate's); a missing or
/// unreadable map is named.
fn check_compare(dir: &Path, bake_dir: &str, composed: &str, reference: &str) {
    let compared = ok(&["compare", composed, reference]);
    assert!(
        compared.contains("relative RMSE 0.0000, ratio of means 1.0000"),
        "{compared}"
    );
    let initial = out_path(dir, "initial.exr");
    ok(&["compose", bake_dir, "-o", &initial]);
    let doubled = out_path(dir, "doubled.exr");
    ok(&[
        "compose",
        bake_dir,
        "-o",
        &doubled,
        "--set",
        "ceiling.intensity=2,2,2",
        "--set",
        "lamp.intensity=2,2,2",
        "--set",
        "spot.intensity=2,2,2",
    ]);
    let ratio = |text: &str| -> f64 {
        text.split("ratio of means ")
            .nth(1)
            .and_then(|rest| rest.split_whitespace().next())
            .and_then(|number| number.parse().ok())
            .unwrap_or_else(|| panic!("no ratio of means in {text}"))
    };
    let compared = ok(&["compare", &doubled, &initial]);
    assert!(
        ratio(&compared) > 1.5 && ratio(&compared) <= 2.0 + 1e-4,
        "{compared}"
    );
    let compared = ok(&["compare", &initial, &initial, "--cycles"]);
    let expected = 1.0 / (683.0 * std::f64::consts::PI);
    assert!((ratio(&compared) - expected).abs() < 1e-6, "{compared}");
    // Both in Cycles' unit: the same scale on both sides.
    let compared = ok(&[
        "compare",
        &doubled,
        &initial,
        "--cycles",
        "--cycles-candidate",
    ]);
    assert!(
        ratio(&compared) > 1.5 && ratio(&compared) <= 2.0 + 1e-4,
        "{compared}"
    );
    check_two_references(&initial, &doubled);
    let not_exr = out_path(dir, "not_an.exr");
    std::fs::write(&not_exr, "not an image").expect("a file");
    for bad in [out_path(dir, "missing.exr"), not_exr] {
        let output = relight(&["compare", &bad, &initial]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            !output.status.success() && stderr.contains(&bad),
            "{stderr}"
        );
    }
}

/// `relight compare --second-reference`: one reference given twice has no noise, and the
/// error against the truth is then the plain RMSE; a candidate equal to one of two references
/// is at 0 from the truth by the cross term, and the references' noise is their RMS
/// difference over √2. A missing second reference is named; it excludes `--mask`.
fn check_two_references(initial: &str, doubled: &str) {
    let number_after = |text: &str, label: &str| -> f64 {
        text.split(label)
            .nth(1)
            .and_then(|rest| rest.split_whitespace().next())
            .and_then(|number| number.trim_end_matches(';').parse().ok())
            .unwrap_or_else(|| panic!("no {label:?} in {text}"))
    };
    let twice = ok(&["compare", doubled, initial, "--second-reference", initial]);
    let plain = number_after(&twice, "relative RMSE ");
    assert!(plain > 0.3, "{twice}");
    assert_eq!(number_after(&twice, "against the truth "), plain, "{twice}");
    assert_eq!(
        number_after(&twice, "each reference's noise "),
        0.0,
        "{twice}"
    );
    let pair = ok(&["compare", initial, initial, "--second-reference", doubled]);
    assert_eq!(number_after(&pair, "against the truth "), 0.0, "{pair}");
    let noise = number_after(&pair, "each reference's noise ");
    // "relative RMSE 0.0000 against …initial.exr, 0.3… against …doubled.exr; …"
    let apart = number_after(&pair, ", ");
    assert!((noise - apart / 2f64.sqrt()).abs() < 2e-4, "{pair}");
    let output = relight(&[
        "compare",
        initial,
        initial,
        "--second-reference",
        "missing.exr",
    ]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success() && stderr.contains("missing.exr"),
        "{stderr}"
    );
    let output = relight(&[
        "compare",
        initial,
        initial,
        "--second-reference",
        doubled,
        "--mask",
        initial,
    ]);
    assert!(!output.status.success());
}

/// A PNG composed with the poster's model at an exposure, an f16 EXR, the export's layers
/// and `inspect`'s summary.
fn check_png_half_export_and_inspect(dir: &Path, bake_dir: &str) {
    let png = out_path(dir, "state.png");
    ok(&[
        "compose",
        bake_dir,
        "--model",
        "paper",
        "--exposure",
        "0.01",
        "-o",
        &png,
    ]);
    let (w, h, _) = relight_core::encode::decode_png(&std::fs::read(&png).unwrap()).unwrap();
    assert_eq!((w, h), (128, 128));
    let half = out_path(dir, "half.exr");
    ok(&["compose", bake_dir, "--half", "-o", &half]);
    assert_eq!(read_exr(Path::new(&half)).width, 128);

    let layers = out_path(dir, "layers.exr");
    ok(&["export", bake_dir, "-o", &layers]);
    let image = exr::prelude::read_all_data_from_file(&layers).expect("export is a readable EXR");
    let names: Vec<String> = image
        .layer_data
        .iter()
        .filter_map(|l| l.attributes.layer_name.as_ref().map(|n| n.to_string()))
        .collect();
    assert!(
        names.contains(&"B".to_string()) && names.contains(&"C(lamp)".to_string()),
        "{names:?}"
    );
    assert!(
        names.iter().any(|n| n.starts_with("S(box_a->")),
        "{names:?}"
    );

    let inspect = ok(&["inspect", bake_dir]);
    assert!(
        inspect.contains("lamp") && inspect.contains("memory by term kind"),
        "{inspect}"
    );
}

/// `relight eval SCENE -o OUT --quick --cycles-python <a file> --oracle ORACLE EXTRA…`, which
/// must fail: its stderr.
fn refused_quick_eval_with_oracle(
    scene: &str,
    out: &Path,
    oracle: &Path,
    extra: &[&str],
) -> String {
    let (out, oracle) = (out.to_string_lossy(), oracle.to_string_lossy());
    let mut args = vec![
        "eval",
        scene,
        "-o",
        &out,
        "--quick",
        "--cycles-python",
        env!("CARGO_BIN_EXE_relight"),
        "--oracle",
        &oracle,
    ];
    args.extend(extra);
    let output = relight(&args);
    assert!(!output.status.success(), "relight {args:?} succeeded");
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn bad_flags_are_explained() {
    let dir = support::temp_dir();
    let dir = dir.path();
    let scene = support::repo_path("scenes/cornell.gltf")
        .to_string_lossy()
        .into_owned();
    check_bad_sets_are_named(dir, &scene);
    check_bad_outputs_and_bake_flags_are_refused(dir, &scene);
    check_the_cycles_comparison_is_checked_first(dir, &scene);
    check_a_reference_of_another_run_is_named(dir, &scene);
}

/// A light that does not exist, and an object named as a light (the answer says which field
/// an object has).
fn check_bad_sets_are_named(dir: &Path, scene: &str) {
    let output = relight(&[
        "rebake",
        scene,
        "--atlas-size",
        "64",
        "--set",
        "nope.on=false",
        "-o",
        &dir.join("x.exr").to_string_lossy(),
    ]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("no light named \"nope\""), "{stderr}");
    let output = relight(&[
        "rebake",
        scene,
        "--atlas-size",
        "64",
        "--set",
        "box_a.on=false",
        "-o",
        &dir.join("x.exr").to_string_lossy(),
    ]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success() && stderr.contains("box_a.visible=false"),
        "{stderr}"
    );
}

/// An output that cannot be written is refused before anything is loaded or composed (the
/// missing bake and scene are not what the error names); a missing bake, `--subsamples 0`
/// and bad texel footprints are refused, and a refused bake writes nothing.
fn check_bad_outputs_and_bake_flags_are_refused(dir: &Path, scene: &str) {
    for command in ["compose", "rebake"] {
        let output = relight(&[
            command,
            &dir.join("missing").to_string_lossy(),
            "-o",
            &dir.join("x.jpg").to_string_lossy(),
        ]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            !output.status.success() && stderr.contains("must end in .exr or .png"),
            "{command}: {stderr}"
        );
        assert!(!dir.join("x.jpg").exists());
    }
    let output = relight(&[
        "compose",
        &dir.join("missing.bake").to_string_lossy(),
        "-o",
        "x.exr",
    ]);
    assert!(
        !output.status.success()
            && String::from_utf8_lossy(&output.stderr).contains("not a directory")
    );
    let output = relight(&[
        "bake",
        scene,
        "-o",
        &dir.join("a.bake").to_string_lossy(),
        "--subsamples",
        "0",
    ]);
    assert!(String::from_utf8_lossy(&output.stderr).contains("subsamples 0"));
    assert!(
        !dir.join("a.bake").exists(),
        "a refused bake writes nothing"
    );
    for footprint in ["0", "1.5", "NaN"] {
        let output = relight(&[
            "bake",
            scene,
            "-o",
            &dir.join("a.bake").to_string_lossy(),
            "--texel-footprint",
            footprint,
        ]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            !output.status.success() && stderr.contains("texel footprint"),
            "{footprint}: {stderr}"
        );
        assert!(!dir.join("a.bake").exists());
    }
}

/// The Cycles comparison is checked before anything runs: a python that does not exist, and
/// an oracle folder without its scripts, are named, and no report is begun.
fn check_the_cycles_comparison_is_checked_first(dir: &Path, scene: &str) {
    let eval_out = dir.join("eval");
    let no_python = dir.join("no-python");
    let eval_with = |extra: &[&str]| {
        let mut args = vec![
            "eval",
            scene,
            "-o",
            eval_out.to_str().expect("a UTF-8 temp path"),
            "--quick",
            "--cycles-python",
            no_python.to_str().expect("a UTF-8 temp path"),
        ];
        args.extend(extra);
        relight(&args)
    };
    // The oracle's scripts are not relight's: there is no default folder to find them in.
    let output = eval_with(&[]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success() && stderr.contains("needs --oracle DIR"),
        "{stderr}"
    );
    let output = eval_with(&["--oracle", dir.to_str().expect("a UTF-8 temp path")]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success()
            && stderr.contains("--cycles-python")
            && stderr.contains("no-python"),
        "{stderr}"
    );
    let stderr = refused_quick_eval_with_oracle(scene, &eval_out, dir, &[]);
    assert!(stderr.contains("cycles_bake.py"), "{stderr}");
    assert!(!eval_out.exists(), "a refused eval writes nothing");
}

/// A reused reference baked for another run is named before anything runs: the other layout
/// (a per-mesh folder for the default atlas layout), other bounces (the quick run bakes 3),
/// another atlas size (the quick run's is 64²); and spot penumbrae left out on the per-mesh
/// layout.
fn check_a_reference_of_another_run_is_named(dir: &Path, scene: &str) {
    let eval_out = dir.join("eval");
    let oracle = dir.join("oracle");
    let reference = dir.join("reference");
    for folder in [&oracle, &reference] {
        std::fs::create_dir_all(folder).expect("a folder");
    }
    for script in ["cycles_bake.py", "atlas_vs_meshes.py"] {
        std::fs::write(oracle.join(script), "").expect("a script");
    }
    for (listing, named) in [
        (
            r#"{"mode": "per-mesh", "res": 128, "samples": 1024, "bounces": 0, "meshes": {}}"#,
            ["per-mesh bake", "atlas layout"],
        ),
        (
            r#"{"mode": "atlas", "res": 64, "samples": 1024, "bounces": 0}"#,
            ["0 bounces", "--bounces"],
        ),
        (
            r#"{"mode": "atlas", "res": 128, "samples": 1024, "bounces": 3}"#,
            ["128² texels", "--atlas-size"],
        ),
    ] {
        std::fs::write(reference.join("bake.json"), listing).expect("a listing");
        let stderr = refused_quick_eval_with_oracle(
            scene,
            &eval_out,
            &oracle,
            &["--cycles-reference", &reference.to_string_lossy()],
        );
        assert!(
            named.iter().all(|words| stderr.contains(words)),
            "{listing}: {stderr}"
        );
        assert!(!eval_out.exists(), "a refused eval writes nothing");
    }
    // Leaving spot penumbrae out is a texel-by-texel matter: not on the per-mesh layout.
    let stderr = refused_quick_eval_with_oracle(
        scene,
        &eval_out,
        &oracle,
        &["--cycles-inner-cones", "--cycles-layout", "per-mesh"],
    );
    assert!(stderr.contains("--cycles-inner-cones"), "{stderr}");
    assert!(!eval_out.exists(), "a refused eval writes nothing");
}

/// `serve` takes its address before anything else: with the port taken it fails at once,
/// naming the address, before it looks for the scene or writes a state file.
#[test]
fn serve_binds_before_it_bakes_or_resumes() {
    let dir = support::temp_dir();
    let taken = std::net::TcpListener::bind("127.0.0.1:0").expect("a port");
    let address = taken.local_addr().expect("its address").to_string();
    let state = dir.path().join("state.json");
    let output = relight(&[
        "serve",
        &dir.path().join("missing.gltf").to_string_lossy(),
        "--addr",
        &address,
        "--state-file",
        &state.to_string_lossy(),
    ]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success() && stderr.contains(&format!("listening on {address}")),
        "{stderr}"
    );
    assert!(
        !stderr.contains("missing.gltf"),
        "the address is checked first: {stderr}"
    );
    assert!(!state.exists(), "no state file is written");
}
