//! What a sweep is asked to do: the base scenario, the seeds, the overrides, where to write.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::SweepError;

/// A sweep: every combination of override values, each run once per seed.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSpec {
    /// The base scenario (RON).
    pub file: PathBuf,
    /// The seeds every setting is run with.
    pub seeds: SeedRange,
    /// Fields to vary; their cartesian product is the list of settings.
    pub overrides: Vec<Override>,
    /// Worker threads; 0 uses every core.
    pub jobs: usize,
    /// Where `runs/`, `sweep.json`, the CSV tables and the plots go.
    pub out_dir: PathBuf,
    /// Run only this slice of the run list.
    pub shard: Option<Shard>,
    /// Wall-clock limit per run, s; a run over it is recorded as `timeout`.
    pub timeout_s: Option<f64>,
}

impl SweepSpec {
    /// Ten seeds (0..10), no overrides, every core, no shard, no timeout.
    #[must_use]
    pub fn new(file: impl Into<PathBuf>, out_dir: impl Into<PathBuf>) -> Self {
        Self {
            file: file.into(),
            seeds: SeedRange::runs(10),
            overrides: Vec::new(),
            jobs: 0,
            out_dir: out_dir.into(),
            shard: None,
            timeout_s: None,
        }
    }
}

/// Seeds `start..end` (end excluded).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SeedRange {
    /// First seed.
    pub start: u64,
    /// One past the last seed.
    pub end: u64,
}

impl SeedRange {
    /// Seeds `0..n`, what `--runs n` means.
    #[must_use]
    pub fn runs(n: u64) -> Self {
        Self { start: 0, end: n }
    }

    /// How many seeds.
    #[must_use]
    pub fn len(&self) -> u64 {
        self.end.saturating_sub(self.start)
    }

    /// True when there are none.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The seeds in order.
    pub fn iter(&self) -> impl Iterator<Item = u64> + use<> {
        self.start..self.end
    }
}

impl FromStr for SeedRange {
    type Err = SweepError;

    /// `A..B` (B excluded, A < B).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || SweepError::Argument(format!("--seeds {s}: expected A..B with A < B"));
        let (a, b) = s.split_once("..").ok_or_else(bad)?;
        let start: u64 = a.trim().parse().map_err(|_| bad())?;
        let end: u64 = b.trim().parse().map_err(|_| bad())?;
        if start >= end {
            return Err(bad());
        }
        Ok(Self { start, end })
    }
}

impl fmt::Display for SeedRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}..{}", self.start, self.end)
    }
}

/// One varied field: a dotted path into the scenario and the values it takes, as written.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Override {
    /// Dotted path, e.g. `tracker.noise_um` or `coil_system.FourCoil.max_current_a`.
    pub path: String,
    /// Each value as written; parsed as JSON, or taken as a string when it is not JSON.
    pub values: Vec<String>,
}

impl FromStr for Override {
    type Err = SweepError;

    /// `path=v1,v2,...`; commas inside brackets, braces, parentheses or quotes do not split.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (path, values) = s.split_once('=').ok_or_else(|| {
            SweepError::Argument(format!("--set {s}: expected path=value[,value...]"))
        })?;
        let path = path.trim();
        if path.is_empty() || path.split('.').any(str::is_empty) {
            return Err(SweepError::Argument(format!(
                "--set {s}: the path must be dot-separated field names"
            )));
        }
        let values = split_top_level(values);
        if values.iter().any(String::is_empty) {
            return Err(SweepError::Argument(format!(
                "--set {s}: empty value in the list"
            )));
        }
        Ok(Self {
            path: path.to_owned(),
            values,
        })
    }
}

/// Splits on commas that are not nested in `()`, `[]`, `{}` or a `"..."` string.
fn split_top_level(s: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut depth = 0i32;
    let (mut in_string, mut escaped) = (false, false);
    let mut current = String::new();
    for c in s.chars() {
        if in_string {
            current.push(c);
            match (escaped, c) {
                (true, _) => escaped = false,
                (false, '\\') => escaped = true,
                (false, '"') => in_string = false,
                _ => {}
            }
            continue;
        }
        match c {
            '"' => in_string = true,
            '(' | '[' | '{' => depth += 1,
            ')' | ']' | '}' => depth -= 1,
            ',' if depth == 0 => {
                out.push(current.trim().to_owned());
                current.clear();
                continue;
            }
            _ => {}
        }
        current.push(c);
    }
    out.push(current.trim().to_owned());
    out
}

/// The `index`-th (from 1) of `count` deterministic slices of the run list: run `i` (in plan
/// order) belongs to shard `i mod count + 1`, so every shard gets every setting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which slice, 1..=count.
    pub index: u64,
    /// How many slices.
    pub count: u64,
}

impl Shard {
    /// True when run number `position` of the plan belongs to this shard.
    #[must_use]
    pub fn contains(&self, position: u64) -> bool {
        position % self.count == self.index - 1
    }
}

impl FromStr for Shard {
    type Err = SweepError;

    /// `K/N` with 1 <= K <= N.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || SweepError::Argument(format!("--shard {s}: expected K/N with 1 <= K <= N"));
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let index: u64 = k.trim().parse().map_err(|_| bad())?;
        let count: u64 = n.trim().parse().map_err(|_| bad())?;
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn seeds_parse_half_open() {
        let r: SeedRange = "3..7".parse().unwrap();
        assert_eq!(r.iter().collect::<Vec<_>>(), vec![3, 4, 5, 6]);
        assert!("7..7".parse::<SeedRange>().is_err());
        assert!("7..3".parse::<SeedRange>().is_err());
        assert!("x..3".parse::<SeedRange>().is_err());
        assert!("5".parse::<SeedRange>().is_err());
    }

    #[test]
    fn override_values_split_only_at_top_level() {
        let o: Override = r#"controller={"Pi":{"kp_n_per_m":1,"ki_n_per_m_s":2}},Auto,"a,b""#
            .parse()
            .unwrap();
        assert_eq!(o.path, "controller");
        assert_eq!(
            o.values,
            vec![
                r#"{"Pi":{"kp_n_per_m":1,"ki_n_per_m_s":2}}"#,
                "Auto",
                r#""a,b""#
            ]
        );
        let o: Override = "tracker.noise_um = 0, 20,40".parse().unwrap();
        assert_eq!(o.path, "tracker.noise_um");
        assert_eq!(o.values, vec!["0", "20", "40"]);
        assert!("tracker.noise_um".parse::<Override>().is_err());
        assert!("tracker..noise_um=1".parse::<Override>().is_err());
        assert!("tracker.noise_um=1,,2".parse::<Override>().is_err());
    }

    #[test]
    fn shard_parse_bounds() {
        assert_eq!(
            "2/5".parse::<Shard>().unwrap(),
            Shard { index: 2, count: 5 }
        );
        assert!("0/5".parse::<Shard>().is_err());
        assert!("6/5".parse::<Shard>().is_err());
        assert!("1/0".parse::<Shard>().is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]
        #[test]
        fn shards_partition_the_run_list(count in 1u64..9, runs in 0u64..200) {
            for position in 0..runs {
                let owners = (1..=count)
                    .filter(|&index| Shard { index, count }.contains(position))
                    .count();
                prop_assert_eq!(owners, 1);
            }
        }
    }
}
