//! What the benches and tests read of a process and its threads in /proc: CPU seconds,
//! scheduling policy, peak memory.
// Each bench and test uses its own part of this module.
#![allow(dead_code)]

use std::path::Path;

/// Clock ticks a second, for /proc's times.
fn clock_ticks() -> f64 {
    std::process::Command::new("getconf")
        .arg("CLK_TCK")
        .output()
        .ok()
        .and_then(|o| {
            String::from_utf8_lossy(&o.stdout)
                .trim()
                .parse::<f64>()
                .ok()
        })
        .unwrap_or(100.0)
}

/// The fields of a `stat` file after the command's closing parenthesis (`state` first).
fn stat_fields(stat: &Path) -> Vec<String> {
    let stat = std::fs::read_to_string(stat).unwrap_or_default();
    let rest = stat.rsplit(')').next().unwrap_or("");
    rest.split_whitespace().map(str::to_owned).collect()
}

/// One thread as /proc tells it.
#[derive(Debug, Clone)]
pub struct ThreadStat {
    /// Its thread id (the process id for the main thread).
    pub tid: u32,
    /// Its name (`comm`).
    pub name: String,
    /// CPU seconds in user mode.
    pub user: f64,
    /// CPU seconds in kernel mode.
    pub system: f64,
    /// Its scheduling policy (0 normal, 1 `SCHED_FIFO`, ...).
    pub policy: u32,
    /// Its real-time priority (0 for a normal thread).
    pub rt_priority: u32,
}

fn thread_stat(task: &Path, hz: f64) -> ThreadStat {
    let f = stat_fields(&task.join("stat"));
    let field = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    let name = std::fs::read_to_string(task.join("comm")).unwrap_or_default();
    // Counted from `state` (field 3 of proc(5)): utime 14, stime 15, rt_priority 40, policy 41.
    ThreadStat {
        tid: task
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.parse().ok())
            .unwrap_or(0),
        name: name.trim().to_owned(),
        user: field(11) / hz,
        system: field(12) / hz,
        rt_priority: field(37) as u32,
        policy: field(38) as u32,
    }
}

/// CPU seconds (user + system) of a process.
pub fn cpu_s(pid: u32) -> f64 {
    let t = thread_stat(Path::new(&format!("/proc/{pid}")), clock_ticks());
    t.user + t.system
}

/// Each thread of a process, sorted by name.
pub fn threads(pid: u32) -> Vec<ThreadStat> {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return Vec::new();
    };
    let hz = clock_ticks();
    let mut out: Vec<ThreadStat> = tasks
        .filter_map(Result::ok)
        .map(|task| thread_stat(&task.path(), hz))
        .collect();
    out.sort_by(|a, b| a.name.cmp(&b.name));
    out
}

/// Peak resident memory of a process, MiB.
pub fn peak_rss_mib(pid: u32) -> f64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .unwrap_or_default()
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(0.0, |kb| kb / 1024.0)
}
