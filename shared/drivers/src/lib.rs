//! lodestar-drivers: device protocols (filled in by issue 7).
