//! The `deadend-eval` command line: `run | sweep | watch | select | rank | merge | tables | onnx`
//! (`args`), the modes (`modes`) and what they share (`methods`).

mod args;
mod methods;
mod modes;

pub use args::{Cli, Command, modernise, parse};
pub use methods::METHODS;

/// Runs the parsed command line.
pub fn main_with(cli: Cli) -> anyhow::Result<()> {
    match &cli.command {
        Command::Run(a) => modes::run(a),
        Command::Sweep(a) => modes::sweep(a),
        Command::Watch(a) => modes::watch(a),
        Command::Select(a) => modes::select(a),
        Command::Rank(a) => modes::rank(a),
        Command::Merge(a) => modes::merge(a),
        Command::Tables(a) => modes::tables(a),
        Command::Onnx(a) => modes::onnx(a),
    }
}
