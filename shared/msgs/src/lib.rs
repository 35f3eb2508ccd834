//! lodestar-msgs: the samples exchanged between lodestar's processes (filled in by issue 2 §2).
