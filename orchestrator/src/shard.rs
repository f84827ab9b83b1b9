//! `--shard I/N` of `benchmark` and `sweep`: the part of a study one machine runs, so that a batch
//! scheduler (a Slurm array job, a Kubernetes Indexed Job) spreads it over N machines and
//! `orchestrator merge` puts the parts back together. `I` is 0-based (Slurm's
//! `SLURM_ARRAY_TASK_ID` with `--array=0-(N-1)`, Kubernetes' `JOB_COMPLETION_INDEX`). Unit `u`
//! (a benchmark scenario, a sweep point) belongs to shard `u mod N`: every shard gets every N-th
//! unit, so shards stay balanced when the cost varies along the plan.

use std::fmt;
use std::str::FromStr;
use thiserror::Error;

/// One shard of N.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    /// 0-based index, `< count`
    pub index: usize,
    /// number of shards, `>= 1`
    pub count: usize,
}

/// Why a `--shard` argument is refused.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum ShardError {
    /// not `I/N` with two whole numbers
    #[error("--shard {0:?}: expected I/N, two whole numbers (e.g. 0/4)")]
    Syntax(String),
    /// N = 0
    #[error("--shard {0:?}: N must be at least 1")]
    NoShards(String),
    /// I >= N
    #[error("--shard {0:?}: I is 0-based and must be less than N")]
    Index(String),
}

impl Shard {
    /// The whole study.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Whether unit `unit` of the plan is this shard's.
    pub fn owns(self, unit: usize) -> bool {
        unit % self.count == self.index
    }

    /// Whether this is the whole study.
    pub fn is_all(self) -> bool {
        self.count == 1
    }
}

impl FromStr for Shard {
    type Err = ShardError;
    fn from_str(text: &str) -> Result<Self, ShardError> {
        let syntax = || ShardError::Syntax(text.into());
        let (i, n) = text.split_once('/').ok_or_else(syntax)?;
        let whole = |s: &str| {
            s.trim()
                .parse::<usize>()
                .ok()
                .filter(|_| !s.trim().starts_with('+'))
        };
        let (index, count) = (whole(i).ok_or_else(syntax)?, whole(n).ok_or_else(syntax)?);
        if count == 0 {
            return Err(ShardError::NoShards(text.into()));
        }
        if index >= count {
            return Err(ShardError::Index(text.into()));
        }
        Ok(Shard { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_partition_the_plan() {
        let s: Shard = "2/4".parse().unwrap();
        assert_eq!(s, Shard { index: 2, count: 4 });
        assert_eq!(s.to_string(), "2/4");
        // Every unit belongs to exactly one shard.
        for unit in 0..50 {
            let owners = (0..4)
                .filter(|&i| Shard { index: i, count: 4 }.owns(unit))
                .count();
            assert_eq!(owners, 1);
        }
        assert!((0..10).all(|u| Shard::ALL.owns(u)));
        for (bad, want) in [
            ("4/4", ShardError::Index("4/4".into())),
            ("0/0", ShardError::NoShards("0/0".into())),
            ("1", ShardError::Syntax("1".into())),
            ("a/2", ShardError::Syntax("a/2".into())),
            ("-1/2", ShardError::Syntax("-1/2".into())),
            ("1/2/3", ShardError::Syntax("1/2/3".into())),
            ("", ShardError::Syntax("".into())),
        ] {
            assert_eq!(bad.parse::<Shard>(), Err(want), "{bad}");
        }
    }
}
