//! Monte Carlo ray casting form factors.
