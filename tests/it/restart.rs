//! Nothing acknowledged is lost across restarts and kills: `relight serve` saves the state
//! before it answers a change and resumes from it; `kill -9` at random moments (eight of them)
//! loses no acknowledged change; versions keep counting; and no ETag ever names other bytes
//! after a restart than before. Also the library side: `--reset-state`, a state saved for another
//! bake, an unreadable state file, and a change that cannot be saved.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::support::{self, ServeProcess};
use relight_core::bake::{Bake, BakeOptions};
use relight_core::cache::Model;
use relight_core::live::{NamedChange, Persistence, Session, SessionError, StateFile};
use relight_core::state::Change;
use relight_core::store;

/// A small cornell bake saved in `dir` (64² atlas, direct light and one bounce).
fn saved_cornell(dir: &Path, options: &BakeOptions) -> (PathBuf, Bake) {
    let scene = support::load(&support::repo_path("scenes/cornell.gltf"), 64, 16);
    let baked = support::bake_scene(&scene, options);
    let bake_dir = dir.join("cornell.bake");
    let record = store::reuse::scene_record(Path::new("cornell.gltf"), &scene, &Default::default());
    store::save(&baked, record, &bake_dir).expect("saving the bake");
    (bake_dir, baked)
}

fn small_options() -> BakeOptions {
    BakeOptions {
        bounces: 1,
        ..support::fast_options()
    }
}

fn changeable_lights(baked: &Bake) -> Vec<String> {
    baked
        .lights
        .iter()
        .filter(|l| !l.is_static)
        .map(|l| l.name.clone())
        .collect()
}

/// Deterministic pseudo-random numbers (xorshift), so a failure can be replayed.
struct Dice(u64);

impl Dice {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

fn intensity_of(state: &serde_json::Value, light: &str) -> f64 {
    state["lights"][light]["intensity"][0]
        .as_f64()
        .unwrap_or_else(|| panic!("no intensity of {light} in {state}"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn acknowledged_changes_survive_kill_9_and_no_etag_names_other_bytes() {
    let dir = support::temp_dir();
    let (bake_dir, baked) = saved_cornell(dir.path(), &small_options());
    let lights = changeable_lights(&baked);
    let bake_arg = bake_dir.display().to_string();
    let args = ["--addr", "127.0.0.1:0", bake_arg.as_str()];
    let client = reqwest::Client::new();
    let mut dice = Dice(0x9e37_79b9_7f4a_7c15);
    let mut seen = Seen {
        values: HashMap::new(),
        version: 0,
        tagged: HashMap::new(),
        next_value: 1.0,
    };
    let (mut total_acknowledged, mut unanswered_kept) = (0, 0);
    let rounds = 8;
    for round in 0..rounds {
        let server = ServeProcess::start(dir.path(), &args);
        if !check_the_restarted_state(&client, &server, &lights, &mut seen, round).await {
            unanswered_kept += 1;
        }
        check_old_etags_get_the_tile_again(&client, &server, &seen, round).await;
        // Changes, acknowledged one by one, while a kill comes at a random moment.
        let pid = server.pid();
        let delay = Duration::from_millis(50 + dice.below(400));
        let killer = std::thread::spawn(move || {
            std::thread::sleep(delay);
            let _ = std::process::Command::new("kill")
                .arg("-9")
                .arg(pid.to_string())
                .status();
        });
        let sent = change_until_killed(&client, &server, &lights, &mut dice, &mut seen).await;
        killer.join().expect("killer thread");
        server.kill_hard();
        assert!(
            sent > 0,
            "round {round}: no change was acknowledged before the kill"
        );
        total_acknowledged += sent;
    }
    eprintln!(
        "{rounds} kills: {total_acknowledged} acknowledged changes all kept, {unanswered_kept} \
         saved-but-unanswered changes found on restart, {} ETags never reused",
        seen.tagged.len()
    );
    // A last clean start shows the last acknowledged state.
    let server = ServeProcess::start(dir.path(), &args);
    let state: serde_json::Value = client
        .get(server.url("/api/state"))
        .send()
        .await
        .expect("GET")
        .json()
        .await
        .expect("JSON");
    assert!(state["version"].as_u64().expect("version") >= seen.version);
    let (status, log) = server.interrupt();
    assert!(status.success(), "{log}");
    assert!(log.contains("resumed the state saved in"), "{log}");
}

/// What the kill rounds have been told so far.
struct Seen {
    /// What every light was last acknowledged at, and the version that acknowledged it.
    values: HashMap<String, f64>,
    version: u64,
    /// Every ETag seen (`path|etag`), and the bytes it came with.
    tagged: HashMap<String, Vec<u8>>,
    /// The intensity the next change sets (each change sets another).
    next_value: f64,
}

/// The state a restarted server starts from is the last acknowledged one, or one version on
/// with the change that was in flight when the last server was killed (then taken as
/// acknowledged). False in that second case.
async fn check_the_restarted_state(
    client: &reqwest::Client,
    server: &ServeProcess,
    lights: &[String],
    seen: &mut Seen,
    round: usize,
) -> bool {
    let state: serde_json::Value = client
        .get(server.url("/api/state"))
        .send()
        .await
        .expect("GET /api/state")
        .json()
        .await
        .expect("state JSON");
    let version = state["version"].as_u64().expect("version");
    // The one change that may have been in flight when the last server was killed.
    let in_flight = (round > 0).then_some(seen.next_value - 1.0);
    if version == seen.version {
        for (light, value) in &seen.values {
            assert_eq!(
                intensity_of(&state, light),
                *value,
                "round {round}: {light}"
            );
        }
        true
    } else {
        // Saved but not answered: it must be the last change sent, one version on.
        assert_eq!(version, seen.version + 1, "round {round}: {state}");
        let value = in_flight.expect("a change was in flight");
        assert!(
            lights.iter().any(|l| intensity_of(&state, l) == value),
            "round {round}: the unanswered change {value} is what moved the version"
        );
        for light in lights {
            seen.values
                .insert(light.clone(), intensity_of(&state, light));
        }
        seen.version = version;
        false
    }
}

/// Old ETags get the tile again, never a 304 for what is now other content.
async fn check_old_etags_get_the_tile_again(
    client: &reqwest::Client,
    server: &ServeProcess,
    seen: &Seen,
    round: usize,
) {
    for key in seen.tagged.keys() {
        let (path, etag) = key.split_once('|').expect("path|etag");
        let response = client
            .get(server.url(path))
            .header("If-None-Match", etag)
            .send()
            .await
            .expect("conditional GET");
        assert_eq!(response.status(), 200, "round {round}: {path} {etag}");
    }
}

/// Changes, acknowledged one by one, until the server is gone (killed); a tile read now and
/// then, its ETag and bytes remembered. Returns how many were acknowledged.
async fn change_until_killed(
    client: &reqwest::Client,
    server: &ServeProcess,
    lights: &[String],
    dice: &mut Dice,
    seen: &mut Seen,
) -> usize {
    let mut sent = 0;
    loop {
        let light = &lights[dice.below(lights.len() as u64) as usize];
        let value = seen.next_value;
        seen.next_value += 1.0;
        let answer = client
            .patch(server.url(&format!("/api/lights/{light}")))
            .header("Content-Type", "application/json")
            .body(serde_json::json!({ "intensity": [value, value, value] }).to_string())
            .timeout(Duration::from_secs(10))
            .send()
            .await;
        let Ok(response) = answer else { break };
        if response.status() != 200 {
            break;
        }
        let Ok(applied) = response.json::<serde_json::Value>().await else {
            break;
        };
        seen.values.insert(light.clone(), value);
        seen.version = applied["version"].as_u64().expect("version");
        sent += 1;
        // Read a tile now and then: its ETag and bytes are remembered.
        if sent % 3 == 0 {
            let path = format!("/api/tiles/{}/{}.png", dice.below(4), dice.below(4));
            if let Ok(response) = client.get(server.url(&path)).send().await {
                let etag = response
                    .headers()
                    .get("etag")
                    .and_then(|v| v.to_str().ok())
                    .map(str::to_string);
                if let (Some(etag), Ok(bytes)) = (etag, response.bytes().await) {
                    let first = seen
                        .tagged
                        .entry(format!("{path}|{etag}"))
                        .or_insert_with(|| bytes.to_vec());
                    assert_eq!(*first, bytes.to_vec(), "{path}: {etag} named two images");
                }
            }
        }
    }
    sent
}

/// Ctrl-C and start again: the state and version are back; `--reset-state` starts from the
/// scene's lights with the next version, so no version names two states.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_clean_restart_resumes_and_reset_state_starts_over() {
    let dir = support::temp_dir();
    let (bake_dir, baked) = saved_cornell(dir.path(), &small_options());
    let light = changeable_lights(&baked)[0].clone();
    let bake_arg = bake_dir.display().to_string();
    let client = reqwest::Client::new();
    let get_state = |server: &ServeProcess| {
        let request = client.get(server.url("/api/state"));
        async move {
            request
                .send()
                .await
                .expect("GET")
                .json::<serde_json::Value>()
                .await
                .expect("JSON")
        }
    };
    let server = ServeProcess::start(dir.path(), &["--addr", "127.0.0.1:0", &bake_arg]);
    for value in [2.0, 3.0] {
        let response = client
            .patch(server.url(&format!("/api/lights/{light}")))
            .header("Content-Type", "application/json")
            .body(
                serde_json::json!({ "intensity": [value, value, value], "on": false }).to_string(),
            )
            .send()
            .await
            .expect("PATCH");
        assert_eq!(response.status(), 200);
    }
    let before = get_state(&server).await;
    let (status, log) = server.interrupt();
    assert!(status.success(), "{log}");
    assert!(StateFile::beside(&bake_dir).is_file());

    let server = ServeProcess::start(dir.path(), &["--addr", "127.0.0.1:0", &bake_arg]);
    let after = get_state(&server).await;
    assert_eq!(after, before, "the restarted server serves the saved state");
    let (_, log) = server.interrupt();
    assert!(log.contains("resumed the state saved in"), "{log}");

    let server = ServeProcess::start(
        dir.path(),
        &["--addr", "127.0.0.1:0", "--reset-state", &bake_arg],
    );
    let reset = get_state(&server).await;
    assert_eq!(reset["version"], before["version"].as_u64().unwrap() + 1);
    assert_eq!(reset["lights"][&light]["on"], true);
    assert_eq!(intensity_of(&reset, &light), 1.0);
    let (_, log) = server.interrupt();
    assert!(log.contains("--reset-state"), "{log}");
}

/// A direct-light cornell saved in `dir`, its first changeable light, and where its state
/// file goes.
fn direct_cornell_and_state_path(dir: &Path) -> (Bake, String, PathBuf) {
    let options = BakeOptions {
        bounces: 0,
        ..support::fast_options()
    };
    let (_, baked) = saved_cornell(dir, &options);
    let light = changeable_lights(&baked)[0].clone();
    (baked, light, dir.join("state.json"))
}

fn change(name: &str, change: Change) -> Vec<NamedChange> {
    vec![NamedChange::new(name, change)]
}

#[test]
fn the_library_resumes_by_name_and_refuses_what_it_cannot_save() {
    let dir = support::temp_dir();
    let (baked, light, path) = direct_cornell_and_state_path(dir.path());
    let object = baked.objects[0].name.clone();
    let open = |bake: Bake, reset: bool| {
        let file = StateFile::new(&path, &bake);
        Session::open(bake, Model::Exact, None, Persistence::File { file, reset })
    };

    let (session, restored) = open(baked.clone(), false).expect("first start");
    assert!(restored.is_none());
    session
        .apply(&change(&light, Change::LightIntensity([4.0, 2.0, 1.0])))
        .expect("change");
    let applied = session
        .apply(&change(&object, Change::ObjectVisible(false)))
        .expect("change");
    assert_eq!(applied.version, 2);
    let epoch = session.epoch().to_string();
    let saved_state = session.current().state.clone();
    drop(session);

    let (session, restored) = open(baked.clone(), false).expect("second start");
    let restored = restored.expect("a saved state");
    assert!(!restored.other_bake && restored.dropped.is_empty());
    assert_eq!(session.current().version, 2);
    assert_eq!(session.current().state, saved_state, "bit for bit");
    assert_ne!(session.epoch(), epoch, "every start draws a new epoch");
    drop(session);

    // Another bake of the same scene (other options): kept by name, at a new version.
    let mut rebaked = baked.clone();
    rebaked.options.seed += 1;
    let (session, restored) = open(rebaked, false).expect("start on another bake");
    assert!(restored.expect("saved").other_bake);
    assert_eq!(session.current().version, 3);
    assert_eq!(session.current().state, saved_state);
    drop(session);

    // A change that cannot be made durable is refused, and nothing moves.
    let (session, _) = open(baked.clone(), false).expect("start");
    let version_before = session.current().version;
    let tiles_before = session.tiles().snapshot();
    std::fs::remove_file(&path).expect("remove the state file");
    std::fs::create_dir(&path).expect("a directory where the state file was");
    let error = session
        .apply(&change(&light, Change::LightOn(false)))
        .expect_err("the state cannot be saved");
    assert!(matches!(error, SessionError::Persist(_)), "{error}");
    assert!(error.to_string().contains("state.json"), "{error}");
    assert_eq!(
        session.current().version,
        version_before,
        "the version did not move"
    );
    assert_eq!(session.tiles().version(), tiles_before.version);
    drop(session);
    std::fs::remove_dir(&path).expect("remove the directory");

    // A state file that is not one: a clear error naming --reset-state; the reset starts.
    std::fs::write(&path, b"{\"format\": \"relight-state\", \"lights\": 7}").expect("write");
    let error = open(baked.clone(), false)
        .err()
        .expect("an unreadable state");
    assert!(
        error.to_string().contains("--reset-state") && error.to_string().contains("state.json"),
        "{error}"
    );
    let (session, _) = open(baked, true).expect("--reset-state starts anyway");
    assert_eq!(session.current().version, 0);
}

/// A state file at the last version there is: the state is served, but no change (and no
/// reset) can take a version, so each is refused by name and nothing moves; versions never
/// wrap to 0.
#[test]
fn versions_never_go_back_not_even_at_the_last_one() {
    let dir = support::temp_dir();
    let (baked, light, path) = direct_cornell_and_state_path(dir.path());
    let initial =
        relight_core::state::LightingState::initial(baked.lights.len(), baked.objects.len());
    StateFile::new(&path, &baked)
        .write(&baked, u64::MAX, &initial)
        .expect("a state file at the last version");
    let open = |reset: bool| {
        let file = StateFile::new(&path, &baked);
        Session::open(
            baked.clone(),
            Model::Exact,
            None,
            Persistence::File { file, reset },
        )
    };
    let (session, _) = open(false).expect("the saved state is served");
    assert_eq!(session.current().version, u64::MAX);
    let refused = session
        .apply(&change(&light, Change::LightOn(false)))
        .expect_err("no version is left for a change");
    assert!(matches!(refused, SessionError::VersionsExhausted(u64::MAX)));
    assert!(refused.to_string().contains("--state-file"), "{refused}");
    assert_eq!(session.current().version, u64::MAX);
    assert_eq!(
        session.current().state,
        initial,
        "a refused change moves nothing"
    );
    drop(session);
    let reset = open(true).err().expect("a reset needs a version too");
    assert!(
        matches!(reset, SessionError::VersionsExhausted(u64::MAX)),
        "{reset}"
    );
}
