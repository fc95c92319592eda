//! A sharded bake of gallery through a real Slurm cluster (`deploy/slurm/submit.sh`: a job
//! array of direct shards, the layout job after it, a job array of bounce shards after that,
//! a merge job last), byte for byte the one-machine bake. Opt-in, as it needs a running cluster:
//!
//!     deploy/slurm/local-cluster.sh install && deploy/slurm/local-cluster.sh start
//!     cargo test --test it slurm -- --ignored
//!     deploy/slurm/local-cluster.sh stop
//!
//! (`.ci/run` does this.)

use std::process::Command;

use crate::support::{assert_same_bake, repo_path, temp_dir};

#[test]
#[ignore = "needs a Slurm cluster: deploy/slurm/local-cluster.sh start, then --ignored"]
fn gallery_baked_as_slurm_shards_is_the_one_machine_bake() {
    let sinfo = Command::new("sinfo").args(["-h", "-o", "%t"]).output();
    let up = sinfo.as_ref().is_ok_and(|o| {
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .any(|state| ["idle", "mix", "alloc"].contains(&state.trim()))
    });
    assert!(
        up,
        "no Slurm node is up (sinfo: {sinfo:?}); start one with deploy/slurm/local-cluster.sh start"
    );
    let dir = temp_dir();
    let scene = repo_path("scenes/gallery.gltf");
    let options = ["--atlas-size", "256"];
    let sharded = dir.path().join("sharded.bake");
    let submitted = Command::new("bash")
        .arg(repo_path("deploy/slurm/submit.sh"))
        .arg("--wait")
        .arg(&scene)
        .arg("4")
        .arg(&sharded)
        .args(options)
        .env("RELIGHT", env!("CARGO_BIN_EXE_relight"))
        .current_dir(dir.path())
        .output()
        .expect("submit.sh runs");
    let logs = dir.path().join("sharded.bake.shards");
    let log = |name: &str| std::fs::read_to_string(logs.join(name)).unwrap_or_default();
    assert!(
        submitted.status.success(),
        "the Slurm jobs failed: {}\n{}\nmerge log: {}",
        String::from_utf8_lossy(&submitted.stdout),
        String::from_utf8_lossy(&submitted.stderr),
        log("merge.log")
    );
    // Four direct tasks and four bounce tasks ran, each its own shard.
    for stage in ["direct", "bounce"] {
        for index in 0..4 {
            assert!(
                log(&format!("{stage}-{index}.log"))
                    .contains(&format!("traced {stage} shard {index}/4")),
                "{stage} task {index}: {}",
                log(&format!("{stage}-{index}.log"))
            );
        }
    }
    // The cells were laid out once, and every bounce shard traced with them.
    assert!(
        log("layout.log").contains("laid out the cells (stage layout)"),
        "layout task: {}",
        log("layout.log")
    );
    for index in 0..4 {
        assert!(
            log(&format!("bounce-{index}.log")).contains("laid out in cells.layout"),
            "bounce task {index} laid the cells out itself"
        );
    }
    let whole = dir.path().join("whole.bake");
    let baked = Command::new(env!("CARGO_BIN_EXE_relight"))
        .arg("bake")
        .arg(&scene)
        .arg("-o")
        .arg(&whole)
        .args(options)
        .current_dir(dir.path())
        .output()
        .expect("relight bake runs");
    assert!(
        baked.status.success(),
        "{}",
        String::from_utf8_lossy(&baked.stderr)
    );
    assert_same_bake(
        &whole,
        &sharded,
        "baked through Slurm against the one-machine bake",
    );
}
