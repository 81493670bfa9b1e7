//! Command-line arguments of `sim-runner sweep` and `sim-runner merge`, ready to flatten into
//! the binary's clap parser.

use std::path::PathBuf;

use super::spec::{Override, SeedRange, Shard, SweepSpec};

/// `sim-runner sweep FILE [--runs N | --seeds A..B] [--set path=v1,v2]... [--jobs J] [--out DIR]
/// [--shard K/N] [--timeout S]`.
#[derive(Debug, Clone, clap::Args)]
pub struct SweepArgs {
    /// The base scenario file (RON).
    pub file: PathBuf,
    /// Run seeds 0..N (default 10).
    #[arg(long, conflicts_with = "seeds")]
    pub runs: Option<u64>,
    /// Run seeds A..B (B excluded).
    #[arg(long)]
    pub seeds: Option<SeedRange>,
    /// Vary a field: `path.to.field=v1,v2` (repeatable; the settings are the cartesian product).
    /// Enum variants with data are path segments (`coil_system.FourCoil.max_current_a=3,5`);
    /// values are JSON or bare words (`allocator=MinPower,DirectionPreserving`).
    #[arg(long = "set", value_name = "PATH=V1,V2")]
    pub set: Vec<Override>,
    /// Worker threads (0: every core; at most one per run).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Output directory (default: out/sweep/STEM, STEM the scenario file name without extension).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run only the K-th of N slices of the run list (1 <= K <= N).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,
    /// Wall-clock limit per run, s; a run over it is recorded as `timeout`.
    #[arg(long, value_name = "SECONDS")]
    pub timeout: Option<f64>,
}

impl SweepArgs {
    /// The sweep these arguments ask for.
    #[must_use]
    pub fn to_spec(&self) -> SweepSpec {
        let stem = self
            .file
            .file_stem()
            .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned());
        SweepSpec {
            file: self.file.clone(),
            seeds: self
                .seeds
                .unwrap_or_else(|| SeedRange::runs(self.runs.unwrap_or(10))),
            overrides: self.set.clone(),
            jobs: self.jobs,
            out_dir: self
                .out
                .clone()
                .unwrap_or_else(|| PathBuf::from("out").join("sweep").join(stem)),
            shard: self.shard,
            timeout_s: self.timeout,
        }
    }
}

/// `sim-runner merge DIR... [--out DIR]`.
#[derive(Debug, Clone, clap::Args)]
pub struct MergeArgs {
    /// Sweep output directories (shards) of one sweep.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Where the merged sweep goes (default: out/sweep/merged).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

impl MergeArgs {
    /// The output directory.
    #[must_use]
    pub fn out_dir(&self) -> PathBuf {
        self.out
            .clone()
            .unwrap_or_else(|| PathBuf::from("out").join("sweep").join("merged"))
    }
}
