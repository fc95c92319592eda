//! Buffer and image URIs are read only as data URIs or regular files inside the scene's
//! folder: absolute paths, `..` escapes, symbolic links leading out, devices and named pipes
//! are refused naming the URI and the reason, within a bounded time (a FIFO hung the load,
//! /dev/zero read until memory ran out). The scene file itself must be a regular file.

use std::path::{Path, PathBuf};
use std::time::Duration;

use relight_core::scene::{load_scene, Scene, SceneError, SceneOverrides};
use serde_json::json;

use super::small_scene;
use crate::support;

/// Runs `f` on a thread of its own and returns what it returns, or fails the test if it takes
/// more than ten seconds (what a hang looks like).
fn within_ten_seconds<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    let (send, receive) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = send.send(f());
    });
    receive
        .recv_timeout(Duration::from_secs(10))
        .expect("the load finished within ten seconds (it hung)")
}

fn load(path: &Path) -> Result<Scene, SceneError> {
    let path = path.to_path_buf();
    within_ten_seconds(move || load_scene(&path, &SceneOverrides::default()))
}

/// `root/scene/scene.gltf` (+ `scene.bin`) and `root/secret.bin`, a copy of the buffer outside
/// the scene's folder: were it read, the scene would load.
fn layout(root: &Path) -> PathBuf {
    let folder = root.join("scene");
    std::fs::create_dir(&folder).unwrap();
    let path = folder.join("scene.gltf");
    small_scene(true).write_gltf(&path).unwrap();
    std::fs::copy(folder.join("scene.bin"), root.join("secret.bin")).unwrap();
    path
}

fn edit(path: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    edit(&mut json);
    std::fs::write(path, serde_json::to_vec(&json).unwrap()).unwrap();
}

fn with_buffer_uri(path: &Path, uri: &str) -> Result<Scene, SceneError> {
    edit(path, |json| json["buffers"][0]["uri"] = json!(uri));
    load(path)
}

/// Asserts `result` is a `BadBuffer` error naming `uri` and the reason.
fn assert_refused(result: Result<Scene, SceneError>, uri: &str, reason: &str) {
    let error = match result {
        Ok(_) => panic!("buffer '{uri}' should be refused"),
        Err(error) => error,
    };
    let text = error.to_string();
    println!("{uri}: {text}");
    assert!(
        matches!(error, SceneError::BadBuffer { buffer: 0, .. }),
        "{text}"
    );
    assert!(
        text.contains(uri) && text.contains(reason),
        "{text} should name '{uri}' and '{reason}'"
    );
}

#[test]
fn absolute_paths_and_escapes_from_the_folder_are_refused() {
    let dir = support::temp_dir();
    let path = layout(dir.path());
    let secret = dir.path().join("secret.bin");
    for uri in [
        "/etc/passwd",
        "/dev/zero",
        secret.to_str().unwrap(),
        "%2Fetc%2Fpasswd",
    ] {
        assert_refused(with_buffer_uri(&path, uri), uri, "absolute path");
    }
    for uri in ["../secret.bin", "sub/../../secret.bin", "..%2Fsecret.bin"] {
        std::fs::create_dir_all(path.parent().unwrap().join("sub")).unwrap();
        assert_refused(
            with_buffer_uri(&path, uri),
            uri,
            "outside the scene's folder",
        );
    }
    assert_refused(
        with_buffer_uri(&path, "file:///etc/passwd"),
        "file:///etc/passwd",
        "not a local file",
    );
    // `..` that stays inside the folder is fine.
    assert!(with_buffer_uri(&path, "sub/../scene.bin").is_ok());
}

#[cfg(unix)]
#[test]
fn symbolic_links_out_of_the_folder_are_refused() {
    let dir = support::temp_dir();
    let path = layout(dir.path());
    let folder = path.parent().unwrap();
    std::os::unix::fs::symlink(dir.path().join("secret.bin"), folder.join("link.bin")).unwrap();
    assert_refused(
        with_buffer_uri(&path, "link.bin"),
        "link.bin",
        "outside the scene's folder",
    );
    std::os::unix::fs::symlink("/dev/zero", folder.join("zero.bin")).unwrap();
    assert_refused(
        with_buffer_uri(&path, "zero.bin"),
        "zero.bin",
        "resolves to /dev/zero",
    );
    // A link that stays inside is followed.
    std::os::unix::fs::symlink("scene.bin", folder.join("inner.bin")).unwrap();
    assert!(with_buffer_uri(&path, "inner.bin").is_ok());
}

/// Makes a named pipe with the system's `mkfifo`; `false` (and a note) if there is none.
fn mkfifo(path: &Path) -> bool {
    match std::process::Command::new("mkfifo").arg(path).status() {
        Ok(status) if status.success() => true,
        outcome => {
            println!("skipping the named-pipe case: mkfifo failed ({outcome:?})");
            false
        }
    }
}

#[test]
fn named_pipes_and_directories_in_the_folder_are_refused_without_hanging() {
    let dir = support::temp_dir();
    let path = layout(dir.path());
    let folder = path.parent().unwrap();
    std::fs::create_dir(folder.join("dir.bin")).unwrap();
    assert_refused(with_buffer_uri(&path, "dir.bin"), "dir.bin", "a directory");
    if mkfifo(&folder.join("pipe.bin")) {
        assert_refused(
            with_buffer_uri(&path, "pipe.bin"),
            "pipe.bin",
            "a named pipe (FIFO)",
        );
    }
}

#[test]
fn a_scene_file_that_is_not_a_regular_file_is_refused() {
    let dir = support::temp_dir();
    let pipe = dir.path().join("scene.gltf");
    let mut candidates = vec![(PathBuf::from("/dev/zero"), "a character device")];
    if mkfifo(&pipe) {
        candidates.push((pipe, "a named pipe (FIFO)"));
    }
    candidates.push((dir.path().to_path_buf(), "a directory"));
    for (path, what) in candidates {
        let error = load(&path).expect_err("refused");
        let text = error.to_string();
        assert!(matches!(error, SceneError::BadSceneFile { .. }), "{text}");
        assert!(
            text.contains(&path.display().to_string()) && text.contains(what),
            "{text}"
        );
    }
}

#[test]
fn buffers_longer_than_declared_and_escaped_names_load() {
    let dir = support::temp_dir();
    let path = layout(dir.path());
    let folder = path.parent().unwrap();
    // A file longer than byteLength is allowed; only byteLength bytes are read.
    let mut data = std::fs::read(folder.join("scene.bin")).unwrap();
    data.extend_from_slice(&[0xAB; 1000]);
    std::fs::write(folder.join("scene.bin"), &data).unwrap();
    let plain = load(&path).unwrap();
    // An escape at the very end of the URI is decoded (it was left as is before).
    std::fs::rename(folder.join("scene.bin"), folder.join("sceneA")).unwrap();
    let escaped = with_buffer_uri(&path, "scene%41").unwrap();
    assert_eq!(plain.triangles.len(), escaped.triangles.len());
    for (a, b) in plain.triangles.iter().zip(&escaped.triangles) {
        assert_eq!(a.positions, b.positions);
    }
}

#[test]
fn image_uris_are_confined_the_same_way() {
    let dir = support::temp_dir();
    let path = layout(dir.path());
    let folder = path.parent().unwrap().to_path_buf();
    let with_image = |uri: &str| {
        edit(&path, |json| {
            json["images"] = json!([{ "uri": uri }]);
            json["textures"] = json!([{ "source": 0 }]);
            json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] =
                json!({ "index": 0 });
        });
        load(&path)
    };
    std::fs::write(dir.path().join("secret.png"), b"not really a png").unwrap();
    let mut cases = vec![
        ("../secret.png", "outside the scene's folder"),
        ("/etc/passwd", "absolute path"),
    ];
    if mkfifo(&folder.join("pipe.png")) {
        cases.push(("pipe.png", "a named pipe"));
    }
    for (uri, reason) in cases {
        let error = with_image(uri).expect_err("refused");
        let text = error.to_string();
        assert!(
            matches!(error, SceneError::BadImage { image: 0, .. }),
            "{text}"
        );
        assert!(text.contains(uri) && text.contains(reason), "{text}");
    }
    // An unreadable texture inside the folder is still only a note.
    std::fs::write(folder.join("broken.png"), b"not really a png").unwrap();
    let scene = with_image("broken.png").unwrap();
    assert!(
        scene.report.notes.iter().any(|n| n.contains("not used")),
        "{:?}",
        scene.report.notes
    );
    // So is a missing one, in every command: the bake and `serve` load it with the factor
    // (noted), and `unwrap` writes the file with the image left as a reference (noted).
    let scene = with_image("missing.png").unwrap();
    assert!(
        scene
            .report
            .notes
            .iter()
            .any(|n| n.contains("not used") && n.contains("missing.png")),
        "{:?}",
        scene.report.notes
    );
    let written = dir.path().join("written.glb");
    let unwrapped = support::run_relight([
        "unwrap".as_ref(),
        path.as_os_str(),
        "-o".as_ref(),
        written.as_os_str(),
        "--uv".as_ref(),
        "auto".as_ref(),
    ]);
    let stdout = String::from_utf8_lossy(&unwrapped.stdout);
    assert!(
        unwrapped.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&unwrapped.stderr)
    );
    assert!(stdout.contains("kept as a reference"), "{stdout}");
    assert!(stdout.contains("not used"), "{stdout}");
    load_scene(&written, &SceneOverrides::default()).expect("the written file loads");
}

/// A scene file or image over its size limit is refused without being read (both are sparse
/// files here: reading them would take seconds and gigabytes).
#[test]
fn files_over_the_size_limits_are_refused_unread() {
    let dir = support::temp_dir();
    let path = layout(dir.path());
    let huge = dir.path().join("huge.gltf");
    std::fs::File::create(&huge)
        .unwrap()
        .set_len((2 << 30) + 1)
        .unwrap();
    let error = load(&huge).expect_err("refused");
    assert!(
        matches!(&error, SceneError::BadSceneFile { .. })
            && error.to_string().contains("larger than 2048 MiB"),
        "{error}"
    );
    let folder = path.parent().unwrap();
    std::fs::File::create(folder.join("huge.png"))
        .unwrap()
        .set_len((256 << 20) + 1)
        .unwrap();
    edit(&path, |json| {
        json["images"] = json!([{ "uri": "huge.png" }]);
        json["textures"] = json!([{ "source": 0 }]);
        json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({ "index": 0 });
    });
    let error = load(&path).expect_err("refused");
    assert!(
        matches!(&error, SceneError::BadImage { image: 0, .. })
            && error
                .to_string()
                .contains("'huge.png' is larger than 256 MiB"),
        "{error}"
    );
}
