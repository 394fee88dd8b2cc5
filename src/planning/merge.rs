//! The merge of the parts a sharded run wrote (`contingency merge`) into what the unsharded
//! run writes. A shard ([`crate::shard::Shard`]) writes its units' results with the whole
//! specification of the run and two SHA-256 digests, of the parameters and of the whole; the
//! merge refuses a shard whose digests are not of what it holds (edited, or damaged), shards
//! of different runs, a shard twice or one missing, and then makes the report from the
//! results in unit order, by the same code the unsharded run uses.

use super::plan::{PlanSpec, StudyResult};
use crate::shard::Shard;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// What one shard of a command wrote: the run's specification `S` and its units' results
/// (its file holds them with their digests: [`ShardFile::write`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ShardFile<S, R> {
    /// The command (`plan`, `study`, `sim`).
    pub command: String,
    /// Which shard.
    pub shard: Shard,
    /// The whole run's specification.
    pub spec: S,
    /// This shard's units' results, in unit order.
    pub results: Vec<R>,
}

/// What one shard of `plan` wrote.
pub type PlanShard = ShardFile<PlanSpec, StudyResult>;

/// What a shard's digests cover: its whole content (`sha256`), and the run's parameters
/// alone (`spec_sha256`), each as the JSON the file holds.
#[derive(Serialize)]
struct Body<'a, S, R> {
    command: &'a str,
    shard: Shard,
    spec: &'a S,
    results: &'a [R],
}

impl<S: Serialize, R: Serialize> Body<'_, S, R> {
    /// SHA-256 of the parameters' JSON and of the whole content's, lowercase hex.
    fn digests(&self) -> serde_json::Result<(String, String)> {
        let sha256 = |json: String| format!("{:x}", Sha256::digest(json.as_bytes()));
        Ok((
            sha256(serde_json::to_string(self.spec)?),
            sha256(serde_json::to_string(self)?),
        ))
    }
}

/// A shard as its file holds it: the content and its digests (absent in a file written
/// before shards carried them).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Stored<S, R> {
    command: String,
    shard: Shard,
    spec: S,
    results: Vec<R>,
    #[serde(default)]
    spec_sha256: Option<String>,
    #[serde(default)]
    sha256: Option<String>,
}

impl<S: Serialize, R: Serialize> ShardFile<S, R> {
    fn body(&self) -> Body<'_, S, R> {
        Body {
            command: &self.command,
            shard: self.shard,
            spec: &self.spec,
            results: &self.results,
        }
    }

    /// Writes it as `COMMAND-shard-K-of-N.json` into `dir` (owner-only), with its digests;
    /// returns the file.
    pub fn write(&self, dir: &Path) -> std::io::Result<PathBuf> {
        let path = dir.join(self.shard.file_name(&self.command));
        let body = self.body();
        let (spec_sha256, sha256) = body.digests().map_err(std::io::Error::other)?;
        let mut json = serde_json::to_value(&body).map_err(std::io::Error::other)?;
        if let Some(fields) = json.as_object_mut() {
            fields.insert("spec_sha256".into(), spec_sha256.into());
            fields.insert("sha256".into(), sha256.into());
        }
        crate::files::write_owner_only(&path, &format!("{json}\n"))?;
        Ok(path)
    }
}

/// The command whose shard `path` is (its `command`), to pick the merge.
pub fn command_of(path: &Path) -> Result<String, MergeError> {
    #[derive(Deserialize)]
    struct Command {
        command: String,
    }
    let text = std::fs::read_to_string(path).map_err(|source| MergeError::Read {
        path: path.to_owned(),
        source,
    })?;
    serde_json::from_str::<Command>(&text)
        .map(|c| c.command)
        .map_err(|e| MergeError::NotShard {
            path: path.to_owned(),
            message: e.to_string(),
        })
}

/// Where a merge writes, and how it reports: what every command's merge is handed.
#[derive(Debug, Clone, PartialEq)]
pub struct MergeTo {
    /// The directory for the merged files.
    pub dir: PathBuf,
    /// Whether the figures are drawn.
    pub plots: bool,
    /// Whether the report is printed as JSON.
    pub json: bool,
}

/// Why shards could not be merged.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// A file or directory could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// A file is no shard.
    #[error("{path} is not a shard: {message}")]
    NotShard {
        /// The file.
        path: PathBuf,
        /// What the JSON reader said.
        message: String,
    },
    /// No shard found.
    #[error("no *-shard-*-of-*.json in {0}")]
    None(String),
    /// Shards of two different runs.
    #[error("{a} and {b} are shards of different runs (their options differ)")]
    Different {
        /// One file.
        a: PathBuf,
        /// The other.
        b: PathBuf,
    },
    /// A shard twice.
    #[error("shard {shard} is both {a} and {b}")]
    Twice {
        /// The shard.
        shard: Shard,
        /// One file.
        a: PathBuf,
        /// The other.
        b: PathBuf,
    },
    /// Shards missing.
    #[error("shards {missing} of {of} are missing")]
    Missing {
        /// The missing shards, comma-separated.
        missing: String,
        /// Shards in all.
        of: u32,
    },
    /// A shard whose content is not what its digest was made of.
    #[error(
        "{path}: {what} are not what the shard wrote (its digest disagrees): edited or damaged \
         since; run that shard again"
    )]
    Edited {
        /// The file.
        path: PathBuf,
        /// What disagrees.
        what: &'static str,
    },
    /// A shard without digests.
    #[error(
        "{path} carries no digest (written before shards did, or they were removed): run that \
         shard again"
    )]
    Unsealed {
        /// The file.
        path: PathBuf,
    },
    /// A shard whose results are not its units'.
    #[error("{path} does not hold the results of its units (it was cut short or edited)")]
    Incomplete {
        /// The file.
        path: PathBuf,
    },
}

/// The shard files in `paths`: each a shard file, or a directory whose shard files are taken.
pub fn shard_files(paths: &[PathBuf]) -> Result<Vec<PathBuf>, MergeError> {
    let mut files = Vec::new();
    for path in paths {
        if !path.is_dir() {
            files.push(path.clone());
            continue;
        }
        let read = |source| MergeError::Read {
            path: path.clone(),
            source,
        };
        let mut found: Vec<PathBuf> = std::fs::read_dir(path)
            .map_err(read)?
            .map(|e| e.map(|e| e.path()).map_err(read))
            .collect::<Result<Vec<_>, _>>()?
            .into_iter()
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.contains("-shard-") && n.ends_with(".json"))
            })
            .collect();
        found.sort();
        if found.is_empty() {
            return Err(MergeError::None(path.display().to_string()));
        }
        files.extend(found);
    }
    Ok(files)
}

/// A shard with the file it came from.
pub type Named<S, R> = (PathBuf, ShardFile<S, R>);

/// Reads one shard file, its digests checked against what it holds.
fn read_shard<S: DeserializeOwned + Serialize, R: DeserializeOwned + Serialize>(
    path: &Path,
) -> Result<ShardFile<S, R>, MergeError> {
    let text =
        contingency_drivers::regular::read_to_string(path).map_err(|source| MergeError::Read {
            path: path.to_owned(),
            source,
        })?;
    let not_shard = |message: String| MergeError::NotShard {
        path: path.to_owned(),
        message,
    };
    let stored: Stored<S, R> = serde_json::from_str(&text).map_err(|e| not_shard(e.to_string()))?;
    let shard = ShardFile {
        command: stored.command,
        shard: stored.shard,
        spec: stored.spec,
        results: stored.results,
    };
    let (spec_sha256, sha256) = shard
        .body()
        .digests()
        .map_err(|e| not_shard(e.to_string()))?;
    let edited = |what: &'static str| MergeError::Edited {
        path: path.to_owned(),
        what,
    };
    match (stored.spec_sha256, stored.sha256) {
        (Some(spec), Some(whole)) if spec == spec_sha256 && whole == sha256 => Ok(shard),
        (Some(spec), Some(_)) if spec != spec_sha256 => Err(edited("the run's parameters")),
        (Some(_), Some(_)) => Err(edited("its results")),
        _ => Err(MergeError::Unsealed {
            path: path.to_owned(),
        }),
    }
}

/// Reads the shards in `files`: all of one run (the same command, specification and N),
/// each once, none missing; in shard order, each with its file.
pub fn read_shards<S: DeserializeOwned + Serialize + PartialEq, R: DeserializeOwned + Serialize>(
    files: &[PathBuf],
) -> Result<Vec<Named<S, R>>, MergeError> {
    let shards = files
        .iter()
        .map(|f| read_shard::<S, R>(f).map(|s| (f.clone(), s)))
        .collect::<Result<Vec<_>, _>>()?;
    let Some((first_path, first)) = shards.first() else {
        return Err(MergeError::None("the paths given".into()));
    };
    let of = first.shard.of;
    let mut by_k: Vec<Option<usize>> = vec![None; of as usize];
    for (i, (path, shard)) in shards.iter().enumerate() {
        if shard.spec != first.spec || shard.shard.of != of || shard.command != first.command {
            return Err(MergeError::Different {
                a: first_path.clone(),
                b: path.clone(),
            });
        }
        let slot = &mut by_k[shard.shard.k as usize];
        if let Some(other) = *slot {
            return Err(MergeError::Twice {
                shard: shard.shard,
                a: shards[other].0.clone(),
                b: path.clone(),
            });
        }
        *slot = Some(i);
    }
    let missing: Vec<String> = by_k
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(k, _)| k.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(MergeError::Missing {
            missing: missing.join(", "),
            of,
        });
    }
    let mut shards: Vec<Option<Named<S, R>>> = shards.into_iter().map(Some).collect();
    Ok(by_k
        .into_iter()
        .filter_map(|i| i.and_then(|i| shards[i].take()))
        .collect())
}

/// Merges the plan shards in `files`: the specification and every unit's result in order.
pub fn merge_plan(files: &[PathBuf]) -> Result<(PlanSpec, Vec<StudyResult>), MergeError> {
    let shards = read_shards::<PlanSpec, StudyResult>(files)?;
    let of = shards.len();
    let by_k: Vec<Option<(&PathBuf, &PlanShard)>> =
        shards.iter().map(|(p, s)| Some((p, s))).collect();
    let first = &shards[0].1;
    let spec = first.spec.clone();
    let units: Vec<(usize, u32)> = spec.units().collect();
    let mut cursors = vec![0usize; of];
    let mut results = Vec::with_capacity(units.len());
    for (i, (n_index, study)) in units.iter().enumerate() {
        let k = i % of;
        let Some((path, shard)) = by_k[k] else {
            continue;
        };
        let result = shard.results.get(cursors[k]).copied();
        match result {
            Some(r) if r.n == spec.n[*n_index] && r.study == *study => results.push(r),
            _ => return Err(MergeError::Incomplete { path: path.clone() }),
        }
        cursors[k] += 1;
    }
    if let Some(k) = (0..of).find(|&k| by_k[k].is_some_and(|(_, s)| s.results.len() != cursors[k]))
    {
        let path = by_k[k].map(|(p, _)| p.clone()).unwrap_or_default();
        return Err(MergeError::Incomplete { path });
    }
    Ok((spec, results))
}
