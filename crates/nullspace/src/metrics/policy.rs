//! Policy metrics NUPE, NCPE, NCCE (thesis eqs. 3.21–3.23).
