//! Neuromuscular elbow controller (SPEC §4).
