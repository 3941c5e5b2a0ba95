//! `softkin`: the command line of the softkin toolkit. Thin: parses arguments, reads and writes
//! files, prints tables; all modelling lives in the `softkin` library.

mod args;
mod calibrate;
mod convert;
mod demo;
mod fea;
mod files;
mod fit;
mod learn;
mod output;
mod plot;
mod progress;
mod simulate;
mod table;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    match run(args::Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: args::Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        args::Command::Fit(a) => fit::run(&a),
        args::Command::Simulate(a) => simulate::run(&a),
        args::Command::Fea(a) => fea::run(&a),
        args::Command::Train(a) => learn::train(&a),
        args::Command::Predict(a) => learn::predict(&a),
        args::Command::Evaluate(a) => learn::evaluate(&a),
        args::Command::Plot(c) => plot::run(&c),
        args::Command::Calibrate(a) => calibrate::run(&a),
        args::Command::Convert(a) => convert::run(&a),
        args::Command::Demo(a) => demo::run(&a),
    }
}
