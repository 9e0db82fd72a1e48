//! Learning the unconstrained policy π̃ (SPEC §4): receptive fields, LWCC, LWCP, DPL.
