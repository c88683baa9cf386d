//! The library's typed errors: each names the field, value or path that went wrong.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("config {source_name}: {msg}")]
    ConfigSyntax { source_name: String, msg: String },
    #[error("config field `{field}`: {msg}")]
    ConfigField { field: String, msg: String },
    #[error("{arg}: {msg}")]
    InvalidArg { arg: String, msg: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("plot: {0}")]
    Plot(String),
    #[error("GPU: {0}")]
    Gpu(String),
    /// A run stopped (by a signal or a failure) with its completed parts kept: what happened
    /// and how to resume.
    #[error("{0}")]
    Stopped(String),
}

impl Error {
    pub fn arg(arg: impl Into<String>, msg: impl Into<String>) -> Self {
        Error::InvalidArg {
            arg: arg.into(),
            msg: msg.into(),
        }
    }
    pub fn field(field: impl Into<String>, msg: impl Into<String>) -> Self {
        Error::ConfigField {
            field: field.into(),
            msg: msg.into(),
        }
    }
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;

/// Longest word (a run without spaces: an argument, a path) a message shows whole, in
/// characters; a longer one is cut to its first `KEPT_CHARS` and its length.
const LONGEST_WORD: usize = 1024;
const KEPT_CHARS: usize = 200;

/// `text` as it may reach a terminal: control characters (an escape sequence, a carriage
/// return) written as Rust escapes, newlines too unless `lines` keeps them, and a word longer
/// than `LONGEST_WORD` characters cut (a 100 kB argument makes no 100 kB message).
pub fn printable(text: &str, lines: bool) -> String {
    let mut out = String::with_capacity(text.len().min(1 << 16));
    for (i, line) in text.split('\n').enumerate() {
        if i > 0 {
            out += if lines { "\n" } else { "\\n" };
        }
        for (j, word) in line.split(' ').enumerate() {
            if j > 0 {
                out.push(' ');
            }
            let mut shown = String::new();
            for (n, c) in word.chars().enumerate() {
                if n == KEPT_CHARS && word.chars().count() > LONGEST_WORD {
                    shown += &format!("… ({} bytes)", word.len());
                    break;
                }
                if c.is_control() && c != '\t' {
                    shown.extend(c.escape_debug());
                } else {
                    shown.push(c);
                }
            }
            out += &shown;
        }
    }
    out
}

/// Writes a line to stderr, made `printable`: what the program tells its user. A closed or
/// full stderr (`2>&1 | head -c1`) loses the line, never the run (eprintln! panics there).
/// Named `crate::error::say!` in the library; the binary calls `say_line`.
macro_rules! say {
    ($($t:tt)*) => {
        $crate::error::say_line(&format!($($t)*))
    };
}
pub(crate) use say;

/// `say!` as a function, for the binary.
pub fn say_line(text: &str) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stderr(), "{}", printable(text, false));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_show_control_characters_and_cut_long_words() {
        assert_eq!(
            printable("bad `a\u{1b}[31mred`\nnext", false),
            "bad `a\\u{1b}[31mred`\\nnext"
        );
        assert_eq!(printable("usage:\n  x", true), "usage:\n  x");
        let long = "1".repeat(100_000);
        let shown = printable(&format!("--speeds: `{long}` is bad"), false);
        assert!(shown.len() < 300, "{}", shown.len());
        assert!(shown.ends_with("… (100002 bytes) is bad"), "{shown}");
        let path = "p/".repeat(400);
        assert_eq!(printable(&path, false), path, "a long path is shown whole");
    }
}
