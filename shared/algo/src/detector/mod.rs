//! The cylinder landmark detector and tracker (paper Section 9; issue 4 §2).
