//! Parsing scenario TOML (being written).
#![allow(missing_docs)]
#[derive(Debug, thiserror::Error)]
#[error("x")]
pub struct ScenarioError;
pub fn parse_scenario() {}
