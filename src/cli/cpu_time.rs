//! The CPU time this process has used, all threads together, for the bake summary's times:
//! on a machine shared with other work the wall clock says little, CPU seconds more. Read
//! from /proc/self/stat (Linux: utime + stime, fields 14 and 15, in USER_HZ = 100 ticks per
//! second); `None` where there is no such file.

/// Clock ticks per second of /proc's times (USER_HZ, 100 on every Linux architecture).
const TICKS_PER_SECOND: f64 = 100.0;

/// User + system CPU seconds of this process so far, if the system says.
pub fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name (field 2) is in parentheses and may hold spaces: count after it.
    let after_name = stat.get(stat.rfind(')')? + 1..)?;
    let mut fields = after_name.split_whitespace();
    // Fields 3.. follow; utime and stime are fields 14 and 15, so the 12th and 13th here.
    let utime: f64 = fields.nth(11)?.parse().ok()?;
    let stime: f64 = fields.next()?.parse().ok()?;
    Some((utime + stime) / TICKS_PER_SECOND)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_time_grows_with_work() {
        let Some(before) = process_cpu_seconds() else {
            return; // not Linux
        };
        // Spin until the process has used 50 ms of CPU (on a loaded machine that can take
        // longer than 50 ms of wall time), giving up after 20 s.
        let mut x = 0u64;
        let started = std::time::Instant::now();
        while process_cpu_seconds().is_some_and(|now| now - before < 0.05)
            && started.elapsed().as_secs() < 20
        {
            for _ in 0..100_000 {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
            }
        }
        std::hint::black_box(x);
        let after = process_cpu_seconds().expect("still readable");
        assert!(after - before >= 0.05, "{before} → {after}");
    }
}
