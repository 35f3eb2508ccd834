//! Simulator core: exact DDR kinematics, the paper's disturbances, encoder odometry (issue 3 §3).
