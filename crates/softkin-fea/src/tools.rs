//! Finding and running the external tools (gmsh, ccx) with a wall-clock limit.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::error::FeaError;

/// The external tools, located on `PATH`, with their versions.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tools {
    /// The gmsh executable.
    pub gmsh: PathBuf,
    /// gmsh's version (`gmsh --version`, e.g. `4.8.4`).
    pub gmsh_version: String,
    /// The CalculiX executable.
    pub ccx: PathBuf,
    /// CalculiX's version (`ccx -v`, e.g. `2.20`).
    pub ccx_version: String,
}

fn find_on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

/// Locate one executable on `PATH`; a missing one is [`FeaError::ToolMissing`], whose message
/// says `apt-get install -y gmsh calculix-ccx`.
pub fn find_tool(tool: &'static str) -> Result<PathBuf, FeaError> {
    find_on_path(tool).ok_or(FeaError::ToolMissing { tool })
}

fn version_of(exe: &Path, arg: &str, prefix: &str) -> String {
    let out = Command::new(exe).arg(arg).stdin(Stdio::null()).output();
    let Ok(out) = out else {
        return "unknown".into();
    };
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    text.lines()
        .map(str::trim)
        .find_map(|l| {
            if prefix.is_empty() {
                (!l.is_empty()).then(|| l.to_owned())
            } else {
                l.strip_prefix(prefix).map(|v| v.trim().to_owned())
            }
        })
        .unwrap_or_else(|| "unknown".into())
}

impl Tools {
    /// Locate gmsh and ccx on `PATH` and ask their versions.
    pub fn locate() -> Result<Tools, FeaError> {
        let gmsh = find_tool("gmsh")?;
        let ccx = find_tool("ccx")?;
        Ok(Tools {
            gmsh_version: version_of(&gmsh, "--version", ""),
            ccx_version: version_of(&ccx, "-v", "This is Version"),
            gmsh,
            ccx,
        })
    }
}

/// How a tool run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RunReport {
    /// Exit status; minus the signal's number when a signal killed it.
    pub status: i32,
    /// Wall time `[s]`.
    pub seconds: f64,
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// Make SIGINT, SIGTERM and SIGHUP stop the campaign cleanly instead of killing the process: the
/// running tools are stopped, their cases stay `running` (redone on resume), no new case
/// starts, and [`crate::run_campaign`] returns [`FeaError::Interrupted`]. Call it once before a
/// run (the CLI does); a second signal after that still only sets the flag.
pub fn stop_on_signals() {
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
        unsafe {
            libc::signal(sig, on_signal as *const () as libc::sighandler_t);
        }
    }
}

/// Whether a stop signal arrived (see [`stop_on_signals`]).
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// Run `exe args` in `dir` with stdout and stderr to `dir/log`, the environment extended by
/// `env`, killed after `limit` (→ [`FeaError::Timeout`]) or when a stop signal arrives
/// (→ [`FeaError::Interrupted`]). The child gets SIGKILL when the thread that started it dies
/// (Linux `PR_SET_PDEATHSIG`): a runner killed with SIGKILL leaves no orphaned ccx or gmsh.
pub(crate) fn run_logged(
    tool: &'static str,
    exe: &Path,
    args: &[&str],
    dir: &Path,
    log: &str,
    env: &[(&str, String)],
    limit: Duration,
) -> Result<RunReport, FeaError> {
    let log_path = dir.join(log);
    let out = File::create(&log_path).map_err(|e| FeaError::io(&log_path, e))?;
    let err = out.try_clone().map_err(|e| FeaError::io(&log_path, e))?;
    let mut cmd = Command::new(exe);
    cmd.args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err);
    for (k, v) in env {
        cmd.env(k, v);
    }
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::process::CommandExt;
        // SAFETY: prctl is async-signal-safe; nothing else runs between fork and exec.
        unsafe {
            cmd.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
    }
    let start = Instant::now();
    let mut child = cmd.spawn().map_err(|e| FeaError::io(exe, e))?;
    loop {
        match child.try_wait() {
            Ok(Some(status)) => {
                #[cfg(unix)]
                let code = {
                    use std::os::unix::process::ExitStatusExt;
                    status
                        .code()
                        .unwrap_or_else(|| -status.signal().unwrap_or(1))
                };
                #[cfg(not(unix))]
                let code = status.code().unwrap_or(-1);
                return Ok(RunReport {
                    status: code,
                    seconds: start.elapsed().as_secs_f64(),
                });
            }
            Ok(None) => {
                if interrupted() {
                    let _ = child.kill();
                    let _ = child.wait();
                    return Err(FeaError::Interrupted {
                        tool,
                        dir: dir.to_path_buf(),
                    });
                }
                if start.elapsed() > limit {
                    let _ = child.kill();
                    let _ = child.wait();
                    return Err(FeaError::Timeout {
                        tool,
                        limit_s: limit.as_secs_f64(),
                        dir: dir.to_path_buf(),
                    });
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            Err(e) => return Err(FeaError::io(exe, e)),
        }
    }
}

/// The last `n` lines of a text, for error messages.
pub(crate) fn tail(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}
