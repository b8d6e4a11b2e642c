//! Built-in scenarios: TOML files under `synth/scenarios/`, compiled into the binary.
//!
//! * `thesis`: thesis section 7.3 (generator-torque actuator loss, rotor-speed sensor gain, the
//!   section's disturbances).
//! * `benchmark`: the nine faults of the benchmark at their original times (DESIGN.md §3).
//! * `fault-free`: the common wind and noise without any fault.
//! * `drivetrain-stochastic`: thesis section 7.4 (Brownian drive train, torque actuator loss).

use std::path::Path;

use super::Scenario;
use super::parse::{ScenarioError, load_scenario, parse_scenario};

/// Names of the built-in scenarios.
pub const BUILTIN_NAMES: [&str; 4] = ["thesis", "benchmark", "fault-free", "drivetrain-stochastic"];

/// The TOML text of built-in scenario `name`, if there is one.
pub fn builtin_text(name: &str) -> Option<&'static str> {
    match name {
        "thesis" => Some(include_str!("../../scenarios/thesis.toml")),
        "benchmark" => Some(include_str!("../../scenarios/benchmark.toml")),
        "fault-free" => Some(include_str!("../../scenarios/fault-free.toml")),
        "drivetrain-stochastic" => Some(include_str!("../../scenarios/drivetrain-stochastic.toml")),
        _ => None,
    }
}

/// Parses built-in scenario `name`; `None` if there is no such built-in.
pub fn builtin(name: &str) -> Option<Result<Scenario, ScenarioError>> {
    let text = builtin_text(name)?;
    Some(parse_scenario(
        text,
        &format!("built-in scenario `{name}`"),
        None,
    ))
}

/// A built-in scenario by name, else the scenario file at that path. If neither exists, the
/// error lists the built-in names.
pub fn resolve(name_or_path: &str) -> Result<Scenario, ScenarioError> {
    if let Some(scenario) = builtin(name_or_path) {
        return scenario;
    }
    let path = Path::new(name_or_path);
    if path.exists() {
        load_scenario(path)
    } else {
        Err(ScenarioError::unknown_scenario(
            name_or_path,
            &BUILTIN_NAMES,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_parses_under_its_name() {
        for name in BUILTIN_NAMES {
            let scenario = builtin(name).unwrap().unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(scenario.name, name);
            assert_eq!(scenario.duration_s, 4400.0);
        }
        assert!(builtin("nope").is_none());
    }

    #[test]
    fn resolve_lists_builtins_for_unknown_names() {
        let err = resolve("thesys").unwrap_err();
        let shown = err.to_string();
        assert!(shown.contains("did you mean `thesis`?"), "{shown}");
        for name in BUILTIN_NAMES {
            assert!(shown.contains(name), "{shown}");
        }
        assert_eq!(resolve("fault-free").unwrap().name, "fault-free");
    }
}
