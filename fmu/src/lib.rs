//! FMI 2.0 co-simulation interface over the `controller` crate (SPEC §5).
