//! Case locks: the `lock` file of a case folder while a runner solves it, with a heartbeat,
//! and how other runners — on this host or on other nodes sharing the folder — judge it.
//!
//! The rule and what it needs of a shared file system: [`CaseLock`].

use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use serde::{Deserialize, Serialize};

use crate::error::FeaError;

use super::{now_unix, to_json, Campaign};

/// The lock of a case folder while a runner solves it ([`Campaign::lock_case`]); removed when
/// dropped.
///
/// # The rule
///
/// A lock records its holder's host, pid and start (`{"pid", "host", "started"}`, JSON); its
/// modification time is the holder's heartbeat, refreshed every [`LOCK_HEARTBEAT_S`]. A reader
/// on the holder's host judges it live when the pid lives *and* the heartbeat is younger than
/// [`LOCK_STALE_S`]; a reader on another host cannot test the pid and judges by the heartbeat's
/// age alone. A lock whose record cannot be read (being written, or its writer died writing it)
/// is judged by its age alone. A live lock is left to its holder; a stale one is taken over.
///
/// # What the file system must give
///
/// Runners on several nodes share a campaign folder on a network file system. The locks rely on
/// - **exclusive create** (`O_CREAT | O_EXCL`) being atomic: of runners creating the same lock at
///   once, one succeeds (local file systems, NFS v3 and v4, Lustre, GPFS, BeeGFS, CephFS; not
///   NFS v2);
/// - **rename** within a folder being atomic: a stale lock is moved aside before it is removed,
///   so that of runners taking it over together one moves it (every campaign record is also
///   written by rename, whole or not at all);
/// - **explicit modification times** being kept (`utimensat`, which NFS passes on as the
///   client's time): the heartbeat is the holder's clock, read against the reader's, so the
///   nodes' clocks must agree to well within [`LOCK_STALE_S`] (NTP does);
/// - a file written on one node being visible on another within seconds (NFS's close-to-open
///   consistency).
///
/// Object-store mounts without atomic rename (s3fs and the like) are not fit for a campaign
/// folder shared by several runners.
pub struct CaseLock {
    path: PathBuf,
    /// This lock's record: the heartbeat and the removal touch only a lock that still holds it.
    me: LockFile,
    /// Stops the heartbeat thread (dropping it ends the thread's wait).
    stop: Option<std::sync::mpsc::Sender<()>>,
    heartbeat: Option<std::thread::JoinHandle<()>>,
}

/// How often the holder of a case lock touches it `[s]`.
pub const LOCK_HEARTBEAT_S: u64 = 60;

/// A lock not touched for this long `[s]` is stale whoever holds it: its runner is gone (ten
/// heartbeats missed; the heartbeat is the holder's clock, which on another node may be a few
/// minutes off the reader's).
pub const LOCK_STALE_S: f64 = 600.0;

/// How often a runner waiting for the cases other runners hold looks at their locks `[s]`
/// ([`RunOptions::wait_for_locked`](super::RunOptions::wait_for_locked)).
pub const LOCK_POLL_S: f64 = 2.0;

impl CaseLock {
    fn new(path: PathBuf, me: LockFile) -> CaseLock {
        let (stop, wait) = std::sync::mpsc::channel::<()>();
        let touched = path.clone();
        let mine = me.clone();
        let heartbeat = std::thread::Builder::new()
            .name("case-lock".into())
            .spawn(move || {
                while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) =
                    wait.recv_timeout(Duration::from_secs(LOCK_HEARTBEAT_S))
                {
                    // Taken over as stale (this runner's clock or file server stalled): the
                    // lock is another runner's now, nothing left to keep alive.
                    match read_record(&touched) {
                        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return,
                        Ok(Some(r)) if r != mine => return,
                        _ => {}
                    }
                    // Any other failure (a shared folder's hiccup) is tried again next beat.
                    let _ = std::fs::OpenOptions::new()
                        .append(true)
                        .open(&touched)
                        .and_then(|f| f.set_modified(SystemTime::now()));
                }
            })
            .ok();
        CaseLock {
            path,
            me,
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
        // Only a lock that is still this one: another runner may have taken it over.
        if read_record(&self.path).is_ok_and(|r| r.as_ref() == Some(&self.me)) {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// The record of a `lock` file. Every lock softkin has written has all three keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct LockFile {
    pid: u32,
    #[serde(default)]
    host: String,
    #[serde(default)]
    started: f64,
}

fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_owned())
        .unwrap_or_else(|_| "unknown".into())
}

/// The record of the lock at `path`: `Ok(None)` when the file exists but does not parse (being
/// written, or its writer died writing it).
fn read_record(path: &Path) -> std::io::Result<Option<LockFile>> {
    let text = std::fs::read_to_string(path)?;
    Ok(serde_json::from_str(&text).ok())
}

/// The age of the heartbeat of the lock at `path` `[s]`; `None` when unknown (the file gone, or
/// touched by a clock ahead of this one's).
fn heartbeat_age(path: &Path) -> Option<f64> {
    std::fs::metadata(path)
        .and_then(|m| m.modified())
        .ok()
        .and_then(|t| t.elapsed().ok())
        .map(|age| age.as_secs_f64())
}

/// Whether a lock is held (the module's rule): `holder` its record (`None`: unreadable),
/// `heartbeat_age` `[s]` (`None`: unknown, taken as fresh), `this_host` the reader's host,
/// `alive` whether a pid of this host lives.
fn lock_held(
    holder: Option<&LockFile>,
    heartbeat_age: Option<f64>,
    this_host: &str,
    alive: impl Fn(u32) -> bool,
) -> bool {
    let fresh = heartbeat_age.is_none_or(|age| age < LOCK_STALE_S);
    match holder {
        Some(h) if h.host == this_host => fresh && alive(h.pid),
        _ => fresh,
    }
}

/// The lock at `path`: its record (`None`: unreadable) and whether it is held; `Err` when the
/// file cannot be read (gone: `NotFound`).
fn judge(path: &Path) -> std::io::Result<(Option<LockFile>, bool)> {
    let record = read_record(path)?;
    let held = lock_held(
        record.as_ref(),
        heartbeat_age(path),
        &host_name(),
        softkin::files::process_alive,
    );
    Ok((record, held))
}

/// Remove the stale lock at `path`. It is moved aside first: of runners taking it over together,
/// one moves it; then judged again, and put back when it is held after all (a fresh lock another
/// runner made between the judgement and the move).
fn take_over(path: &Path) {
    let aside = path.with_file_name(format!("lock.stale.{}.{}", host_name(), std::process::id()));
    if std::fs::rename(path, &aside).is_err() {
        // Gone: another runner took it over (or its holder finished).
        return;
    }
    if matches!(judge(&aside), Ok((_, true))) {
        // Put back without replacing a lock made since (a hard link fails on an existing
        // name); where links are not supported, by rename.
        if std::fs::hard_link(&aside, path).is_err() && !path.exists() {
            let _ = std::fs::rename(&aside, path);
        }
    }
    let _ = std::fs::remove_file(&aside);
}

impl Campaign {
    /// Whether a runner is solving case `id` now (its `lock` is held, see
    /// [`Campaign::lock_case`]).
    pub fn is_being_solved(&self, id: &str) -> bool {
        judge(&self.case_dir(id).join("lock")).is_ok_and(|(_, held)| held)
    }

    /// Lock a case folder for this process. A lock held by a live process on this host, or by
    /// another host and touched within [`LOCK_STALE_S`], refuses ([`FeaError::Locked`],
    /// naming the holder); a lock whose process is gone (same host) or whose heartbeat stopped
    /// is stale and taken over (the module docs give the rule and what it needs of a shared
    /// file system).
    pub fn lock_case(&self, id: &str) -> Result<CaseLock, FeaError> {
        let path = self.case_dir(id).join("lock");
        let me = LockFile {
            pid: std::process::id(),
            host: host_name(),
            started: now_unix(),
        };
        for _ in 0..3 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    use std::io::Write;
                    if let Err(e) = f.write_all(to_json(&me).as_bytes()) {
                        drop(f);
                        let _ = std::fs::remove_file(&path);
                        return Err(FeaError::io(&path, e));
                    }
                    return Ok(CaseLock::new(path, me));
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => match judge(&path) {
                    Ok((Some(h), true)) => {
                        return Err(FeaError::Locked {
                            message: format!(
                                "{id} is being solved by process {} on {} since {:.0} s ago \
                                 (its lock {}); leave it to that runner",
                                h.pid,
                                h.host,
                                now_unix() - h.started,
                                path.display()
                            ),
                        })
                    }
                    Ok((None, true)) => {
                        return Err(FeaError::Locked {
                            message: format!(
                                "{id} is being locked by another runner (its lock {} is being \
                                 written); leave it to that runner",
                                path.display()
                            ),
                        })
                    }
                    // Stale (its process is gone, or its heartbeat stopped): take it over.
                    Ok((_, false)) => take_over(&path),
                    // Gone meanwhile: try again.
                    Err(_) => {}
                },
                Err(e) => return Err(FeaError::io(&path, e)),
            }
        }
        Err(FeaError::Locked {
            message: format!("{id}: cannot take over the stale lock {}", path.display()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(host: &str, pid: u32) -> LockFile {
        LockFile {
            pid,
            host: host.into(),
            started: 1.0,
        }
    }

    const HERE: &str = "node-a";
    /// On `node-a`, pid 7 lives and every other pid is gone.
    fn alive(pid: u32) -> bool {
        pid == 7
    }

    #[test]
    fn another_hosts_lock_is_judged_by_its_heartbeat_alone() {
        let other = record("node-b", 12345);
        // Fresh: live, whatever its pid is here.
        assert!(lock_held(Some(&other), Some(1.0), HERE, alive));
        assert!(lock_held(
            Some(&other),
            Some(0.99 * LOCK_STALE_S),
            HERE,
            alive
        ));
        // Old: stale.
        assert!(!lock_held(Some(&other), Some(LOCK_STALE_S), HERE, alive));
        assert!(!lock_held(
            Some(&other),
            Some(10.0 * LOCK_STALE_S),
            HERE,
            alive
        ));
    }

    #[test]
    fn this_hosts_lock_needs_a_live_pid_and_a_fresh_heartbeat() {
        // A live pid with a fresh heartbeat: held.
        assert!(lock_held(Some(&record(HERE, 7)), Some(1.0), HERE, alive));
        // Its process gone (SIGKILL, a requeued task): stale at once.
        assert!(!lock_held(Some(&record(HERE, 8)), Some(1.0), HERE, alive));
        // A live pid with an old heartbeat (the pid reused by another process): stale.
        assert!(!lock_held(
            Some(&record(HERE, 7)),
            Some(2.0 * LOCK_STALE_S),
            HERE,
            alive
        ));
    }

    #[test]
    fn an_unreadable_lock_is_judged_by_its_age() {
        assert!(lock_held(None, Some(0.5), HERE, alive));
        assert!(!lock_held(None, Some(LOCK_STALE_S + 1.0), HERE, alive));
        // An unknown age (a clock behind the holder's) counts as fresh.
        assert!(lock_held(Some(&record("node-b", 1)), None, HERE, alive));
    }

    #[test]
    fn old_lock_records_read() {
        let r: LockFile =
            serde_json::from_str(r#"{"pid": 42, "host": "n1", "started": 1.5e9}"#).unwrap();
        assert_eq!((r.pid, r.host.as_str()), (42, "n1"));
        // Without a host (judged as another host's: by its heartbeat).
        let r: LockFile = serde_json::from_str(r#"{"pid": 42}"#).unwrap();
        assert!(r.host.is_empty());
    }

    #[test]
    fn an_empty_lock_being_written_is_left_alone_and_a_stolen_fresh_lock_is_put_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("lock");
        // A fresh empty lock (its writer between create and write) is held.
        std::fs::write(&path, "").unwrap();
        assert!(matches!(judge(&path), Ok((None, true))));
        // Taking over a lock that turns out fresh puts it back, same file.
        take_over(&path);
        assert!(path.exists());
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 1, "nothing left aside: {names:?}");
        // An old one is removed.
        let old = SystemTime::now() - Duration::from_secs_f64(2.0 * LOCK_STALE_S);
        std::fs::File::options()
            .append(true)
            .open(&path)
            .unwrap()
            .set_modified(old)
            .unwrap();
        take_over(&path);
        assert!(!path.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
