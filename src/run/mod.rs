//! The driver (to be written).
