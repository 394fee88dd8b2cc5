//! The record's trips to the disk, on a thread of their own.
//!
//! A sync pushes five files' data to the disk and replaces the Q-table and the checkpoint
//! (each written aside, synced and renamed): some milliseconds of waiting on the disk. Done
//! on the processing thread, a movement that crossed the threshold meanwhile waited for them:
//! the slowest rewards of the latency bench were exactly the ones that met a segment's end
//! (BENCHMARKS.md, issue 19). The processing thread now only flushes its buffers (the rows
//! are then the system's, and their lengths known) and hands the rest here. The order that
//! makes a checkpoint true is kept: the files' data first, then the replaced files, the
//! checkpoint last; a crash before it leaves the previous checkpoint, whose lengths the
//! files still hold. A sync that must be on disk before the session answers (an
//! experimenter's command, the end) waits for its turn ([`Syncer::sync`] with `wait`).

use super::checkpoint::{self, Checkpoint};
use super::manifest::{self, Tracker, Trusted};
use super::record_error::RecordError;
use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;

/// A file replaced whole at a sync, with its new text.
pub type Replaced = (PathBuf, String);

enum Job {
    /// A file whose data every later sync pushes to the disk (a copy of its descriptor).
    Watch(PathBuf, File),
    /// Push the watched files' data, then replace these files in order, then the checkpoint
    /// (with the list of the files it trusts) and the manifest.
    Sync {
        replace: Vec<Replaced>,
        checkpoint: Option<Box<Checkpoint>>,
        done: Option<mpsc::Sender<Result<(), RecordError>>>,
    },
}

/// The syncing thread and the way to it.
#[derive(Debug)]
pub struct Syncer {
    /// The record's directory, named when the thread has stopped.
    dir: PathBuf,
    jobs: Option<mpsc::Sender<Job>>,
    failed: mpsc::Receiver<RecordError>,
    thread: Option<JoinHandle<()>>,
}

impl Syncer {
    /// Starts the thread for the record in `dir`.
    pub fn spawn(dir: &Path) -> io::Result<Syncer> {
        let (jobs, todo) = mpsc::channel();
        let (fail, failed) = mpsc::channel();
        let mut tracker = Tracker::new(dir);
        let thread = std::thread::Builder::new()
            .name("record-sync".into())
            .spawn(move || run(&todo, &fail, &mut tracker))?;
        Ok(Syncer {
            dir: dir.to_owned(),
            jobs: Some(jobs),
            failed,
            thread: Some(thread),
        })
    }

    /// Every later sync pushes `file`'s data to the disk.
    pub fn watch(&self, path: PathBuf, file: &File) -> Result<(), RecordError> {
        let copy = file.try_clone().map_err(RecordError::at(&path))?;
        self.send(Job::Watch(path, copy))
    }

    /// Pushes the watched files to the disk and then replaces `replace`'s files in order, then
    /// writes `checkpoint` (its list of files filled in) and the manifest; with `wait`,
    /// returns once that is done (and says how it went), otherwise at once (a failure comes
    /// from [`Syncer::failure`]). Fails at once if the thread has stopped (it ends only with
    /// the syncer, so that means it panicked): nothing would reach the disk any more.
    pub fn sync(
        &self,
        replace: Vec<Replaced>,
        checkpoint: Option<Checkpoint>,
        wait: bool,
    ) -> Result<(), RecordError> {
        let (done, finished) = if wait {
            let (tx, rx) = mpsc::channel();
            (Some(tx), Some(rx))
        } else {
            (None, None)
        };
        let checkpoint = checkpoint.map(Box::new);
        self.send(Job::Sync {
            replace,
            checkpoint,
            done,
        })?;
        match finished.map(|rx| rx.recv()) {
            Some(Ok(outcome)) => outcome,
            Some(Err(mpsc::RecvError)) => Err(self.stopped()),
            None => Ok(()),
        }
    }

    /// A sync that failed since the last call, or the thread's end, if any (no waiting, no
    /// lock).
    pub fn failure(&self) -> Option<RecordError> {
        match self.failed.try_recv() {
            Ok(failed) => Some(failed),
            Err(mpsc::TryRecvError::Empty) => None,
            Err(mpsc::TryRecvError::Disconnected) => Some(self.stopped()),
        }
    }

    fn send(&self, job: Job) -> Result<(), RecordError> {
        // The thread ends only when this sender is dropped, or when it panics.
        match &self.jobs {
            Some(jobs) => jobs.send(job).map_err(|_| self.stopped()),
            None => Err(self.stopped()),
        }
    }

    /// The error of a thread that has stopped.
    fn stopped(&self) -> RecordError {
        RecordError {
            path: self.dir.clone(),
            source: io::Error::other("the record's sync thread has stopped"),
        }
    }
}

impl Drop for Syncer {
    /// Lets every sync handed over finish.
    fn drop(&mut self) {
        self.jobs = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// The thread: jobs in order until the record is dropped.
fn run(todo: &mpsc::Receiver<Job>, fail: &mpsc::Sender<RecordError>, tracker: &mut Tracker) {
    let mut watched: Vec<(PathBuf, File)> = Vec::new();
    for job in todo {
        match job {
            Job::Watch(path, file) => watched.push((path, file)),
            Job::Sync {
                replace,
                checkpoint,
                done,
            } => {
                let outcome = push(&watched, &replace)
                    .and_then(|()| checkpoint.map_or(Ok(()), |c| write_checkpoint(tracker, *c)));
                match done {
                    Some(done) => {
                        let _ = done.send(outcome);
                    }
                    None => {
                        if let Err(e) = outcome {
                            let _ = fail.send(e);
                        }
                    }
                }
            }
        }
    }
}

/// The watched files' data to the disk, then the replaced files.
fn push(watched: &[(PathBuf, File)], replace: &[Replaced]) -> Result<(), RecordError> {
    for (path, file) in watched {
        file.sync_data().map_err(RecordError::at(path))?;
    }
    for (path, text) in replace {
        crate::files::replace_owner_only(path, text).map_err(RecordError::at(path))?;
    }
    Ok(())
}

/// `session.toml`: rewritten when the session closes, so a checkpoint does not list it.
const UNLISTED_INFO: &str = "session.toml";

/// The checkpoint, with the files it trusts, then the manifest: the rows up to the lengths
/// it gives, every other file as it is now (the growing capture as far as it reached the disk).
fn write_checkpoint(tracker: &mut Tracker, mut checkpoint: Checkpoint) -> Result<(), RecordError> {
    let dir = tracker.dir().to_owned();
    let l = checkpoint.lengths;
    let trusted = |name: &str| match name {
        "movements.csv" => Trusted::UpTo(l.movements),
        "segments.csv" => Trusted::UpTo(l.segments),
        "rewards.csv" => Trusted::UpTo(l.rewards),
        "events.jsonl" => Trusted::UpTo(l.events),
        UNLISTED_INFO | checkpoint::FILE => Trusted::NotListed,
        _ => Trusted::Whole,
    };
    checkpoint.files = tracker.entries(trusted).map_err(RecordError::at(&dir))?;
    let path = dir.join(checkpoint::FILE);
    let text = checkpoint.to_text().map_err(RecordError::at(&path))?;
    crate::files::replace_owner_only(&path, &text).map_err(RecordError::at(&path))?;
    let listed = dir.join(manifest::FILE);
    manifest::write_at_checkpoint(&dir, &checkpoint.files, &[UNLISTED_INFO, checkpoint::FILE])
        .map_err(RecordError::at(&listed))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    /// A fresh directory of its own for a test.
    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("syncer-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_waited_sync_has_replaced_its_files_in_order() {
        let dir = scratch("order");
        let data = dir.join("rows.csv");
        let mut file = crate::files::create_owner_only(&data).unwrap();
        let syncer = Syncer::spawn(&dir).unwrap();
        syncer.watch(data.clone(), &file).unwrap();
        file.write_all(b"a,b\n").unwrap();
        let first = dir.join("qtable.csv");
        let last = dir.join("checkpoint.json");
        let replace = vec![(first.clone(), "q".into()), (last.clone(), "c".into())];
        syncer.sync(replace, None, true).unwrap();
        assert_eq!(std::fs::read_to_string(&first).unwrap(), "q");
        assert_eq!(std::fs::read_to_string(&last).unwrap(), "c");
        assert!(syncer.failure().is_none());
    }

    #[test]
    fn a_failed_sync_is_reported_later_and_dropping_finishes_the_rest() {
        let dir = scratch("failed");
        let syncer = Syncer::spawn(&dir).unwrap();
        let nowhere = dir.join("gone/checkpoint.json");
        syncer
            .sync(vec![(nowhere.clone(), "c".into())], None, false)
            .unwrap();
        let later = dir.join("checkpoint.json");
        syncer
            .sync(vec![(later.clone(), "c".into())], None, false)
            .unwrap();
        let waited = syncer.sync(Vec::new(), None, true);
        assert!(waited.is_ok());
        let failure = syncer.failure().expect("the first sync failed");
        assert_eq!(failure.path, nowhere);
        drop(syncer);
        assert!(later.exists());
    }

    #[test]
    fn a_stopped_thread_fails_every_later_sync() {
        let dir = scratch("stopped");
        // What a panicked thread leaves: both channels' far ends gone.
        let (jobs, _) = mpsc::channel();
        let (_, failed) = mpsc::channel();
        let syncer = Syncer {
            dir: dir.clone(),
            jobs: Some(jobs),
            failed,
            thread: None,
        };
        for wait in [true, false] {
            let failure = syncer.sync(Vec::new(), None, wait).unwrap_err();
            assert_eq!(failure.path, dir);
        }
        assert!(syncer.failure().is_some());
        let file = crate::files::create_owner_only(&dir.join("rows.csv")).unwrap();
        assert!(syncer.watch(dir.join("rows.csv"), &file).is_err());
    }
}
