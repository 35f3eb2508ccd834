//! Controllers (paper Section 7), references and the primitive executor (issue 3 §2).
