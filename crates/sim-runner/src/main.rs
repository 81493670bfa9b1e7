//! `sim-runner`: the magnav command-line tool.

use std::fs::File;
use std::io::{BufReader, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use sim_runner::{field_tool, numfmt::shortest, table2};

/// Autonomous navigation of magnetic microrobots: simulation and tools.
#[derive(Parser)]
#[command(name = "sim-runner", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Reproduce the seed paper's Table 2 from the reconstructed coil geometry.
    Table2 {
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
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
        Command::Table2 { json } => run_table2(json),
        Command::Field { input, output } => run_field(&input, output.as_deref()),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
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

fn um_str(v: f64) -> String {
    format!("{:.1}", v * 1e6)
}

fn run_table2(json: bool) -> Result<()> {
    let cases = table2::cases();
    let results = cases
        .iter()
        .map(|c| table2::evaluate(c).with_context(|| c.name.to_owned()))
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
            "  force of the paper's currents: ({:.4}, {:.4}, {:.4}) uN; paper: ({:.2}, {:.2}) uN; ratio x {:.3}\n",
            fx * 1e6,
            fy * 1e6,
            fz * 1e6,
            r.paper_force_n[0] * 1e6,
            r.paper_force_n[1] * 1e6,
            fx / r.paper_force_n[0]
        );
    }
    Ok(())
}
