//! In-process mission runner: plan → references → closed loop until done (issue 3 §4).
