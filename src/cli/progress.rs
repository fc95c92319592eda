//! Progress on stderr: the bake's (a bar on a terminal, lines in a log) and the eval bar.
//!
//! A bake that runs for minutes under Slurm or Kubernetes writes to a log, not a terminal,
//! where a bar draws nothing. There the bake writes a line at its start, at every tenth of
//! its work and at least every `LOG_EVERY`, each with the stage, the share done, the time
//! spent and an estimate of the time left (elapsed × left / done).

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Units are tiles of direct light, then as many again for bounced light's cells
/// (`bake::progress_units`).
const BAKE_TEMPLATE: &str = "baking {bar:40} {pos}/{len}  {elapsed} (eta {eta})";
/// The estimate takes every step as equal: eval's steps are not, so it is a rough guide.
const EVAL_TEMPLATE: &str = "eval {bar:30} {pos}/{len} {elapsed_precise} (eta {eta}) {wide_msg}";
/// The longest a bake writing to a log stays silent.
const LOG_EVERY: Duration = Duration::from_secs(30);

fn styled(bar: ProgressBar, template: &str) -> ProgressBar {
    bar.set_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// What the units of a bake are, stage by stage: (name, units) in order
/// (`relight_core::bake::progress_stages`).
pub type Stages = Vec<(&'static str, u64)>;

/// A bake's progress: a bar on a terminal, lines in a log.
pub struct BakeProgress {
    bar: ProgressBar,
    log: Option<LogLines>,
}

struct LogLines {
    stages: Stages,
    total: u64,
    done: AtomicU64,
    /// Whether the first line (the bake began) was written.
    announced: AtomicBool,
    started: Instant,
    /// When the last line was written, and the tenth it reported.
    last: Mutex<(Instant, u64)>,
}

impl BakeProgress {
    /// Progress over `stages`, shown from the start (`hidden`: from the first unit on, so a
    /// reused bake shows nothing).
    pub fn new(stages: Stages, hidden: bool) -> BakeProgress {
        let total = stages.iter().map(|(_, units)| units).sum();
        if std::io::stderr().is_terminal() {
            let bar = if hidden {
                ProgressBar::hidden()
            } else {
                ProgressBar::new(total)
            };
            if total > 0 {
                bar.set_length(total);
            }
            return BakeProgress {
                bar: styled(bar, BAKE_TEMPLATE),
                log: None,
            };
        }
        let log = LogLines {
            stages,
            total,
            done: AtomicU64::new(0),
            announced: AtomicBool::new(!hidden),
            started: Instant::now(),
            last: Mutex::new((Instant::now(), 0)),
        };
        if !hidden {
            log.write(0);
        }
        BakeProgress {
            bar: ProgressBar::hidden(),
            log: Some(log),
        }
    }

    /// Counts `units` more.
    pub fn inc(&self, units: u64) {
        match &self.log {
            Some(log) => {
                // A hidden start (serve's bake) says that a bake began at its first unit.
                if !log.announced.swap(true, Ordering::Relaxed) {
                    log.write(0);
                }
                let before = log.done.fetch_add(units, Ordering::Relaxed);
                log.maybe_write(before + units);
            }
            None => {
                if self.bar.is_hidden() && self.bar.position() == 0 {
                    self.bar.set_draw_target(ProgressDrawTarget::stderr());
                }
                self.bar.inc(units)
            }
        }
    }

    /// Ends the bar (or writes the last line, when there was work).
    pub fn finish(&self) {
        match &self.log {
            Some(log) => {
                let done = log.done.load(Ordering::Relaxed);
                let reported_all = log.total > 0 && log.lock().1 >= 10;
                if done > 0 && !reported_all {
                    log.write(done);
                }
            }
            None => self.bar.finish_and_clear(),
        }
    }
}

impl LogLines {
    fn lock(&self) -> std::sync::MutexGuard<'_, (Instant, u64)> {
        self.last
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn maybe_write(&self, done: u64) {
        // Unknown total (no stages): by time alone.
        let tenth = (done * 10).checked_div(self.total).unwrap_or(0);
        let mut last = self.lock();
        if tenth > last.1 || last.0.elapsed() >= LOG_EVERY {
            self.write(done);
            *last = (Instant::now(), tenth.max(last.1));
        }
    }

    /// `bake: direct light, 312 of 1024 units (30 %), 12.3 s, about 28.7 s left`.
    fn write(&self, done: u64) {
        let mut stage = self.stages.last().map_or("bake", |(name, _)| *name);
        let mut before = 0;
        for (name, units) in &self.stages {
            if done < before + units {
                stage = name;
                break;
            }
            before += units;
        }
        let elapsed = self.started.elapsed().as_secs_f64();
        if self.total == 0 {
            eprintln!("bake: {done} units done, {elapsed:.1} s");
            return;
        }
        let left = if done == 0 {
            "time left unknown yet".to_string()
        } else if done >= self.total {
            "done".to_string()
        } else {
            let seconds = elapsed * (self.total - done) as f64 / done as f64;
            format!("about {seconds:.1} s left")
        };
        eprintln!(
            "bake: {stage}, {done} of {} units ({:.0} %), {elapsed:.1} s, {left}",
            self.total,
            100.0 * done as f64 / self.total.max(1) as f64
        );
    }
}

/// The eval bar: its length and message are set as the steps go.
pub fn eval_bar() -> ProgressBar {
    styled(ProgressBar::new(0), EVAL_TEMPLATE)
}
