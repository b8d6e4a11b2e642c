//! Built-in scenarios (being written).
