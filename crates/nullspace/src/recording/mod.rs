//! Recorded demonstrations: ROS-bag CSV, velocity estimation, glitch detection, model bundles.
