//! `lodestar-emulators`: one process of the lodestar graph (see the library docs).
#![forbid(unsafe_code)]

fn main() -> std::process::ExitCode {
    lodestar_node::service_main("emulators", lodestar_emulators::run)
}
