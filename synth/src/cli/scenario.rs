//! The scenario options shared by `synth generate` and `synth turbine`: which scenario, and
//! the overrides of its seed, duration and noise.

use anyhow::{Result, bail};
use synth::scenario::{Scenario, builtin};

/// Which scenario to run, and its overrides.
#[derive(Debug, Clone, clap::Args)]
pub struct ScenarioArgs {
    /// A built-in scenario name (see `synth scenarios`) or a scenario TOML file.
    #[arg(long, default_value = "thesis", value_name = "NAME|FILE")]
    pub scenario: String,
    /// Seed of every random stream (overrides the scenario's).
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Simulated duration in seconds (overrides the scenario's; faults after it are dropped).
    #[arg(long, value_name = "SECONDS")]
    pub duration: Option<f64>,
    /// Turn sensor noise off.
    #[arg(long)]
    pub no_noise: bool,
}

impl ScenarioArgs {
    /// The scenario, with the overrides applied.
    pub fn resolve(&self) -> Result<Scenario> {
        let mut scenario = builtin::resolve(&self.scenario)?;
        self.apply_overrides(&mut scenario)?;
        Ok(scenario)
    }

    fn apply_overrides(&self, scenario: &mut Scenario) -> Result<()> {
        if let Some(seed) = self.seed {
            scenario.seed = seed;
        }
        if self.no_noise {
            scenario.noise.enabled = false;
        }
        if let Some(duration) = self.duration {
            if !(duration.is_finite() && duration > 0.0) {
                bail!("--duration must be a positive number of seconds, got {duration}");
            }
            scenario.truncate(duration);
        }
        Ok(())
    }
}
