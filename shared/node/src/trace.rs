//! Logging: `tracing` to stderr, filtered by `RUST_LOG` (default `info`, iceoryx2 at `warn`).
//! The launcher prefixes every line with `[id]`; the process does not repeat it.

use tracing_subscriber::EnvFilter;

/// The filter used when `RUST_LOG` is not set.
pub const DEFAULT_FILTER: &str = "info,iceoryx2_bb_loggers=warn,iceoryx2=warn";

/// Initialises tracing for process `id` (stderr, no colours unless stderr is a terminal).
/// Safe to call twice (the second call does nothing).
pub fn init_tracing(id: &str) {
    use std::io::IsTerminal;
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(DEFAULT_FILTER));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .without_time()
        .with_target(false)
        .try_init();
    // iceoryx2's own gate: warnings and worse unless IOX2_LOG_LEVEL says otherwise.
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Warn);
    tracing::debug!(id, "tracing initialised");
}
