//! The `main` of every service: environment, tracing, typed config, ports, loop, exit code.

use crate::config::ServiceConfig;
use crate::ctx::Ctx;
use crate::env::NodeEnv;
use crate::error::NodeError;
use crate::waitloop::{LoopExit, Shutdown};
use crate::{EXIT_CONFIG, EXIT_FAULT};
use std::process::ExitCode;

/// Runs a service: reads the launcher's environment (`default_id` when run by hand), starts
/// tracing, validates the config (exit 2 on error), creates the node and calls `run` until a
/// signal (exit 0) or a fault (exit 1).
pub fn service_main<C: ServiceConfig>(
    default_id: &str,
    run: fn(Ctx, C, Shutdown) -> Result<LoopExit, NodeError>,
) -> ExitCode {
    let env = match NodeEnv::from_env(default_id) {
        Ok(e) => e,
        Err(e) => {
            crate::init_tracing(default_id);
            tracing::error!("{e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    crate::init_tracing(&env.id);
    let cfg = match C::from_env(&env) {
        Ok(c) => c,
        Err(e) => {
            tracing::error!("invalid params: {e}");
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    let ctx = match Ctx::new(env) {
        Ok(c) => c,
        Err(e) => {
            tracing::error!("{e}");
            return ExitCode::from(EXIT_FAULT);
        }
    };
    match run(ctx, cfg, Shutdown::signals()) {
        Ok(exit) => {
            tracing::debug!(?exit, "stopped");
            ExitCode::SUCCESS
        }
        Err(e) => {
            tracing::error!("{e}");
            ExitCode::from(EXIT_FAULT)
        }
    }
}

/// The launcher's check of a service's params: parse and validate as the service would.
pub fn check_params<C: ServiceConfig>(params: &serde_json::Value) -> Result<(), String> {
    let mut env = NodeEnv::standalone("check");
    env.params = params.clone();
    C::from_env(&env).map(|_| ()).map_err(|e| e.to_string())
}
