//! θ estimation: the paper's geometric method (Section 6.1) and odometry (filled in by issue 3 §1).
