//! Explicit FE engine for the arm (SPEC §6).
