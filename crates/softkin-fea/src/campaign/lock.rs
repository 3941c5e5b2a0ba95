//! Case locks: the `lock` file of a case folder while a runner solves it, with a heartbeat,
//! and how other runners judge it.

use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use serde::{Deserialize, Serialize};

use crate::error::FeaError;

use super::{now_unix, to_json, Campaign};

/// The lock of a case folder while a runner solves it (`lock`: pid, host and start time);
/// its holder touches it every [`LOCK_HEARTBEAT_S`] (its modification time is the holder's
/// heartbeat); removed when dropped.
pub struct CaseLock {
    path: PathBuf,
    /// Stops the heartbeat thread (dropping it ends the thread's wait).
    stop: Option<std::sync::mpsc::Sender<()>>,
    heartbeat: Option<std::thread::JoinHandle<()>>,
}

/// How often the holder of a case lock touches it `[s]`.
pub const LOCK_HEARTBEAT_S: u64 = 60;

/// A lock not touched for this long `[s]` is stale whoever holds it: its runner is gone (ten
/// heartbeats missed; a lock on a shared folder is judged by the file server's clock, which
/// may be a few minutes off this host's).
pub const LOCK_STALE_S: f64 = 600.0;

impl CaseLock {
    fn new(path: PathBuf) -> CaseLock {
        let (stop, wait) = std::sync::mpsc::channel::<()>();
        let touched = path.clone();
        let heartbeat = std::thread::Builder::new()
            .name("case-lock".into())
            .spawn(move || {
                while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) =
                    wait.recv_timeout(Duration::from_secs(LOCK_HEARTBEAT_S))
                {
                    let touch = std::fs::OpenOptions::new()
                        .append(true)
                        .open(&touched)
                        .and_then(|f| f.set_modified(SystemTime::now()));
                    // The lock gone (taken over as stale): nothing left to keep alive. Any
                    // other failure (a shared folder's hiccup) is tried again next beat.
                    if touch.is_err_and(|e| e.kind() == std::io::ErrorKind::NotFound) {
                        return;
                    }
                }
            })
            .ok();
        CaseLock {
            path,
            stop: Some(stop),
            heartbeat,
        }
    }
}

impl Drop for CaseLock {
    fn drop(&mut self) {
        drop(self.stop.take());
        if let Some(h) = self.heartbeat.take() {
            let _ = h.join();
        }
        // Only a lock that is still this process's: another runner may have taken it over.
        let ours = std::fs::read_to_string(&self.path)
            .ok()
            .and_then(|t| serde_json::from_str::<LockFile>(&t).ok())
            .is_some_and(|h| h.pid == std::process::id() && h.host == host_name());
        if ours {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

#[derive(Serialize, Deserialize)]
struct LockFile {
    pid: u32,
    host: String,
    started: f64,
}

fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_owned())
        .unwrap_or_else(|_| "unknown".into())
}

impl Campaign {
    /// Whether a lock (`h`, the file at `path`) is held: touched within [`LOCK_STALE_S`] and,
    /// on this host, by a live process. No runner's own time limits enter: a long solve on
    /// another host keeps its lock alive by its heartbeat.
    fn lock_is_live(path: &Path, h: &LockFile) -> bool {
        let fresh = std::fs::metadata(path)
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_none_or(|age| age.as_secs_f64() < LOCK_STALE_S);
        if h.host == host_name() {
            fresh && softkin::files::process_alive(h.pid)
        } else {
            fresh
        }
    }

    /// Whether a runner is solving case `id` now (its `lock` is live, see
    /// [`Campaign::lock_case`]).
    pub fn is_being_solved(&self, id: &str) -> bool {
        let path = self.case_dir(id).join("lock");
        std::fs::read_to_string(&path)
            .ok()
            .and_then(|t| serde_json::from_str::<LockFile>(&t).ok())
            .is_some_and(|h| Campaign::lock_is_live(&path, &h))
    }

    /// Lock a case folder for this process. A lock held by a live process on this host, or by
    /// another host and touched within [`LOCK_STALE_S`], refuses ([`FeaError::Locked`],
    /// naming the holder); a lock whose process is gone (same host) or whose heartbeat stopped
    /// is stale and taken over.
    pub fn lock_case(&self, id: &str) -> Result<CaseLock, FeaError> {
        let path = self.case_dir(id).join("lock");
        let me = LockFile {
            pid: std::process::id(),
            host: host_name(),
            started: now_unix(),
        };
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    use std::io::Write;
                    f.write_all(to_json(&me).as_bytes())
                        .map_err(|e| FeaError::io(&path, e))?;
                    return Ok(CaseLock::new(path));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let held: Option<LockFile> = std::fs::read_to_string(&path)
                        .ok()
                        .and_then(|t| serde_json::from_str(&t).ok());
                    let live = held
                        .as_ref()
                        .is_some_and(|h| Campaign::lock_is_live(&path, h));
                    if let (true, Some(h)) = (live, &held) {
                        return Err(FeaError::Locked {
                            message: format!(
                                "{id} is being solved by process {} on {} since {:.0} s ago \
                                 (its lock {}); leave it to that runner",
                                h.pid,
                                h.host,
                                now_unix() - h.started,
                                path.display()
                            ),
                        });
                    }
                    // Stale (its process is gone, or its heartbeat stopped): take it over.
                    let _ = std::fs::remove_file(&path);
                }
                Err(e) => return Err(FeaError::io(&path, e)),
            }
        }
        Err(FeaError::Locked {
            message: format!("{id}: cannot take over the stale lock {}", path.display()),
        })
    }
}
