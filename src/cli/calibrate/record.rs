//! `calibrate --source run`: each dataset's sessions recorded by `contingency run` itself (a
//! child process of this binary, `--profile` the dataset's θ*, on the built-in hardware
//! simulator), `--jobs` at a time, while the datasets already recorded are inferred.

use super::spec::{CalibrateError, CalibrateSpec, DatasetResult, inferred, recorded};
use crate::cli::output::OutputError;
use crate::inference::calibration;
use crate::inference::params::Space;
use contingency_model::profile::Profile;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;

/// One session to record.
struct Task {
    dataset: u32,
    profile: PathBuf,
    record: PathBuf,
    seed: u64,
}

impl Task {
    /// Its standard error's file, beside the record.
    fn log(&self) -> PathBuf {
        self.record.with_extension("log")
    }

    /// Starts `contingency run` for it, at `speed`, with the session configuration `config`.
    fn start(&self, speed: f64, config: Option<&Path>) -> Result<Child, CalibrateError> {
        let log = self.log();
        let stderr = crate::files::create_owner_only(&log).map_err(OutputError::file(&log))?;
        let exe = std::env::current_exe().map_err(OutputError::file(Path::new("this program")))?;
        let mut command = Command::new(exe);
        command.args(["run", "--quiet", "--speed", &speed.to_string()]);
        if let Some(config) = config {
            command.arg("--config").arg(config);
        }
        command
            .args(["--seed", &self.seed.to_string()])
            .arg("--profile")
            .arg(&self.profile)
            .arg("--out")
            .arg(&self.record)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(stderr)
            .spawn()
            .map_err(|e| OutputError::file(&self.record)(e).into())
    }

    /// Waits for it: a completed session (exit 0, or 3 for data the report calls
    /// unreliable, which the calibration takes as they are) or the error naming it.
    fn finish(&self, mut child: Child) -> Result<(), CalibrateError> {
        let status = child.wait().map_err(OutputError::file(&self.record))?;
        match status.code() {
            Some(0 | 3) => Ok(()),
            _ => Err(CalibrateError::Record {
                record: self.record.clone(),
                status: status.to_string(),
                log: self.log(),
            }),
        }
    }
}

/// The results of datasets `mine` of `spec`, recorded as `how` says.
pub(super) fn datasets(
    space: &Space,
    spec: &CalibrateSpec,
    mine: &[u32],
    how: &How<'_>,
) -> Result<Vec<DatasetResult>, CalibrateError> {
    let records = &how.records;
    crate::files::results_dir(records).map_err(OutputError::file(records))?;
    let truths: BTreeMap<u32, Vec<f64>> = mine
        .iter()
        .map(|&i| (i, calibration::truth(space, spec.dataset_seed(i))))
        .collect();
    let texts = truths
        .iter()
        .map(|(&i, truth)| profile_text(space, i, truth).map(|text| (i, text)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut tasks = Vec::new();
    for (i, text) in texts {
        let profile = records.join(format!("dataset-{i:05}.toml"));
        crate::files::write_owner_only(&profile, &text).map_err(OutputError::file(&profile))?;
        for k in 0..spec.sessions {
            tasks.push(Task {
                dataset: i,
                profile: profile.clone(),
                record: records.join(format!("dataset-{i:05}-session-{k}")),
                seed: spec.session_seed(i, k),
            });
        }
    }
    let (done, finished) = mpsc::channel();
    std::thread::scope(|scope| {
        scope.spawn(move || record_all(&tasks, how, &done));
        let mut results = Vec::with_capacity(mine.len());
        for received in finished {
            let (i, dirs) = received?;
            let sessions = recorded(&dirs)?;
            results.push(inferred(space, spec, i, &truths[&i], &sessions));
            if !how.keep {
                for dir in &dirs {
                    remove_record(dir)?;
                }
            }
        }
        results.sort_by_key(|r| r.dataset);
        Ok(results)
    })
}

/// θ*'s profile, as `run --profile` reads it: refused here, before any session, when `run`
/// would refuse it (a prior reaching peaks no infant makes).
fn profile_text(space: &Space, i: u32, truth: &[f64]) -> Result<String, CalibrateError> {
    let refused = |reason: String| CalibrateError::Truth {
        dataset: i,
        values: space
            .params
            .iter()
            .zip(truth)
            .map(|(p, v)| format!("{} = {v:.4}", p.name()))
            .collect::<Vec<_>>()
            .join(", "),
        reason,
    };
    let text = space
        .profile_for(truth)
        .to_toml()
        .map_err(|e| refused(e.to_string()))?;
    Profile::parse(&text, "θ*'s profile").map_err(|e| refused(e.to_string()))?;
    Ok(text)
}

/// How the sessions are recorded.
pub(super) struct How<'a> {
    /// At once.
    pub jobs: usize,
    /// The simulator's speed.
    pub speed: f64,
    /// `run --config`.
    pub config: Option<&'a Path>,
    /// The directory of the records and θ*'s profiles.
    pub records: PathBuf,
    /// Whether the records stay once inferred.
    pub keep: bool,
}

/// Records every task, `how.jobs` at a time in order, and sends each dataset's records once
/// its last session is done (or the first error, and stops).
fn record_all(
    tasks: &[Task],
    how: &How<'_>,
    done: &mpsc::Sender<Result<(u32, Vec<PathBuf>), CalibrateError>>,
) {
    let mut running: Vec<(usize, Child)> = Vec::new();
    let mut left: BTreeMap<u32, usize> = BTreeMap::new();
    for t in tasks {
        *left.entry(t.dataset).or_default() += 1;
    }
    let mut next = 0;
    while next < tasks.len() || !running.is_empty() {
        while next < tasks.len() && running.len() < how.jobs {
            match tasks[next].start(how.speed, how.config) {
                Ok(child) => running.push((next, child)),
                Err(e) => return drop(done.send(Err(e))),
            }
            next += 1;
        }
        let (index, child) = running.remove(0);
        let task = &tasks[index];
        if let Err(e) = task.finish(child) {
            for (_, mut child) in running {
                let _ = child.kill();
                let _ = child.wait();
            }
            return drop(done.send(Err(e)));
        }
        let count = left.entry(task.dataset).or_default();
        *count -= 1;
        if *count == 0 {
            let dirs = tasks
                .iter()
                .filter(|t| t.dataset == task.dataset)
                .map(|t| t.record.clone())
                .collect();
            if done.send(Ok((task.dataset, dirs))).is_err() {
                return;
            }
        }
    }
}

/// Removes a record once inferred, and its log.
fn remove_record(dir: &Path) -> Result<(), CalibrateError> {
    std::fs::remove_dir_all(dir).map_err(OutputError::file(dir))?;
    let log = dir.with_extension("log");
    std::fs::remove_file(&log).map_err(OutputError::file(&log))?;
    Ok(())
}
