//! The run list of a sweep: settings (one per combination of override values) times seeds.

use serde::{Deserialize, Serialize};

use super::spec::{Override, SeedRange, Shard};

/// One combination of override values.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Setting {
    /// Position in the plan, from 0.
    pub index: usize,
    /// One value (as written) per override path, in the order of [`SweepPlan::paths`].
    pub values: Vec<String>,
}

impl Setting {
    /// `path=value path=value`, or `base` when nothing is overridden.
    #[must_use]
    pub fn label(&self, paths: &[String]) -> String {
        if self.values.is_empty() {
            return "base".to_owned();
        }
        paths
            .iter()
            .zip(&self.values)
            .map(|(p, v)| format!("{p}={v}"))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// One run: a setting and a seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct RunKey {
    /// The setting's index.
    pub setting: usize,
    /// The seed.
    pub seed: u64,
}

impl RunKey {
    /// The run's name in `runs/<id>.json` and `runs.csv`.
    #[must_use]
    pub fn id(&self) -> String {
        format!("s{:04}-seed{}", self.setting, self.seed)
    }
}

/// Everything that identifies a sweep, as saved in `sweep.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SweepPlan {
    /// The base scenario file, as given.
    pub file: String,
    /// Fingerprint of the base scenario's content (see [`super::fingerprint`]).
    pub base_fingerprint: String,
    /// The overridden paths.
    pub paths: Vec<String>,
    /// The settings, first override slowest, last fastest.
    pub settings: Vec<Setting>,
    /// The seeds of every setting.
    pub seeds: SeedRange,
}

impl SweepPlan {
    /// The cartesian product of the override values (one empty setting without overrides).
    #[must_use]
    pub fn new(
        file: String,
        base_fingerprint: String,
        overrides: &[Override],
        seeds: SeedRange,
    ) -> Self {
        let mut combos: Vec<Vec<String>> = vec![Vec::new()];
        for o in overrides {
            combos = combos
                .into_iter()
                .flat_map(|prefix| {
                    o.values.iter().map(move |v| {
                        let mut c = prefix.clone();
                        c.push(v.clone());
                        c
                    })
                })
                .collect();
        }
        Self {
            file,
            base_fingerprint,
            paths: overrides.iter().map(|o| o.path.clone()).collect(),
            settings: combos
                .into_iter()
                .enumerate()
                .map(|(index, values)| Setting { index, values })
                .collect(),
            seeds,
        }
    }

    /// Every run, setting by setting, seeds in order.
    pub fn runs(&self) -> impl Iterator<Item = RunKey> + '_ {
        self.settings.iter().flat_map(|s| {
            self.seeds.iter().map(move |seed| RunKey {
                setting: s.index,
                seed,
            })
        })
    }

    /// The runs of one shard (all of them without one).
    #[must_use]
    pub fn shard_runs(&self, shard: Option<Shard>) -> Vec<RunKey> {
        self.runs()
            .enumerate()
            .filter(|(i, _)| shard.is_none_or(|s| s.contains(*i as u64)))
            .map(|(_, k)| k)
            .collect()
    }

    /// Why `other` is not the same sweep (the file name may differ between machines).
    #[must_use]
    pub fn difference(&self, other: &SweepPlan) -> Option<String> {
        if self.base_fingerprint != other.base_fingerprint {
            Some(format!(
                "the base scenario differs ({} vs {})",
                self.file, other.file
            ))
        } else if self.paths != other.paths || self.settings != other.settings {
            Some("the overrides differ".to_owned())
        } else if self.seeds != other.seeds {
            Some(format!(
                "the seeds differ ({} vs {})",
                self.seeds, other.seeds
            ))
        } else {
            None
        }
    }
}

/// `sweep.json`: the plan and the slice of it a directory holds.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Manifest {
    /// The sweep.
    pub plan: SweepPlan,
    /// The shard run into this directory, `None` for all runs (or a merge).
    pub shard: Option<Shard>,
}
