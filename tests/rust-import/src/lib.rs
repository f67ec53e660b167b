//! Tests only: see tests/import.rs.
