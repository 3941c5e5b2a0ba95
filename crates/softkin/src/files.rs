//! Writing a file so that nothing already written is lost: the one write helper of every softkin
//! tool (datasets, fits, designs, reports, figures, models, campaign records).
//!
//! The new contents go to a temporary file beside the target, `.NAME.tmpPID.EXT` (same folder,
//! so the rename is atomic; same extension, so a plotting backend picks the same format), and
//! replace the target by a rename only when complete. A failure, a panic or an early return
//! removes the temporary file and leaves the target as it was.
//!
//! **Where the data is synced to disk.** Before a rename *over an existing file*, the new file is
//! synced (`fsync`): without that, a power loss shortly after the rename may leave an empty file
//! where a good one was. A file that did not exist is renamed into place unsynced: a crash can
//! then lose only the new file (left empty or missing, which every softkin reader refuses by
//! name), never older data, and the sync would cost ~5 ms per process on ext4, more than a
//! one-case simulation. Files get the mode a plain `create` gives (0644 under the usual umask).
//!
//! Temporary files a killed process left behind are removed by the next replacement of the same
//! file (when their process is gone and they have been idle for ten minutes).

use std::io::Write;
use std::path::{Path, PathBuf};

/// A replacement of `path` in progress; dropped without [`AtomicFile::commit`], it removes its
/// temporary file.
#[derive(Debug)]
pub struct AtomicFile {
    path: PathBuf,
    tmp: PathBuf,
    committed: bool,
}

impl AtomicFile {
    /// Prepare to replace `path`. Fails, before anything is written, when its folder does not
    /// exist or it names no file.
    pub fn new(path: &Path) -> std::io::Result<AtomicFile> {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if !dir.is_dir() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("the folder {} does not exist", dir.display()),
            ));
        }
        let name = path.file_name().ok_or_else(|| {
            std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("{} is not a file path", path.display()),
            )
        })?;
        let ext = path
            .extension()
            .map_or_else(String::new, |e| format!(".{}", e.to_string_lossy()));
        let name = name.to_string_lossy();
        remove_stale(&dir, &name, &ext);
        let tmp = dir.join(format!(".{name}.tmp{}{ext}", std::process::id()));
        in_progress(|temps| {
            temps.insert(tmp.clone());
        });
        Ok(AtomicFile {
            path: path.to_path_buf(),
            tmp,
            committed: false,
        })
    }

    /// Where to write the new contents (for writers that open the file themselves).
    pub fn temp_path(&self) -> &Path {
        &self.tmp
    }

    /// The file being replaced.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Move the finished temporary file into place (synced first when it replaces a file).
    pub fn commit(mut self) -> std::io::Result<()> {
        if self.path.exists() {
            std::fs::File::open(&self.tmp)?.sync_all()?;
        }
        std::fs::rename(&self.tmp, &self.path)?;
        self.committed = true;
        in_progress(|temps| {
            temps.remove(&self.tmp);
        });
        Ok(())
    }
}

/// The temporary files of replacements in progress in this process, and its output locks
/// (removed by a stop signal when [`remove_temporary_files_on_signals`] is in force).
fn in_progress(f: impl FnOnce(&mut std::collections::HashSet<PathBuf>)) {
    static TEMPS: std::sync::Mutex<Option<std::collections::HashSet<PathBuf>>> =
        std::sync::Mutex::new(None);
    let mut guard = TEMPS.lock().unwrap_or_else(|e| e.into_inner());
    f(guard.get_or_insert_with(Default::default));
}

/// Make SIGINT, SIGTERM and SIGHUP remove the temporary files of the replacements in progress
/// before the process ends by the signal as it would have (a command line's choice: a library
/// leaves the signals to its host). The handler only writes a byte to a pipe; a thread of its
/// own removes the files and re-raises the signal with its default action. Installed once;
/// a later handler of the same signals (a campaign runner's own) takes over from it.
#[cfg(unix)]
pub fn remove_temporary_files_on_signals() {
    static INSTALLED: std::sync::Once = std::sync::Once::new();
    static PIPE_WRITE: std::sync::atomic::AtomicI32 = std::sync::atomic::AtomicI32::new(-1);
    extern "C" fn on_signal(sig: libc::c_int) {
        let fd = PIPE_WRITE.load(std::sync::atomic::Ordering::Relaxed);
        let byte = sig as u8;
        // SAFETY: write(2) is async-signal-safe; the buffer is a local byte. errno is kept for
        // the code the signal interrupted.
        unsafe {
            #[cfg(target_os = "linux")]
            let errno = *libc::__errno_location();
            libc::write(fd, std::ptr::addr_of!(byte).cast(), 1);
            #[cfg(target_os = "linux")]
            {
                *libc::__errno_location() = errno;
            }
        }
    }
    INSTALLED.call_once(|| {
        let mut fds = [0 as libc::c_int; 2];
        // SAFETY: pipe(2) fills the two descriptors of a valid array. Close-on-exec: the tools
        // a command runs (gmsh, ccx) do not inherit it.
        if unsafe { libc::pipe(fds.as_mut_ptr()) } != 0 {
            return;
        }
        for fd in fds {
            // SAFETY: fcntl on a descriptor this process just made.
            unsafe {
                libc::fcntl(fd, libc::F_SETFD, libc::FD_CLOEXEC);
            }
        }
        PIPE_WRITE.store(fds[1], std::sync::atomic::Ordering::Relaxed);
        let read = fds[0];
        let spawned = std::thread::Builder::new()
            .name("signals".into())
            .spawn(move || {
                let mut byte = 0u8;
                // SAFETY: read(2) into a local byte from the pipe this thread owns.
                let n = unsafe { libc::read(read, std::ptr::addr_of_mut!(byte).cast(), 1) };
                if n != 1 {
                    return;
                }
                in_progress(|temps| {
                    for t in temps.drain() {
                        let _ = std::fs::remove_file(t);
                    }
                });
                let sig = libc::c_int::from(byte);
                // SAFETY: restore the default action and raise the signal again, so the
                // process ends as the signal asked (status 128 + sig to a shell).
                unsafe {
                    libc::signal(sig, libc::SIG_DFL);
                    libc::raise(sig);
                }
            });
        if spawned.is_err() {
            return;
        }
        for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            // A signal the process was started with ignored (`nohup`, a background job of a
            // script) stays ignored.
            if signal_ignored(sig) {
                continue;
            }
            // SAFETY: the handler only writes to a pipe (async-signal-safe).
            unsafe {
                libc::signal(sig, on_signal as *const () as libc::sighandler_t);
            }
        }
    });
}

/// Whether signal `sig` is ignored now (`SIG_IGN`: `nohup` ignores SIGHUP, a shell ignores
/// SIGINT in the background jobs of a script); a handler installed over it would undo that.
#[cfg(unix)]
pub fn signal_ignored(sig: i32) -> bool {
    // SAFETY: sigaction with a null new action only reads the current one into `old`.
    unsafe {
        let mut old: libc::sigaction = std::mem::zeroed();
        libc::sigaction(sig, std::ptr::null(), &mut old) == 0 && old.sa_sigaction == libc::SIG_IGN
    }
}

/// No signals off Unix.
#[cfg(not(unix))]
pub fn signal_ignored(_sig: i32) -> bool {
    false
}

/// No signals to handle off Unix.
#[cfg(not(unix))]
pub fn remove_temporary_files_on_signals() {}

/// The memory this process may still take now `[bytes]`: the machine's available memory
/// (Linux `MemAvailable`), or less where an address-space limit (`ulimit -v`) leaves less
/// room; `None` where neither can be read.
pub fn memory_available() -> Option<f64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok().and_then(|m| {
        let line = m.lines().find(|l| l.starts_with("MemAvailable:"))?;
        let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kib * 1024.0)
    });
    let headroom = address_space_headroom();
    match (meminfo, headroom) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// What an address-space limit leaves of room `[bytes]`: the limit less the process's
/// virtual size now; `None` without a limit.
fn address_space_headroom() -> Option<f64> {
    #[cfg(unix)]
    {
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: getrlimit fills the struct it is given.
        if unsafe { libc::getrlimit(libc::RLIMIT_AS, &mut lim) } != 0
            || lim.rlim_cur == libc::RLIM_INFINITY
        {
            return None;
        }
        let status = std::fs::read_to_string("/proc/self/status").ok()?;
        let line = status.lines().find(|l| l.starts_with("VmSize:"))?;
        let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some((lim.rlim_cur as f64 - kib * 1024.0).max(0.0))
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// A lock on an output that one process writes at a time (a model folder, a CSV pair):
/// `.NAME.lock` beside it, holding the pid; removed when dropped. A second writer of the same
/// output is refused while the holder lives; a lock whose process is gone is taken over.
#[derive(Debug)]
pub struct OutputLock {
    path: PathBuf,
}

impl OutputLock {
    /// Take the lock of `output` (its folder must exist). Fails with
    /// [`std::io::ErrorKind::WouldBlock`] naming the holder while another live process holds it.
    ///
    /// ```
    /// let dir = std::env::temp_dir().join(format!("softkin-doc-lock-{}", std::process::id()));
    /// std::fs::create_dir_all(&dir)?;
    /// let model = dir.join("model");
    /// let held = softkin::files::OutputLock::take(&model)?;
    /// // This process holds it: a second take is refused until the first is dropped.
    /// assert!(softkin::files::OutputLock::take(&model).is_err());
    /// drop(held);
    /// assert!(softkin::files::OutputLock::take(&model).is_ok());
    /// # std::fs::remove_dir_all(&dir)?;
    /// # Ok::<(), std::io::Error>(())
    /// ```
    pub fn take(output: &Path) -> std::io::Result<OutputLock> {
        let dir = match output.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let name = output
            .file_name()
            .map_or_else(|| ".".into(), |n| n.to_string_lossy().into_owned());
        let path = dir.join(format!(".{name}.lock"));
        for _ in 0..3 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    if let Err(e) = f.write_all(format!("{}\n", std::process::id()).as_bytes()) {
                        let _ = std::fs::remove_file(&path);
                        return Err(e);
                    }
                    // A stop signal removes it with the temporary files.
                    in_progress(|temps| {
                        temps.insert(path.clone());
                    });
                    return Ok(OutputLock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let holder = std::fs::read_to_string(&path)
                        .ok()
                        .and_then(|t| t.trim().parse::<u32>().ok());
                    if let Some(pid) = holder.filter(|&p| process_alive(p)) {
                        return Err(std::io::Error::new(
                            std::io::ErrorKind::WouldBlock,
                            format!(
                                "{} is being written by process {pid} (its lock {}); wait for \
                                 it to end, or write to another place",
                                output.display(),
                                path.display()
                            ),
                        ));
                    }
                    // Empty (a holder between create and write), garbage or dead: a holder
                    // that is writing its pid gets a moment before the lock is taken over.
                    if holder.is_none() {
                        std::thread::sleep(std::time::Duration::from_millis(50));
                        let now = std::fs::read_to_string(&path).unwrap_or_default();
                        if now.trim().parse::<u32>().is_ok_and(process_alive) {
                            continue;
                        }
                    }
                    let _ = std::fs::remove_file(&path);
                }
                Err(e) => return Err(e),
            }
        }
        Err(std::io::Error::new(
            std::io::ErrorKind::WouldBlock,
            format!(
                "{}: cannot take its lock {}",
                output.display(),
                path.display()
            ),
        ))
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
        in_progress(|temps| {
            temps.remove(&self.path);
        });
    }
}

/// Whether a process of this host lives (signal 0; EPERM: it lives under another user).
pub fn process_alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        // SAFETY: kill with signal 0 sends nothing.
        let r = unsafe { libc::kill(pid as libc::pid_t, 0) };
        r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// Remove temporary files that earlier replacements of `dir/name` left behind when their process
/// was killed: `.NAME.tmpPID[EXT]` whose process no longer exists (Linux: no `/proc/PID`) and
/// that nothing has written for ten minutes (a folder shared with other machines may hold their
/// temporary files under PIDs this machine does not know; those are being written).
fn remove_stale(dir: &Path, name: &str, ext: &str) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let prefix = format!(".{name}.tmp");
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let file = entry.file_name();
        let file = file.to_string_lossy();
        let Some(rest) = file.strip_prefix(&prefix) else {
            continue;
        };
        let Ok(pid) = rest.strip_suffix(ext).unwrap_or(rest).parse::<u32>() else {
            continue;
        };
        let idle = entry
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age > std::time::Duration::from_secs(600));
        if pid != std::process::id() && idle && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
            in_progress(|temps| {
                temps.remove(&self.tmp);
            });
        }
    }
}

/// Replace `path` by `contents` atomically (see the module docs).
///
/// ```
/// let dir = std::env::temp_dir().join(format!("softkin-doc-{}", std::process::id()));
/// std::fs::create_dir_all(&dir)?;
/// let path = dir.join("fits.json");
/// softkin::files::write_atomic(&path, b"{}\n")?;
/// assert_eq!(std::fs::read(&path)?, b"{}\n");
/// // A folder that does not exist fails before anything is written.
/// assert!(softkin::files::write_atomic(&dir.join("no/such.json"), b"").is_err());
/// # std::fs::remove_dir_all(&dir)?;
/// # Ok::<(), std::io::Error>(())
/// ```
pub fn write_atomic(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let file = AtomicFile::new(path)?;
    std::fs::File::create(file.temp_path())?.write_all(contents)?;
    file.commit()
}

/// Replace `path` atomically by what `write` writes (buffered) — for contents too large to build
/// in memory first. An error from `write` leaves the old file as it was.
///
/// ```
/// use std::io::Write;
/// let dir = std::env::temp_dir().join(format!("softkin-doc-with-{}", std::process::id()));
/// std::fs::create_dir_all(&dir)?;
/// let path = dir.join("fits.json");
/// softkin::files::write_atomic_with(&path, |w| w.write_all(b"{}\n"))?;
/// assert_eq!(std::fs::read(&path)?, b"{}\n");
/// # std::fs::remove_dir_all(&dir)?;
/// # Ok::<(), std::io::Error>(())
/// ```
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let file = AtomicFile::new(path)?;
    let mut w =
        std::io::BufWriter::with_capacity(256 * 1024, std::fs::File::create(file.temp_path())?);
    write(&mut w)?;
    w.into_inner().map_err(|e| e.into_error())?;
    file.commit()
}

/// A byte of a text file that is not UTF-8: where it is (0-based offset in the file) and its
/// value. [`Utf8Reader`] returns it inside an [`std::io::Error`] of kind `InvalidData`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("byte {byte} (0x{value:02x}) is not UTF-8; softkin reads UTF-8 text (re-save the file as UTF-8)")]
pub struct NotUtf8 {
    /// 0-based offset of the first byte that is not UTF-8.
    pub byte: u64,
    /// Its value.
    pub value: u8,
}

impl NotUtf8 {
    /// The [`NotUtf8`] an I/O error carries, if it is one.
    pub fn in_io_error(e: &std::io::Error) -> Option<NotUtf8> {
        e.get_ref()
            .and_then(|inner| inner.downcast_ref::<NotUtf8>())
            .copied()
    }
}

/// A buffered reader that passes its bytes on while checking that they are UTF-8, so that a
/// text file can be parsed as it is read (never held whole) and still be refused at the exact
/// byte where it stops being UTF-8, as a whole-file check would ([`NotUtf8`] in an
/// `InvalidData` error). A sequence cut off by the end of the input is refused at its first byte.
#[derive(Debug)]
pub struct Utf8Reader<R> {
    inner: R,
    /// `buf[start..ready]` is checked and not yet passed on; `buf[ready..end]` is the start of
    /// a sequence that the last read cut off (at most 3 bytes), held back until it is complete.
    buf: Box<[u8]>,
    start: usize,
    ready: usize,
    end: usize,
    /// File offset of `buf[0]`.
    offset: u64,
}

impl<R: std::io::Read> Utf8Reader<R> {
    /// Checks `inner`'s bytes as they are read (64 KiB at a time).
    pub fn new(inner: R) -> Utf8Reader<R> {
        Utf8Reader {
            inner,
            buf: vec![0u8; 64 * 1024].into_boxed_slice(),
            start: 0,
            ready: 0,
            end: 0,
            offset: 0,
        }
    }

    /// Reads and checks more bytes; false at the end of the input.
    fn fill(&mut self) -> std::io::Result<bool> {
        // Move the held-back bytes to the front.
        let held = self.end - self.ready;
        self.buf.copy_within(self.ready..self.end, 0);
        self.offset += self.ready as u64;
        (self.start, self.ready, self.end) = (0, 0, held);
        loop {
            let n = match self.inner.read(&mut self.buf[self.end..]) {
                Ok(n) => n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            };
            if n == 0 {
                if self.end > 0 {
                    // The input ended inside a sequence.
                    return Err(self.not_utf8(0));
                }
                return Ok(false);
            }
            self.end += n;
            match std::str::from_utf8(&self.buf[..self.end]) {
                Ok(_) => self.ready = self.end,
                Err(e) if e.error_len().is_some() => return Err(self.not_utf8(e.valid_up_to())),
                // An incomplete sequence at the end: held back for the next read.
                Err(e) => self.ready = e.valid_up_to(),
            }
            if self.ready > 0 {
                return Ok(true);
            }
        }
    }

    fn not_utf8(&self, at: usize) -> std::io::Error {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            NotUtf8 {
                byte: self.offset + at as u64,
                value: self.buf[at],
            },
        )
    }
}

impl<R: std::io::Read> std::io::Read for Utf8Reader<R> {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        if out.is_empty() {
            return Ok(0);
        }
        if self.start == self.ready && !self.fill()? {
            return Ok(0);
        }
        let n = out.len().min(self.ready - self.start);
        out[..n].copy_from_slice(&self.buf[self.start..self.start + n]);
        self.start += n;
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("softkin-files-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// Reads `r` to the end in chunks of at most `chunk` bytes.
    fn read_in_chunks(r: &mut impl std::io::Read, chunk: usize) -> std::io::Result<Vec<u8>> {
        let mut out = Vec::new();
        let mut buf = vec![0u8; chunk];
        loop {
            let n = r.read(&mut buf)?;
            if n == 0 {
                return Ok(out);
            }
            out.extend_from_slice(&buf[..n]);
        }
    }

    /// A reader that hands out at most `step` bytes per read, to cut sequences anywhere.
    struct Trickle<'a> {
        bytes: &'a [u8],
        step: usize,
    }

    impl std::io::Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let n = self.step.min(buf.len()).min(self.bytes.len());
            buf[..n].copy_from_slice(&self.bytes[..n]);
            self.bytes = &self.bytes[n..];
            Ok(n)
        }
    }

    #[test]
    fn utf8_reader_passes_text_and_names_the_first_bad_byte_wherever_reads_cut_it() {
        let text = "id,x\nécart,1.5\n€uro,2\n😀,3\n".repeat(7);
        for step in 1..=9 {
            for chunk in [1, 2, 3, 4, 5, 7, 64] {
                let mut r = Utf8Reader::new(Trickle {
                    bytes: text.as_bytes(),
                    step,
                });
                assert_eq!(read_in_chunks(&mut r, chunk).unwrap(), text.as_bytes());
            }
        }
        // The byte std's whole-text check names, for a stray byte, a cut-off sequence and a
        // truncated end.
        let mut cases: Vec<Vec<u8>> = Vec::new();
        let mut stray = text.as_bytes().to_vec();
        stray.insert(40, 0xff);
        cases.push(stray);
        let mut cut = text.as_bytes().to_vec();
        let euro = text.find('€').unwrap();
        cut.remove(euro + 1);
        cases.push(cut);
        let mut end = text.as_bytes().to_vec();
        end.extend_from_slice(&"😀".as_bytes()[..2]);
        cases.push(end);
        for bytes in &cases {
            let want = std::str::from_utf8(bytes).unwrap_err().valid_up_to();
            for step in [1, 2, 3, 5, 1000] {
                let mut r = Utf8Reader::new(Trickle { bytes, step });
                let e = read_in_chunks(&mut r, 16).unwrap_err();
                let bad = NotUtf8::in_io_error(&e).expect("a NotUtf8 error");
                assert_eq!(bad.byte, want as u64, "step {step}");
                assert_eq!(bad.value, bytes[want]);
                assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
            }
        }
        assert!(NotUtf8::in_io_error(&std::io::Error::other("x")).is_none());
    }

    #[test]
    fn an_abandoned_replacement_leaves_the_old_file_and_no_temporary() {
        let dir = scratch("abandon");
        let path = dir.join("figure.svg");
        write_atomic(&path, b"old").unwrap();
        {
            let f = AtomicFile::new(&path).unwrap();
            assert_eq!(f.temp_path().extension().unwrap(), "svg");
            std::fs::write(f.temp_path(), b"half").unwrap();
            // dropped without commit
        }
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        write_atomic(&path, b"new").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn stale_temporary_files_of_dead_processes_are_removed() {
        if !Path::new("/proc/self").exists() {
            return;
        }
        let dir = scratch("stale");
        let path = dir.join("fits.json");
        // PID 4194304 exceeds Linux's largest (2^22): no such process. One file idle for an
        // hour, one just written (perhaps by another machine), one of this process.
        let dead_old = dir.join(".fits.json.tmp4194304.json");
        let dead_new = dir.join(".fits.json.tmp4194303.json");
        let other = dir.join(".other.json.tmp4194304.json");
        for f in [&dead_old, &dead_new, &other] {
            std::fs::write(f, b"half").unwrap();
        }
        let hour_ago = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
        for f in [&dead_old, &other] {
            std::fs::File::options()
                .write(true)
                .open(f)
                .unwrap()
                .set_modified(hour_ago)
                .unwrap();
        }
        write_atomic(&path, b"new").unwrap();
        assert!(!dead_old.exists(), "the idle file of a dead process stays");
        assert!(dead_new.exists(), "a file written just now was removed");
        assert!(other.exists(), "another target's file was removed");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_missing_folder_is_named() {
        let e = write_atomic(Path::new("/no/such/folder/x.json"), b"").unwrap_err();
        assert!(
            e.to_string()
                .contains("the folder /no/such/folder does not exist"),
            "{e}"
        );
    }
}
