//! What the bounded in-test fuzzers share: a seeded generator, the budget (`Budget`: a
//! minimum count of inputs, then a time, then a maximum count), a guard that runs one input on its own thread with the default
//! 2 MiB stack under `catch_unwind` and a timeout (so a panic, a stack overflow's abort would
//! be caught by the harness running the test binary, and a hang is reported, not waited for),
//! and structure-blind mutations of JSON values and of bytes.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

use serde_json::Value;

/// xorshift64* seeded through splitmix64: small, fast and the same everywhere.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        Rng((z ^ (z >> 31)) | 1)
    }
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    pub fn chance(&mut self, percent: u64) -> bool {
        self.next() % 100 < percent
    }
    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// How much a fuzzer runs. At least `min_inputs` (`RELIGHT_FUZZ_MIN_INPUTS`), however slow the
/// machine, so a loaded machine still tries that many inputs and a pass means the same
/// everywhere; past that, on until `seconds` (`RELIGHT_FUZZ_SECONDS`) are spent, but never more
/// than `max_inputs` (`RELIGHT_FUZZ_MAX_INPUTS`; a `RELIGHT_FUZZ_SECONDS` given without it lifts
/// the default maximum, so a long run runs its whole time). No assertion reads the clock: time
/// only lets a fast machine try more.
pub struct Budget {
    started: Instant,
    seconds: Duration,
    min_inputs: u64,
    max_inputs: u64,
}

impl Budget {
    /// The budget from the environment, or these defaults; it starts now.
    pub fn new(default_seconds: f64, default_min_inputs: u64, default_max_inputs: u64) -> Budget {
        let given_seconds = std::env::var("RELIGHT_FUZZ_SECONDS")
            .ok()
            .and_then(|s| s.trim().parse::<f64>().ok())
            .filter(|s| s.is_finite() && *s >= 0.0);
        let seconds = given_seconds.unwrap_or(default_seconds);
        let default_max_inputs = match given_seconds {
            Some(_) => u64::MAX,
            None => default_max_inputs,
        };
        let count = |name: &str, default: u64| {
            std::env::var(name)
                .ok()
                .and_then(|s| s.trim().parse::<u64>().ok())
                .unwrap_or(default)
        };
        let min_inputs = count("RELIGHT_FUZZ_MIN_INPUTS", default_min_inputs);
        Budget {
            started: Instant::now(),
            seconds: Duration::from_secs_f64(seconds),
            min_inputs,
            max_inputs: count("RELIGHT_FUZZ_MAX_INPUTS", default_max_inputs).max(min_inputs),
        }
    }

    /// Whether to try another input after `ran`.
    pub fn more(&self, ran: u64) -> bool {
        ran < self.min_inputs || (ran < self.max_inputs && self.started.elapsed() < self.seconds)
    }

    /// Seconds since the budget started, for the summary line.
    pub fn elapsed_seconds(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// The inputs a pass stands for (what the summary line is checked against).
    pub fn min_inputs(&self) -> u64 {
        self.min_inputs
    }
}

/// The base seed: `RELIGHT_FUZZ_SEED`, or `default`.
pub fn base_seed(default: u64) -> u64 {
    std::env::var("RELIGHT_FUZZ_SEED")
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(default)
}

/// How one input went.
pub enum Outcome<T> {
    Returned(T),
    Panicked(String),
    Hung,
}

/// Runs `work` on a thread with the default stack, catching a panic and giving up after
/// `hang` (the thread is then left behind: the test fails anyway).
pub fn guarded<T: Send + 'static>(
    hang: Duration,
    work: impl FnOnce() -> T + Send + 'static,
) -> Outcome<T> {
    let (sender, receiver) = std::sync::mpsc::channel();
    let spawned = std::thread::Builder::new()
        .stack_size(2 << 20)
        .spawn(move || {
            let result = catch_unwind(AssertUnwindSafe(work));
            let _ = sender.send(result);
        });
    if let Err(error) = spawned {
        return Outcome::Panicked(format!("could not start the worker thread: {error}"));
    }
    match receiver.recv_timeout(hang) {
        Ok(Ok(value)) => Outcome::Returned(value),
        Ok(Err(payload)) => Outcome::Panicked(
            payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "a panic".into()),
        ),
        Err(_) => Outcome::Hung,
    }
}

/// Numbers that break code written for sane ones.
const NASTY_NUMBERS: [f64; 14] = [
    0.0,
    -1.0,
    1.0,
    0.5,
    -0.0,
    255.0,
    65_536.0,
    4_294_967_295.0,
    4_294_967_296.0,
    1e9,
    1e300,
    -1e300,
    9_007_199_254_740_993.0,
    18_446_744_073_709_551_615.0,
];

/// Every JSON pointer into `value` (the root is ""), depth first.
pub fn pointers(value: &Value, at: String, out: &mut Vec<String>) {
    match value {
        Value::Object(map) => {
            for (key, child) in map {
                let escaped = key.replace('~', "~0").replace('/', "~1");
                pointers(child, format!("{at}/{escaped}"), out);
            }
        }
        Value::Array(items) => {
            for (index, child) in items.iter().enumerate() {
                pointers(child, format!("{at}/{index}"), out);
            }
        }
        _ => {}
    }
    out.push(at);
}

/// One structure-blind change somewhere in `value`: a number made nasty, a value replaced by
/// another type, a key or element deleted, an element duplicated, an array emptied.
pub fn mutate_json(value: &mut Value, rng: &mut Rng) {
    let mut all = Vec::new();
    pointers(value, String::new(), &mut all);
    let pointer = rng.pick(&all).clone();
    let (parent_pointer, last) = match pointer.rsplit_once('/') {
        Some((parent, last)) => (
            parent.to_string(),
            Some(last.replace("~1", "/").replace("~0", "~")),
        ),
        None => (String::new(), None),
    };
    match rng.below(6) {
        // Delete it from its parent.
        0 if last.is_some() => {
            let key = last.unwrap_or_default();
            match value.pointer_mut(&parent_pointer) {
                Some(Value::Object(map)) => {
                    map.remove(&key);
                }
                Some(Value::Array(items)) => {
                    if let Ok(index) = key.parse::<usize>() {
                        if index < items.len() {
                            items.remove(index);
                        }
                    }
                }
                _ => {}
            }
        }
        // Duplicate an array element.
        1 => {
            if let Some(Value::Array(items)) = value.pointer_mut(&parent_pointer) {
                if !items.is_empty() {
                    let index = rng.below(items.len());
                    let copy = items[index].clone();
                    items.insert(index, copy);
                }
            }
        }
        _ => {
            let replacement = match rng.below(8) {
                0 => Value::Null,
                1 => Value::Bool(rng.chance(50)),
                2 => Value::String("laser".into()),
                3 => Value::Array(Vec::new()),
                4 => Value::Object(Default::default()),
                _ => {
                    let nasty = *rng.pick(&NASTY_NUMBERS);
                    match serde_json::Number::from_f64(nasty) {
                        Some(n) if nasty.fract() != 0.0 || nasty.abs() > 1.8e19 => Value::Number(n),
                        _ if nasty >= 0.0 => Value::from(nasty as u64),
                        _ => Value::from(nasty as i64),
                    }
                }
            };
            if let Some(target) = value.pointer_mut(&pointer) {
                *target = replacement;
            }
        }
    }
}

/// One change to raw bytes: bits flipped, cut short, grown, a range duplicated, a word
/// overwritten with 0, 0xffffffff or a large length.
pub fn mutate_bytes(bytes: &mut Vec<u8>, rng: &mut Rng) {
    if bytes.is_empty() {
        bytes.push(rng.next() as u8);
        return;
    }
    let at = rng.below(bytes.len());
    match rng.below(5) {
        0 => bytes[at] ^= 1 << rng.below(8),
        1 => bytes.truncate(at),
        2 => bytes.extend(std::iter::repeat_n(rng.next() as u8, 1 + rng.below(64))),
        3 => {
            let end = (at + 1 + rng.below(64)).min(bytes.len());
            let copy = bytes[at..end].to_vec();
            bytes.splice(at..at, copy);
        }
        _ => {
            let word: u32 = *rng.pick(&[0, u32::MAX, 0x7fff_ffff, 1 << 20, 3]);
            for (offset, byte) in word.to_le_bytes().into_iter().enumerate() {
                if let Some(slot) = bytes.get_mut(at + offset) {
                    *slot = byte;
                }
            }
        }
    }
}
