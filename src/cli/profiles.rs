//! The infant profiles a tool evaluates: every `*.toml` of a directory, or the ones named.

use contingency_model::profile::{Profile, ProfileError};
use std::io;
use std::path::{Path, PathBuf};

/// Why the profiles could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ProfilesError {
    /// A profile could not be loaded.
    #[error(transparent)]
    Profile(#[from] ProfileError),
    /// No profile in the directory.
    #[error("no profiles (*.toml) in {0}")]
    NoProfiles(PathBuf),
    /// The directory of profiles could not be listed.
    #[error("cannot list {path}: {source}")]
    List {
        /// The directory.
        path: PathBuf,
        /// What the system said.
        source: io::Error,
    },
}

/// The profiles `ID.toml` in `dir` for the ids in `only`, or every `*.toml` there (in name
/// order) when `only` is `None`.
pub fn load(dir: &Path, only: Option<&[&str]>) -> Result<Vec<Profile>, ProfilesError> {
    let paths: Vec<PathBuf> = match only {
        Some(ids) => ids
            .iter()
            .map(|id| dir.join(format!("{id}.toml")))
            .collect(),
        None => {
            let list = |source| ProfilesError::List {
                path: dir.to_owned(),
                source,
            };
            let mut paths = Vec::new();
            for entry in std::fs::read_dir(dir).map_err(list)? {
                let path = entry.map_err(list)?.path();
                if path.extension().is_some_and(|e| e == "toml") {
                    paths.push(path);
                }
            }
            paths.sort();
            paths
        }
    };
    if paths.is_empty() {
        return Err(ProfilesError::NoProfiles(dir.to_owned()));
    }
    paths
        .iter()
        .map(|p| Profile::load(p).map_err(ProfilesError::from))
        .collect()
}
