//! `sim-runner`: the magnav command-line tool.

use std::fs::File;
use std::io::{BufReader, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use sim_runner::scenario::Scenario;
use sim_runner::{field_tool, numfmt::shortest, table2};
use std::io::IsTerminal;

/// Autonomous navigation of magnetic microrobots: simulation and tools.
#[derive(Parser)]
#[command(name = "sim-runner", version, about)]
struct Cli {
    /// What to do (default: run the built-in fig8 scenario).
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario: writes trace.csv, currents.csv, events.csv, summary.json and SVG figures.
    Run {
        /// The scenario file (RON).
        file: PathBuf,
        /// Output directory (default: out/<scenario name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Redraw a run's figures from its output files (scenario.ron, trace.csv, currents.csv, ...).
    Plot {
        /// The run's output directory.
        dir: PathBuf,
    },
    /// Many seeded runs of a scenario in parallel (overrides x seeds), with statistics and plots.
    Sweep(sim_runner::sweep::SweepArgs),
    /// Combine the outputs of sweep shards into one summary.
    Merge(sim_runner::sweep::MergeArgs),
    /// Check scenario files: every problem as file:line:col; exit status 2 on any error.
    Validate {
        /// Scenario files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Reproduce the seed paper's Table 2 from the reconstructed coil geometry.
    Table2 {
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
        /// The cases (default: the shipped scenarios/table2.ron, built in).
        #[arg(long)]
        file: Option<PathBuf>,
    },
    /// Run a planner on a MovingAI map and scenario file: one CSV line per row, then a summary.
    BenchPlanner {
        /// The `.map` file.
        #[arg(long)]
        map: PathBuf,
        /// The `.scen` file (version 1).
        #[arg(long)]
        scen: PathBuf,
        /// `dstar` or `astar`.
        #[arg(long, default_value = "dstar")]
        planner: planner_dstar::bench::PlannerKind,
        /// 8 (MovingAI's rule: diagonals without corner cutting) or 4.
        #[arg(long, default_value_t = 8, value_parser = parse_connectivity)]
        connectivity: u8,
    },
    /// Solve a MovingAI MAPF instance (the first N agents of a scenario file) and check the plan.
    Mapf {
        /// The `.map` file.
        #[arg(long)]
        map: PathBuf,
        /// The `.scen` file.
        #[arg(long)]
        scen: PathBuf,
        /// How many agents (the first N rows).
        #[arg(long)]
        agents: usize,
        /// `lacam`, `lacam-star`, `pibt` or `prioritized`.
        #[arg(long, default_value = "lacam")]
        solver: String,
        /// Wall-clock budget, s.
        #[arg(long, default_value_t = 10.0)]
        time_limit: f64,
        /// Write the plan here: one line per agent, `id: (x,y) (x,y) ...`.
        #[arg(long)]
        plan_out: Option<PathBuf>,
    },
    /// B and gradient of circular loops at points read from a CSV file.
    Field {
        /// Input CSV (columns: loop_radius_m, loop_center_{x,y,z}_m, turns, current_a, px, py,
        /// pz, optional axis_{x,y,z}).
        #[arg(long)]
        input: PathBuf,
        /// Output CSV (default: standard output).
        #[arg(long)]
        output: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let outcome = match cli.command {
        None => run_default(),
        Some(command) => dispatch(command),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", report(&e));
            ExitCode::from(2)
        }
    }
}

/// The error and its causes, each said once: many of the libraries' errors end with their
/// source's own text (`file: cannot read: No such file`), which `{:#}` then repeated.
fn report(e: &anyhow::Error) -> String {
    let mut out = e.to_string();
    for cause in e.chain().skip(1) {
        let cause = cause.to_string();
        if !out.ends_with(&cause) {
            out.push_str(": ");
            out.push_str(&cause);
        }
    }
    out
}

fn dispatch(command: Command) -> Result<()> {
    match command {
        Command::Run { file, out, seed } => {
            let (scenario, warnings) = Scenario::load(&file)?;
            for w in &warnings {
                eprintln!("{w}");
            }
            run_scenario(scenario, out, seed)
        }
        Command::Validate { files } => run_validate(&files),
        Command::Plot { dir } => {
            let files = sim_runner::outputs::redraw(&dir)?;
            println!("wrote {}", files.join(", "));
            Ok(())
        }
        Command::Sweep(args) => {
            let report = sim_runner::sweep::run_sweep(&args.to_spec(), true)?;
            for w in &report.warnings {
                eprintln!("{w}");
            }
            // A rerun into the same directory is a restart: say so, or a finished sweep looks
            // like one that ran in no time.
            if report.reused > 0 {
                eprintln!(
                    "{} of {} runs reused from {} (same scenario and seed); delete their records \
                     there to run them again",
                    report.reused,
                    report.reused + report.executed,
                    report.out_dir.join("runs").display()
                );
            }
            println!("{}", report.table());
            Ok(())
        }
        Command::Merge(args) => {
            let report = sim_runner::sweep::merge(&args.dirs, &args.out_dir())?;
            for w in &report.warnings {
                eprintln!("{w}");
            }
            println!("{}", report.table());
            Ok(())
        }
        Command::Mapf {
            map,
            scen,
            agents,
            solver,
            time_limit,
            plan_out,
        } => run_mapf(
            &map,
            &scen,
            agents,
            &solver,
            time_limit,
            plan_out.as_deref(),
        ),
        Command::Table2 { json, file } => run_table2(json, file.as_deref()),
        Command::Field { input, output } => run_field(&input, output.as_deref()),
        Command::BenchPlanner {
            map,
            scen,
            planner,
            connectivity,
        } => run_bench_planner(&map, &scen, planner, connectivity),
    }
}

/// The default scenario, built in so that `cargo run --release` works from any directory.
///
/// The seed's Fig. 7 (one robot, 4-coil system) until the three-robot Fig. 8 scenario meets its
/// goals reliably (see the runner's open issue).
const DEFAULT_SCENARIO: &str = include_str!("../../../scenarios/fig8_three_robots_64coil.ron");

fn run_default() -> Result<()> {
    let (scenario, warnings) =
        Scenario::load_str(DEFAULT_SCENARIO, "scenarios/fig8_three_robots_64coil.ron")?;
    for w in &warnings {
        eprintln!("{w}");
    }
    eprintln!(
        "running the built-in default scenario `{}` (see `sim-runner --help` for more)",
        scenario.name
    );
    run_scenario(scenario, None, None)
}

fn run_scenario(mut scenario: Scenario, out: Option<PathBuf>, seed: Option<u64>) -> Result<()> {
    if let Some(seed) = seed {
        scenario.seed = seed;
    }
    let dir = out.unwrap_or_else(|| PathBuf::from("out").join(&scenario.name));
    let bar = if std::io::stderr().is_terminal() {
        let b = ProgressBar::new(1000);
        b.set_style(
            ProgressStyle::with_template("{msg} [{bar:40}] {percent}% eta {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b.set_message(format!("simulating {} s", scenario.duration_s));
        Some(b)
    } else {
        None
    };
    let run = sim_runner::sim::run(&scenario, |f| {
        if let Some(b) = &bar {
            b.set_position((f * 1000.0) as u64);
        }
    })?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let files = sim_runner::outputs::write_all(&run, &scenario, &dir)?;
    let s = &run.summary;
    println!(
        "scenario {} (seed {}): {}",
        s.scenario,
        s.seed,
        if s.success { "SUCCESS" } else { "FAILED" }
    );
    for r in &s.robots {
        println!(
            "  {:<8} reached goal: {:<5} time {:>7}  rms tracking {:>6.1} um  max {:>6.1} um  path {:>7.0} um",
            r.name,
            r.reached_goal,
            r.time_to_goal_s
                .map_or("-".to_owned(), |t| format!("{t:.2} s")),
            r.rms_tracking_error_m * 1e6,
            r.max_tracking_error_m * 1e6,
            r.path_length_m * 1e6
        );
    }
    println!(
        "  collisions {}, limit violations {}, max current {:.3} A, energy {:.4} J, saturated {:.1} %",
        s.collisions,
        s.current_limit_violations,
        s.max_current_a,
        s.energy_j,
        100.0 * s.saturated_fraction
    );
    println!(
        "  {:.1} s simulated in {:.2} s ({:.0}x real time; {:.2} s of it setup, the loop alone \
         {:.0}x), tick p50 {:.0} us p99 {:.0} us ({:.0} us up to the last arrival; control side \
         p50 {:.0} us p99 {:.0} us, \
         slowest {:.0} us, {} over the control period), planner p99 {:.2} ms",
        s.sim_time_s,
        s.wall_time_s,
        s.sim_time_s / s.wall_time_s.max(1e-9),
        s.setup_s,
        s.sim_time_s / (s.wall_time_s - s.setup_s).max(1e-9),
        s.tick_us_p50,
        s.tick_us_p99,
        s.tick_us_p99_en_route,
        s.control_us_p50,
        s.control_us_p99,
        s.control_us_max,
        s.control_overruns,
        s.planner_ms_p99
    );
    println!("  wrote {}", files.join(", "));
    Ok(())
}

fn run_validate(files: &[PathBuf]) -> Result<()> {
    let mut errors = 0;
    for f in files {
        // The Table 2 file has its own format.
        if std::fs::read_to_string(f).is_ok_and(|t| t.contains("Table2File(")) {
            let text = std::fs::read_to_string(f)?;
            match table2::load_str(&text, &f.display().to_string()) {
                Ok(_) => println!("{}: ok", f.display()),
                Err(e) => {
                    errors += 1;
                    println!("{e}");
                }
            }
            continue;
        }
        match Scenario::load(f) {
            Ok((_, warnings)) => {
                for w in &warnings {
                    println!("{w}");
                }
                println!("{}: ok", f.display());
            }
            Err(e) => {
                errors += 1;
                println!("{e}");
            }
        }
    }
    if errors > 0 {
        anyhow::bail!("{errors} of {} scenario files have errors", files.len());
    }
    Ok(())
}

fn run_field(input: &std::path::Path, output: Option<&std::path::Path>) -> Result<()> {
    let file = File::open(input).with_context(|| format!("cannot open {}", input.display()))?;
    // Compute into memory first: an error must leave no output file behind.
    let mut buffer = Vec::new();
    let rows = field_tool::run(BufReader::new(file), &mut buffer)
        .with_context(|| format!("{}", input.display()))?;
    match output {
        Some(path) => {
            std::fs::write(path, &buffer)
                .with_context(|| format!("cannot write {}", path.display()))?;
            eprintln!("wrote {rows} rows to {}", path.display());
        }
        None => std::io::stdout().write_all(&buffer)?,
    }
    Ok(())
}

fn run_mapf(
    map: &std::path::Path,
    scen: &std::path::Path,
    agents: usize,
    solver: &str,
    time_limit: f64,
    plan_out: Option<&std::path::Path>,
) -> Result<()> {
    let solver = coordinator::Solver::from_name(solver).ok_or_else(|| {
        anyhow::anyhow!(
            "unknown solver `{solver}` (expected lacam, lacam-star, pibt or prioritized)"
        )
    })?;
    let max = sim_runner::scenario::MAX_MAPF_TIME_LIMIT_S;
    if !(time_limit > 0.0 && time_limit <= max) {
        anyhow::bail!("--time-limit must be in (0, {max}] s, got {time_limit:?}");
    }
    let limit = std::time::Duration::from_secs_f64(time_limit);
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    match plan_out {
        Some(path) => {
            let mut plan = Vec::new();
            coordinator::bench::run_mapf(
                map,
                scen,
                agents,
                solver,
                limit,
                Some(&mut plan),
                &mut out,
            )?;
            std::fs::write(path, plan)
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        None => {
            coordinator::bench::run_mapf(map, scen, agents, solver, limit, None, &mut out)?;
        }
    }
    Ok(())
}

fn parse_connectivity(s: &str) -> Result<u8, String> {
    match s {
        "4" => Ok(4),
        "8" => Ok(8),
        other => Err(format!("connectivity must be 4 or 8, got `{other}`")),
    }
}

fn run_bench_planner(
    map: &std::path::Path,
    scen: &std::path::Path,
    planner: planner_dstar::bench::PlannerKind,
    connectivity: u8,
) -> Result<()> {
    let connectivity = if connectivity == 4 {
        planner_dstar::Connectivity::Four
    } else {
        planner_dstar::Connectivity::Eight
    };
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    planner_dstar::bench::run(map, scen, planner, connectivity, &mut out)?;
    out.flush()?;
    Ok(())
}

fn um_str(v: f64) -> String {
    format!("{:.1}", v * 1e6)
}

fn run_table2(json: bool, file: Option<&std::path::Path>) -> Result<()> {
    let cases = match file {
        None => table2::load_str(table2::SHIPPED, "scenarios/table2.ron"),
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            table2::load_str(&text, &path.display().to_string())
        }
    }
    .map_err(anyhow::Error::msg)?;
    let results = cases
        .iter()
        .map(|c| table2::evaluate(c).with_context(|| c.name.clone()))
        .collect::<Result<Vec<_>>>()?;
    if json {
        let doc = serde_json::json!({ "cases": results });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    println!("Table 2 of Chowdhury et al. (IDETC 2015), rebuilt from the reconstructed geometry");
    println!(
        "(point-dipole force F = V (M . grad) B at the robot centroid, as the paper's Eq. 8)\n"
    );
    for (case, r) in cases.iter().zip(&results) {
        println!("{}: {}", case.name, case.description);
        println!(
            "  robot at ({}, {}, {}) um, {} x {} x {} um, M = ({}, {}, {}) A/m",
            um_str(case.robot_p_world.x),
            um_str(case.robot_p_world.y),
            um_str(case.robot_p_world.z),
            um_str(case.robot_size_m.x),
            um_str(case.robot_size_m.y),
            um_str(case.robot_size_m.z),
            shortest(case.robot_magnetisation_a_per_m.x),
            shortest(case.robot_magnetisation_a_per_m.y),
            shortest(case.robot_magnetisation_a_per_m.z),
        );
        println!(
            "  coil  filaments  centre (mm)                 current (A)  force/current (uN/A: x, y, z)"
        );
        for ((coil, i), f) in case
            .coils
            .iter()
            .zip(&r.paper_currents_a)
            .zip(&r.force_per_ampere_n)
        {
            let c = coil.filaments[0].frame().center_world();
            println!(
                "  {:>4}  {:>9}  ({:>7.3}, {:>7.3}, {:>7.3})  {:>11.3}  ({:>9.4}, {:>9.4}, {:>9.4})",
                coil.coil_id,
                coil.filaments.len(),
                c.x * 1e3,
                c.y * 1e3,
                c.z * 1e3,
                i,
                f[0] * 1e6,
                f[1] * 1e6,
                f[2] * 1e6
            );
        }
        let [fx, fy, fz] = r.force_from_paper_currents_n;
        println!(
            "  force of the paper's currents: ({:.4}, {:.4}, {:.4}) uN; paper: ({:.2}, {:.2}) uN; ratio x {:.3}",
            fx * 1e6,
            fy * 1e6,
            fz * 1e6,
            r.paper_force_n[0] * 1e6,
            r.paper_force_n[1] * 1e6,
            fx / r.paper_force_n[0]
        );
        println!(
            "  allocator              currents (A)                              force (uN: x, y, z)         outcome"
        );
        for (name, a) in &r.allocations {
            let currents: Vec<String> = a.currents_a.iter().map(|i| format!("{i:>7.4}")).collect();
            println!(
                "  {:<21}  [{}]  ({:>7.4}, {:>7.4}, {:>7.4})  {}",
                name,
                currents.join(", "),
                a.achieved_force_n[0] * 1e6,
                a.achieved_force_n[1] * 1e6,
                a.achieved_force_n[2] * 1e6,
                a.outcome
            );
        }
        println!();
    }
    Ok(())
}
