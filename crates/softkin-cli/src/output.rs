//! Printing to stdout that survives a closed pipe (`softkin fit … | head -1`): the first write
//! that fails with a broken pipe stops all further printing quietly, the command goes on (its
//! files are written as usual) and exits with its usual status. Rust's `println!` would panic
//! there instead, losing every file not written yet.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

static CLOSED: AtomicBool = AtomicBool::new(false);

/// Print one line to stdout unless stdout has been found closed.
pub fn line(args: std::fmt::Arguments<'_>) {
    if CLOSED.load(Ordering::Relaxed) {
        return;
    }
    let mut out = std::io::stdout().lock();
    if out
        .write_fmt(args)
        .and_then(|()| out.write_all(b"\n"))
        .is_err()
    {
        // A broken pipe, or stdout gone some other way: nobody reads any more.
        CLOSED.store(true, Ordering::Relaxed);
    }
}

/// `println!` for the CLI's reports: see the [module docs](self).
macro_rules! outln {
    () => {
        $crate::output::line(format_args!(""))
    };
    ($($t:tt)*) => {
        $crate::output::line(format_args!($($t)*))
    };
}
pub(crate) use outln;
