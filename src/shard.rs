//! A deterministic partition of a command's work (`--shard K/N`): unit i of the work, in the
//! command's own order and with its seeds fixed per unit, belongs to shard i mod N, so every
//! shard gets a like share whatever N, and the results of a unit do not depend on which
//! shard, machine or thread ran it. `plan`, `study` and `sim` take it; `contingency merge`
//! joins the parts ([`crate::planning::merge`]).

use serde::{Deserialize, Serialize};

/// Shard K of N (K from 0, as Slurm's `$SLURM_ARRAY_TASK_ID` of `--array=0-(N-1)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "ShardForm")]
pub struct Shard {
    /// This shard, 0 to N − 1.
    pub k: u32,
    /// Shards in all.
    pub of: u32,
}

/// A shard as a file spells it, checked before it is one ([`Shard::new`]).
#[derive(Deserialize)]
struct ShardForm {
    k: u32,
    of: u32,
}

impl TryFrom<ShardForm> for Shard {
    type Error = String;

    fn try_from(form: ShardForm) -> Result<Shard, String> {
        Shard::new(form.k, form.of)
    }
}

impl Shard {
    /// Shard `k` of `of`, if 0 ≤ k < of ≤ 100 000.
    pub fn new(k: u32, of: u32) -> Result<Shard, String> {
        if of == 0 || k >= of || of > 100_000 {
            return Err(format!(
                "{k}/{of} is not K/N with 0 ≤ K < N ≤ 100000 (say 0/4)"
            ));
        }
        Ok(Shard { k, of })
    }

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
        let number = |s: &str| s.trim().parse::<u32>().map_err(|_| bad());
        Shard::new(number(k)?, number(of)?).map_err(|_| bad())
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.of)
    }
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
        // A file's shard is checked as the command line's is.
        assert!(serde_json::from_str::<Shard>(r#"{"k": 4, "of": 4}"#).is_err());
        assert!(serde_json::from_str::<Shard>(r#"{"k": 0, "of": 0}"#).is_err());
        assert_eq!(
            serde_json::from_str::<Shard>(r#"{"k": 1, "of": 4}"#).unwrap(),
            shards[1]
        );
    }
}
