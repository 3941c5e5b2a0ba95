//! A stop signal during a write removes the write's temporary file: the test runs itself again
//! as a child that starts a replacement and waits, sends it SIGTERM, and looks for leftovers.

#![cfg(unix)]

use std::path::Path;

/// The child's part: a replacement of `dir/fits.json` in progress, held open until a signal
/// ends the process.
fn child(dir: &Path) -> ! {
    softkin::files::remove_temporary_files_on_signals();
    let file = softkin::files::AtomicFile::new(&dir.join("fits.json")).unwrap();
    std::fs::write(file.temp_path(), b"half written").unwrap();
    // Said in a file: the test harness may capture the child's stdout.
    std::fs::write(dir.join("ready"), file.temp_path().display().to_string()).unwrap();
    std::thread::sleep(std::time::Duration::from_secs(60));
    panic!("no signal arrived");
}

#[test]
fn a_stop_signal_removes_the_temporary_file_of_a_write_in_progress() {
    if let Some(dir) = std::env::var_os("SOFTKIN_SIGNAL_CHILD") {
        child(Path::new(&dir));
    }
    let dir = std::env::temp_dir().join(format!("softkin-signals-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("fits.json"), "old").unwrap();
    let mut c = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "a_stop_signal_removes_the_temporary_file_of_a_write_in_progress",
            "--test-threads=1",
        ])
        .env("SOFTKIN_SIGNAL_CHILD", &dir)
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    let tmp = loop {
        if let Ok(t) = std::fs::read_to_string(dir.join("ready")) {
            std::fs::remove_file(dir.join("ready")).unwrap();
            break t;
        }
        assert!(c.try_wait().unwrap().is_none(), "the child ended early");
        assert!(start.elapsed().as_secs() < 50, "the child never got ready");
        std::thread::sleep(std::time::Duration::from_millis(10));
    };
    assert!(Path::new(&tmp).exists(), "{tmp}");
    let killed = std::process::Command::new("kill")
        .args(["-TERM", &c.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = c.wait().unwrap();
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(status.signal(), Some(15), "ended by the signal: {status:?}");
    assert!(
        !Path::new(&tmp).exists(),
        "the temporary file {tmp} is left"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("fits.json")).unwrap(),
        "old"
    );
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(left, ["fits.json"], "{left:?}");
}

/// The child's part for `nohup`: SIGHUP came ignored; after the handlers are installed it must
/// still be, so the hang-up the parent sends leaves the child running to its end.
fn nohup_child(dir: &Path) {
    softkin::files::remove_temporary_files_on_signals();
    std::fs::write(dir.join("ready"), "").unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    std::fs::write(dir.join("done"), "").unwrap();
}

#[test]
fn an_ignored_hang_up_stays_ignored() {
    if let Some(dir) = std::env::var_os("SOFTKIN_NOHUP_CHILD") {
        nohup_child(Path::new(&dir));
        return;
    }
    let dir = std::env::temp_dir().join(format!("softkin-nohup-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // As `nohup` starts it: SIGHUP ignored across the exec.
    let exe = std::env::current_exe().unwrap();
    let mut c = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!(
            "trap '' HUP; exec '{}' --exact an_ignored_hang_up_stays_ignored --test-threads=1",
            exe.display()
        ))
        .env("SOFTKIN_NOHUP_CHILD", &dir)
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while !dir.join("ready").exists() {
        assert!(c.try_wait().unwrap().is_none(), "the child ended early");
        assert!(start.elapsed().as_secs() < 50, "the child never got ready");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let sent = std::process::Command::new("kill")
        .args(["-HUP", &c.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let status = c.wait().unwrap();
    let done = dir.join("done").exists();
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(status.success() && done, "the hang-up ended it: {status:?}");
}
