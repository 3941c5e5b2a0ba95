//! The FEA engine's error type.

use std::path::PathBuf;

use thiserror::Error;

/// The install command printed when gmsh or ccx is missing.
pub const INSTALL_HINT: &str = "apt-get install -y gmsh calculix-ccx";

/// Everything that can go wrong between a design and a dataset. Every variant names the file,
/// line, field or case it is about.
#[derive(Debug, Error)]
pub enum FeaError {
    /// An external tool (gmsh or ccx) is not installed or not on `PATH`.
    #[error("`{tool}` was not found on PATH; install it with `{INSTALL_HINT}` (Debian/Ubuntu)")]
    ToolMissing {
        /// The executable looked for.
        tool: &'static str,
    },
    /// The design cannot be meshed (e.g. a chamber open at the base or tip).
    #[error("design: {field}: {message}")]
    Design {
        /// The design key concerned.
        field: String,
        /// What is wrong and what would be valid.
        message: String,
    },
    /// An option or load case is out of range.
    #[error("{field}: {message}")]
    Invalid {
        /// The option or field concerned (e.g. `load_fractions[2]`, `case-0003.pressure`).
        field: String,
        /// What is wrong and what would be valid.
        message: String,
    },
    /// A file or folder could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path concerned.
        path: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// A file that this crate reads (mesh `.inp`, `.dat`, `.frd`, `.sta`, campaign JSON, CSV) is
    /// malformed.
    #[error("{file}: line {line}: {message}")]
    Parse {
        /// The file (name or path).
        file: String,
        /// 1-based line number (0 when the problem is with the file as a whole).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// gmsh ran but did not produce a usable mesh.
    #[error("gmsh failed ({}) in {}: {message}", exit_text(*status), dir.display())]
    Mesher {
        /// The folder it ran in (holds `mesh.geo` and `gmsh.log`).
        dir: PathBuf,
        /// Its exit status; minus the signal's number when a signal killed it.
        status: i32,
        /// The last lines of its output.
        message: String,
    },
    /// The mesh lacks something the model needs (e.g. no node on a surface path).
    #[error("mesh: {0}")]
    Mesh(String),
    /// ccx ran but failed for a reason other than a limit point (input error, crash).
    #[error("ccx failed ({}) in {}: {message}", exit_text(*status), dir.display())]
    Solver {
        /// The case folder (holds `job.inp` and `ccx.log`).
        dir: PathBuf,
        /// Its exit status; minus the signal's number when a signal killed it.
        status: i32,
        /// The error lines of its output.
        message: String,
    },
    /// An external tool ran longer than its wall-clock limit and was killed.
    #[error("{tool} ran past its wall-clock limit of {limit_s} s in {} and was killed", dir.display())]
    Timeout {
        /// `gmsh` or `ccx`.
        tool: &'static str,
        /// The limit `[s]`.
        limit_s: f64,
        /// The folder it ran in.
        dir: PathBuf,
    },
    /// An external tool made no progress (no increment converged) for its stall limit and was
    /// killed.
    #[error("{tool} made no progress for {limit_s:.0} s in {} and was killed", dir.display())]
    Stalled {
        /// `ccx`.
        tool: &'static str,
        /// The stall limit that ended it `[s]`.
        limit_s: f64,
        /// How long it ran in all `[s]`.
        seconds: f64,
        /// The folder it ran in.
        dir: PathBuf,
    },
    /// The run was interrupted by a signal (SIGINT, SIGTERM, SIGHUP); the tool was stopped.
    #[error("interrupted by a signal while {tool} ran in {}; the case stays `running` and is redone on resume", dir.display())]
    Interrupted {
        /// `gmsh` or `ccx`.
        tool: &'static str,
        /// The folder it ran in.
        dir: PathBuf,
    },
    /// A case folder is locked by another runner.
    #[error("{}", message)]
    Locked {
        /// Who holds it.
        message: String,
    },
    /// A campaign folder does not match the campaign asked for (different design or cases).
    #[error("campaign {}: {message}", dir.display())]
    Campaign {
        /// The campaign folder.
        dir: PathBuf,
        /// What does not match, and what to do.
        message: String,
    },
}

impl FeaError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> FeaError {
        FeaError::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn parse(file: impl Into<String>, line: usize, message: impl Into<String>) -> Self {
        FeaError::Parse {
            file: file.into(),
            line,
            message: message.into(),
        }
    }

    pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        FeaError::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// An exit status in words: `exit status 3`, or `killed by signal 9 (SIGKILL)` for the negative
/// numbers that stand for a signal.
pub fn exit_text(status: i32) -> String {
    if status >= 0 {
        return format!("exit status {status}");
    }
    let signal = -status;
    let name = match signal {
        1 => " (SIGHUP)",
        2 => " (SIGINT)",
        4 => " (SIGILL)",
        6 => " (SIGABRT)",
        7 => " (SIGBUS)",
        8 => " (SIGFPE)",
        9 => " (SIGKILL: out of memory, or killed by hand)",
        11 => " (SIGSEGV: the program crashed)",
        13 => " (SIGPIPE)",
        15 => " (SIGTERM)",
        _ => "",
    };
    format!("killed by signal {signal}{name}")
}

/// A number as a message shows it: plain where that is short, in exponent form otherwise
/// (`1e300`, not 301 digits).
pub(crate) fn short_number(v: f64) -> String {
    let plain = format!("{v}");
    if plain.len() > 12 {
        format!("{v:e}")
    } else {
        plain
    }
}
