//! `sim-runner`: the magnav command-line tool.

fn main() {
    println!("sim-runner: under construction");
}
