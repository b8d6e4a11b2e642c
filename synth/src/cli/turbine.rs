//! `synth turbine`.

use anyhow::{Result, bail};

/// Arguments of `synth turbine`.
#[derive(Debug, clap::Args)]
pub struct TurbineArgs {}

/// Runs `synth turbine`.
pub fn run(_args: TurbineArgs) -> Result<()> {
    bail!("synth turbine: not implemented yet")
}
