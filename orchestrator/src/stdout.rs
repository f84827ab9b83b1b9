//! Printing to stdout that ends the program quietly when the reader goes away, as
//! `orchestrator info X.fmu | head` does, instead of panicking "failed printing to stdout: Broken
//! pipe" (Rust ignores SIGPIPE, so the write fails with EPIPE).
//!
//! [`write`] and [`outln!`](crate::outln) return [`Closed`], which `main` turns into a successful
//! exit (as ripgrep does). For a `println!` that did not go through them, [`quiet_on_closed_stdout`]
//! keeps std's panic silent, and `main` ends successfully once the unwinding has run every
//! destructor (spawned controllers are stopped that way).

use anyhow::anyhow;
use std::io::{ErrorKind, Write};

/// The reader of stdout went away.
#[derive(Debug, thiserror::Error)]
#[error("stdout was closed")]
pub struct Closed;

/// Writes `text` to stdout and flushes it; a closed stdout is [`Closed`].
pub fn write(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|_| out.flush())
        .map_err(|e| match e.kind() {
            ErrorKind::BrokenPipe => anyhow!(Closed),
            _ => anyhow!(e).context("writing to stdout"),
        })
}

/// `println!` that returns `Err(`[`Closed`]`)` instead of panicking when stdout is closed.
#[macro_export]
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::stdout::write(&format!("{}\n", format_args!($($arg)*)))
    };
}

/// Whether `error` comes from a closed stdout.
pub fn is_closed(error: &anyhow::Error) -> bool {
    error.chain().any(|cause| {
        cause.is::<Closed>()
            || cause
                .downcast_ref::<std::io::Error>()
                .is_some_and(|e| e.kind() == ErrorKind::BrokenPipe)
    })
}

/// Whether a panic is std's "failed printing to stdout" on a closed pipe.
pub fn is_closed_panic(payload: &(dyn std::any::Any + Send)) -> bool {
    let text = payload
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| payload.downcast_ref::<&str>().copied())
        .unwrap_or("");
    text.starts_with("failed printing to stdout") && text.contains("Broken pipe")
}

/// Installs a panic hook that says nothing for [`is_closed_panic`] panics and hands every other
/// panic to the previous hook.
pub fn quiet_on_closed_stdout() {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if !is_closed_panic(info.payload()) {
            previous(info);
        }
    }));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_broken_pipe_is_recognised_through_the_cause_chain() {
        let io = std::io::Error::from(ErrorKind::BrokenPipe);
        assert!(is_closed(&anyhow!(io).context("printing the summary")));
        assert!(is_closed(&anyhow!(Closed).context("info")));
        let other = std::io::Error::from(ErrorKind::PermissionDenied);
        assert!(!is_closed(&anyhow!(other)));
        let payload: Box<dyn std::any::Any + Send> =
            Box::new("failed printing to stdout: Broken pipe (os error 32)".to_string());
        assert!(is_closed_panic(&*payload));
        let payload: Box<dyn std::any::Any + Send> = Box::new("index out of bounds");
        assert!(!is_closed_panic(&*payload));
    }
}
