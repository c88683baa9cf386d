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
