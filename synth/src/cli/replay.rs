//! `synth replay`.

use anyhow::{Result, bail};

/// Arguments of `synth replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {}

/// Runs `synth replay`.
pub fn run(_args: ReplayArgs) -> Result<()> {
    bail!("synth replay: not implemented yet")
}
