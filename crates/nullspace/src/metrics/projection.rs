//! Projection metrics NPPE and NPOE (thesis eqs. 3.24, 3.25).
