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
        // An ignored signal (`nohup`'s SIGHUP) stays ignored: a hang-up does not stop a
        // campaign started to outlive its terminal.
        if softkin::files::signal_ignored(sig) {
            continue;
        }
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

/// What stops a tool run besides its own end: a total wall-clock limit, and a stall limit on a
/// progress count the run grows (ccx's converged increments).
pub(crate) struct Watch<'a> {
    /// Killed when the run has lasted this long (→ [`FeaError::Timeout`]).
    pub total: Option<Duration>,
    /// Killed when the count has not grown for this long (→ [`FeaError::Stalled`]).
    pub stall: Option<Stall<'a>>,
}

impl Watch<'_> {
    /// A total wall-clock limit only.
    pub fn total(limit: Duration) -> Watch<'static> {
        Watch {
            total: Some(limit),
            stall: None,
        }
    }
}

/// The stall limit of a [`Watch`].
pub(crate) struct Stall<'a> {
    /// The longest time without progress.
    pub limit: Duration,
    /// When set, the limit grows to this many times the longest interval between two counts
    /// seen so far (a run whose every increment is slow is not taken for stalled).
    pub adaptive: Option<u32>,
    /// The progress so far (read every [`STALL_POLL`]).
    pub progress: &'a dyn Fn() -> usize,
}

/// The state of a stall watch: the count last seen, when it last grew and the longest interval
/// between two growths (times since the start of the run).
#[derive(Debug, Default)]
struct StallClock {
    count: usize,
    grew: Duration,
    longest: Duration,
}

impl StallClock {
    /// Take the count read at `now`; the limit that is passed, if the run has stalled.
    fn observe(&mut self, stall: &Stall<'_>, now: Duration, count: usize) -> Option<Duration> {
        if count > self.count {
            self.count = count;
            self.longest = self.longest.max(now - self.grew);
            self.grew = now;
        }
        let limit = stall
            .adaptive
            .map_or(stall.limit, |k| stall.limit.max(self.longest * k));
        (now - self.grew > limit).then_some(limit)
    }
}

/// How often a stall watch reads the progress.
const STALL_POLL: Duration = Duration::from_secs(1);

/// Run `exe args` in `dir` with stdout and stderr to `dir/log`, the environment extended by
/// `env`, killed at a limit of `watch` (→ [`FeaError::Timeout`], [`FeaError::Stalled`]) or when
/// a stop signal arrives (→ [`FeaError::Interrupted`]; also when the child itself dies of a stop
/// signal that reaches this process within [`SIGNAL_SPREAD`], as a scheduler's signal to every
/// process of a job does). The child gets SIGKILL when the thread that started it dies
/// (Linux `PR_SET_PDEATHSIG`): a runner killed with SIGKILL leaves no orphaned ccx or gmsh.
pub(crate) fn run_logged(
    tool: &'static str,
    exe: &Path,
    args: &[&str],
    dir: &Path,
    log: &str,
    env: &[(&str, String)],
    watch: &Watch<'_>,
) -> Result<RunReport, FeaError> {
    let mut cmd = logged_command(exe, args, dir, &dir.join(log), env)?;
    let start = Instant::now();
    let mut child = cmd.spawn().map_err(|e| FeaError::io(exe, e))?;
    let mut clock = StallClock::default();
    let mut polled = start;
    loop {
        match child.try_wait() {
            Ok(Some(status)) => {
                let code = exit_code(status);
                if STOP_SIGNALS.iter().any(|&s| code == -s) && interrupted_within(SIGNAL_SPREAD) {
                    return Err(FeaError::Interrupted {
                        tool,
                        dir: dir.to_path_buf(),
                    });
                }
                return Ok(RunReport {
                    status: code,
                    seconds: start.elapsed().as_secs_f64(),
                });
            }
            Ok(None) => {
                let stop = why_stop(tool, dir, watch, start, &mut clock, &mut polled);
                if let Some(error) = stop {
                    let _ = child.kill();
                    let _ = child.wait();
                    return Err(error);
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            Err(e) => return Err(FeaError::io(exe, e)),
        }
    }
}

/// The signals that stop a campaign ([`stop_on_signals`]), as numbers.
const STOP_SIGNALS: [i32; 3] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP];

/// How long after a tool died of a stop signal this process's own may still arrive: a signal
/// sent to every process of a job (Slurm's `scancel`, a time limit) reaches them one by one.
const SIGNAL_SPREAD: Duration = Duration::from_secs(2);

/// Whether a stop signal has arrived, or arrives within `limit`.
fn interrupted_within(limit: Duration) -> bool {
    let until = Instant::now() + limit;
    while !interrupted() && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(20));
    }
    interrupted()
}

/// The command `exe args` in `dir`, stdin closed, stdout and stderr to `log_path`, the
/// environment extended by `env`; on Linux the child is killed when its parent thread dies.
fn logged_command(
    exe: &Path,
    args: &[&str],
    dir: &Path,
    log_path: &Path,
    env: &[(&str, String)],
) -> Result<Command, FeaError> {
    let out = File::create(log_path).map_err(|e| FeaError::io(log_path, e))?;
    let err = out.try_clone().map_err(|e| FeaError::io(log_path, e))?;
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
    Ok(cmd)
}

/// A child's exit status as a number: its exit code, or minus the signal that killed it.
fn exit_code(status: std::process::ExitStatus) -> i32 {
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        status
            .code()
            .unwrap_or_else(|| -status.signal().unwrap_or(1))
    }
    #[cfg(not(unix))]
    {
        status.code().unwrap_or(-1)
    }
}

/// Why a child started at `start` must be stopped now, if it must: a stop signal, the total
/// limit of `watch`, or (read every [`STALL_POLL`], the last read at `polled`) a stall.
fn why_stop(
    tool: &'static str,
    dir: &Path,
    watch: &Watch<'_>,
    start: Instant,
    clock: &mut StallClock,
    polled: &mut Instant,
) -> Option<FeaError> {
    if interrupted() {
        return Some(FeaError::Interrupted {
            tool,
            dir: dir.to_path_buf(),
        });
    }
    if let Some(limit) = watch.total.filter(|&l| start.elapsed() > l) {
        return Some(FeaError::Timeout {
            tool,
            limit_s: limit.as_secs_f64(),
            dir: dir.to_path_buf(),
        });
    }
    let stall = watch.stall.as_ref()?;
    if polled.elapsed() < STALL_POLL {
        return None;
    }
    *polled = Instant::now();
    let limit = clock.observe(stall, start.elapsed(), (stall.progress)())?;
    Some(FeaError::Stalled {
        tool,
        limit_s: limit.as_secs_f64(),
        seconds: start.elapsed().as_secs_f64(),
        dir: dir.to_path_buf(),
    })
}

/// The last `n` lines of a text, for error messages.
pub(crate) fn tail(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

#[cfg(test)]
mod tests {
    use super::{Stall, StallClock};
    use std::time::Duration;

    fn s(x: f64) -> Duration {
        Duration::from_secs_f64(x)
    }

    #[test]
    fn a_fixed_stall_limit_counts_from_the_last_growth() {
        let never = || 0;
        let stall = Stall {
            limit: s(10.0),
            adaptive: None,
            progress: &never,
        };
        let mut c = StallClock::default();
        // Growing every 8 s is never a stall, however long the run.
        for k in 1..=100 {
            assert_eq!(c.observe(&stall, s(8.0 * f64::from(k)), k as usize), None);
        }
        assert_eq!(c.observe(&stall, s(809.0), 100), None);
        assert_eq!(c.observe(&stall, s(810.5), 100), Some(s(10.0)));
    }

    #[test]
    fn an_adaptive_stall_limit_grows_with_the_slowest_increment() {
        let never = || 0;
        let stall = Stall {
            limit: s(10.0),
            adaptive: Some(3),
            progress: &never,
        };
        let mut c = StallClock::default();
        // A first increment of 20 s (beyond the base limit: counted when it lands, at 20 s,
        // so the base limit had ended it at 10 s: a stall before any growth).
        assert_eq!(c.observe(&stall, s(9.0), 0), None);
        assert_eq!(c.observe(&stall, s(10.5), 0), Some(s(10.0)));
        let mut c = StallClock::default();
        assert_eq!(c.observe(&stall, s(6.0), 1), None);
        // Then an increment of 9 s: the limit is now 3 × 9 s = 27 s.
        assert_eq!(c.observe(&stall, s(15.0), 2), None);
        assert_eq!(c.observe(&stall, s(41.0), 2), None);
        assert_eq!(c.observe(&stall, s(42.5), 2), Some(s(27.0)));
    }
}
