//! Dataset CSV reader and writer (one header row: x0…, u0…, N_0_0…, Phi_A_0_0…, labels by name).
