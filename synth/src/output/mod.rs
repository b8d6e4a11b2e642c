//! Writers for runs: MCAP (JSON messages with JSON schemas) and CSV.
