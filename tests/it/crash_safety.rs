//! A bake killed at any step of replacing an older one leaves a complete bake at the path:
//! the old one before the swap, the new one after it. `relight bake` is aborted (as `kill -9`
//! would stop it: no clean-up, no destructors) at every step `store::replace` names, with
//! the atomic exchange and with the two-rename fallback; each time the path loads whole, and
//! the next bake removes what the dead one left beside it.

use std::path::Path;
use std::process::Command;

use crate::support;
use relight_core::store::{self, replace};

/// `relight bake` of cornell into `out` with `seed`, and extra environment variables.
fn bake(cwd: &Path, out: &Path, seed: u32, env: &[(&str, &str)]) -> std::process::ExitStatus {
    let scene = support::repo_path("scenes/cornell.gltf");
    let mut command = Command::new(env!("CARGO_BIN_EXE_relight"));
    command
        .arg("bake")
        .arg(&scene)
        .arg("-o")
        .arg(out)
        .args([
            "--atlas-size",
            "64",
            "--subsamples",
            "1",
            "--area-samples",
            "1",
        ])
        .args(["--bounces", "0", "--seed", &seed.to_string()])
        .current_dir(cwd)
        .env_remove(replace::KILL_AT_VARIABLE)
        .env_remove(replace::NO_EXCHANGE_VARIABLE);
    for (key, value) in env {
        command.env(key, value);
    }
    command.output().expect("running relight bake").status
}

/// The names beside `out` that saves of it use.
fn leftovers(out: &Path) -> Vec<String> {
    let name = out
        .file_name()
        .expect("name")
        .to_string_lossy()
        .into_owned();
    std::fs::read_dir(out.parent().expect("parent"))
        .expect("listing")
        .filter_map(Result::ok)
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&format!(".{name}.")))
        .collect()
}

#[test]
fn a_bake_killed_at_any_step_leaves_a_whole_bake_in_place() {
    let dir = support::temp_dir();
    let out = dir.path().join("cornell.bake");
    assert!(bake(dir.path(), &out, 1, &[]).success());
    let mut seed = 1;
    for exchange in [true, false] {
        for step in replace::KILL_STEPS {
            // The aside step exists only on the two-rename path.
            if exchange && step == "aside" {
                continue;
            }
            let mut env = vec![(replace::KILL_AT_VARIABLE, step)];
            if !exchange {
                env.push((replace::NO_EXCHANGE_VARIABLE, "1"));
            }
            let old_seed = seed;
            let new_seed = seed + 1;
            let status = bake(dir.path(), &out, new_seed, &env);
            assert!(!status.success(), "{step}: the bake was to be killed");
            // Whatever the step, a complete bake is at the path (after `aside`, the loader
            // puts back the bake the dead save had moved away).
            let (_, manifest) =
                store::load(&out).unwrap_or_else(|e| panic!("{step} (exchange {exchange}): {e}"));
            let expected = if step == "swapped" {
                new_seed
            } else {
                old_seed
            };
            assert_eq!(
                manifest.options.seed, expected,
                "{step} (exchange {exchange}): the old bake before the swap, the new after"
            );
            seed = expected;
            // The dead bake may leave directories beside the path; the next save removes them.
            let next = seed + 1;
            assert!(bake(dir.path(), &out, next, &[]).success(), "{step}");
            assert_eq!(leftovers(&out), Vec::<String>::new(), "{step}: leftovers");
            let (_, manifest) = store::load(&out).expect("the next bake loads");
            assert_eq!(manifest.options.seed, next);
            seed = next;
        }
    }
}
