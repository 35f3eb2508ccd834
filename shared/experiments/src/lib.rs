//! lodestar-experiments: the paper's experiments (filled in by issue 3 §5).
