"""A general discrete-time switched LQR (DSLQR) engine after Zhang, Hu & Abate (IEEE TAC 2009)."""
