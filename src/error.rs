//! The errors the driver reports to the user, each with its exit code.

/// A failure that ends a command. The message is one line that names the
/// problem and, where there is one, the fix.
#[derive(Debug, thiserror::Error)]
pub enum DriveError {
    /// Bad input: parameters, files, a backend that cannot run. Exit code 2;
    /// nothing has been rendered or written.
    #[error("{0}")]
    Input(String),
    /// The run started but could not produce a result (every iteration
    /// failed, the disk filled up, ...). Exit code 1.
    #[error("{0}")]
    Runtime(String),
    /// Stopped by SIGINT/SIGTERM after saving what was done. Exit code 130.
    #[error("{0}")]
    Interrupted(String),
    /// The command wrote its output but could not do all it was asked
    /// (`povray-wrap` with parts of the scene left to edit). Exit code 3.
    #[error("{0}")]
    Incomplete(String),
}

impl DriveError {
    pub fn exit_code(&self) -> i32 {
        match self {
            DriveError::Input(_) => 2,
            DriveError::Runtime(_) => 1,
            DriveError::Interrupted(_) => 130,
            DriveError::Incomplete(_) => 3,
        }
    }
}

/// Shorthand for an input error.
pub fn input(msg: impl Into<String>) -> DriveError {
    DriveError::Input(msg.into())
}
