//! A deterministic partition of a command's work (`--shard K/N`) and the merge of the parts
//! (`contingency merge`) into what the unsharded run writes.
//!
//! Unit i of the work (in the command's own order, seeds fixed per unit) belongs to shard
//! i mod N, so every shard gets a like share whatever N, and the results of a unit do not
//! depend on which shard or thread ran it. A shard writes its units' results with the whole
//! specification of the run; the merge refuses shards of different runs, a shard twice or
//! one missing, and then makes the report from the results in unit order, by the same code
//! the unsharded run uses.

use super::plan::{PlanSpec, StudyResult};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Shard K of N (K from 0, as Slurm's `$SLURM_ARRAY_TASK_ID` of `--array=0-(N-1)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, 0 to N − 1.
    pub k: u32,
    /// Shards in all.
    pub of: u32,
}

impl Shard {
    /// The whole work as one shard.
    pub const WHOLE: Shard = Shard { k: 0, of: 1 };

    /// Whether unit `i` is this shard's.
    pub fn owns(self, i: usize) -> bool {
        i % self.of as usize == self.k as usize
    }

    /// The file a shard writes into its directory.
    pub fn file_name(self, command: &str) -> String {
        format!("{command}-shard-{}-of-{}.json", self.k, self.of)
    }
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(text: &str) -> Result<Shard, String> {
        let bad = || format!("`{text}` is not K/N with 0 ≤ K < N ≤ 100000 (say 0/4)");
        let (k, of) = text.split_once('/').ok_or_else(bad)?;
        let (k, of): (u32, u32) = (
            k.trim().parse().map_err(|_| bad())?,
            of.trim().parse().map_err(|_| bad())?,
        );
        if of == 0 || k >= of || of > 100_000 {
            return Err(bad());
        }
        Ok(Shard { k, of })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.of)
    }
}

/// What one shard of `plan` wrote.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanShard {
    /// The command, `plan`.
    pub command: String,
    /// Which shard.
    pub shard: Shard,
    /// The whole run's specification.
    pub spec: PlanSpec,
    /// This shard's units' results, in unit order.
    pub results: Vec<StudyResult>,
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

/// Reads one shard file.
fn read_shard(path: &Path) -> Result<PlanShard, MergeError> {
    let text = std::fs::read_to_string(path).map_err(|source| MergeError::Read {
        path: path.to_owned(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| MergeError::NotShard {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

/// Merges the plan shards in `files`: the specification and every unit's result in order.
pub fn merge_plan(files: &[PathBuf]) -> Result<(PlanSpec, Vec<StudyResult>), MergeError> {
    let shards = files
        .iter()
        .map(|f| read_shard(f).map(|s| (f, s)))
        .collect::<Result<Vec<_>, _>>()?;
    let Some((first_path, first)) = shards.first() else {
        return Err(MergeError::None("the paths given".into()));
    };
    let of = first.shard.of;
    let mut by_k: Vec<Option<(&PathBuf, &PlanShard)>> = vec![None; of as usize];
    for (path, shard) in &shards {
        if shard.spec != first.spec || shard.shard.of != of || shard.command != first.command {
            return Err(MergeError::Different {
                a: (*first_path).clone(),
                b: (*path).clone(),
            });
        }
        let slot = &mut by_k[shard.shard.k as usize];
        if let Some((other, _)) = slot {
            return Err(MergeError::Twice {
                shard: shard.shard,
                a: (*other).clone(),
                b: (*path).clone(),
            });
        }
        *slot = Some((path, shard));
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
    let spec = first.spec.clone();
    let units: Vec<(usize, u32)> = spec.units().collect();
    let mut cursors = vec![0usize; of as usize];
    let mut results = Vec::with_capacity(units.len());
    for (i, (n_index, study)) in units.iter().enumerate() {
        let k = i % of as usize;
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
    if let Some(k) =
        (0..of as usize).find(|&k| by_k[k].is_some_and(|(_, s)| s.results.len() != cursors[k]))
    {
        let path = by_k[k].map(|(p, _)| p.clone()).unwrap_or_default();
        return Err(MergeError::Incomplete { path });
    }
    Ok((spec, results))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_units_and_are_read_as_k_of_n() {
        let shards: Vec<Shard> = (0..4).map(|k| format!("{k}/4").parse().unwrap()).collect();
        for i in 0..100 {
            assert_eq!(shards.iter().filter(|s| s.owns(i)).count(), 1);
        }
        for bad in ["4/4", "1", "-1/4", "0/0", "a/b"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }
}
