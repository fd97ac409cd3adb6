//! Deterministic synthetic scans with known truth.
