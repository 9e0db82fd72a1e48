//! Serial-arm kinematics from a DH table: forward kinematics and Jacobians (SPEC §2.1).
