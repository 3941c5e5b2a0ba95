//! `softkin`: the command line of the softkin toolkit. Thin: parses arguments, reads and writes
//! files, prints tables; all modelling lives in the `softkin` library.

mod against_fea;
mod args;
mod calibrate;
mod convert;
mod demo;
mod fea;
mod files;
mod fit;
mod fk;
mod ik;
mod learn;
mod output;
mod plot;
mod progress;
mod simulate;
mod table;
mod view;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    // A signal removes the temporary files of writes in progress (`softkin fea` runs its own
    // handler, which stops its tools first).
    softkin::files::remove_temporary_files_on_signals();
    match run(args::Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", describe(&e));
            ExitCode::from(2)
        }
    }
}

/// The error with its causes, each said once: a cause whose text its wrapper already shows (an
/// I/O error a file error prints, say) is not repeated.
fn describe(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let cause = cause.to_string();
        if text.is_empty() || cause.starts_with(&text) {
            // A cause that begins with all said so far (`campaign c` wrapping `campaign c: …`)
            // says it again in full.
            text = cause;
        } else if !text.contains(&cause) {
            text.push_str(": ");
            text.push_str(&cause);
        }
    }
    text
}

fn run(cli: args::Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        args::Command::Fit(a) => fit::run(&a),
        args::Command::Simulate(a) => simulate::run(&a),
        args::Command::Fea(a) => fea::run(&a),
        args::Command::Train(a) => learn::train(&a),
        args::Command::Predict(a) => learn::predict(&a),
        args::Command::Fk(a) => fk::run(&a),
        args::Command::Evaluate(a) => learn::evaluate(&a),
        args::Command::Ik(a) => ik::run(&a),
        args::Command::Plot(c) => plot::run(&c),
        args::Command::Calibrate(a) => calibrate::run(&a),
        args::Command::Convert(a) => convert::run(&a),
        args::Command::Demo(a) => demo::run(&a),
        args::Command::View(a) => view::run(&a),
    }
}

#[cfg(test)]
mod tests {
    use super::describe;
    use anyhow::Context;

    #[test]
    fn each_cause_is_said_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        /// An error that prints its source and also returns it (as thiserror's do).
        #[derive(Debug)]
        struct Shows {
            source: std::io::Error,
        }
        impl std::fmt::Display for Shows {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "camp/campaign.json: {}", self.source)
            }
        }
        impl std::error::Error for Shows {
            fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
                Some(&self.source)
            }
        }
        let e = Err::<(), _>(Shows { source: io })
            .context("cannot collect the campaign camp")
            .unwrap_err();
        assert_eq!(
            describe(&e),
            "cannot collect the campaign camp: camp/campaign.json: no such file"
        );
        let e = Err::<(), _>(std::io::Error::other("disk full"))
            .context("cannot write a.json")
            .unwrap_err();
        assert_eq!(describe(&e), "cannot write a.json: disk full");
        let e = Err::<(), _>(std::io::Error::other("campaign c: its mesh differs"))
            .context("campaign c")
            .unwrap_err();
        assert_eq!(describe(&e), "campaign c: its mesh differs");
    }
}
