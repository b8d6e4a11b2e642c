//! The rises and clears of the daemon's verdicts, step by step: each component the diagnosis
//! bank isolates (with the class and size it gives) and each fault channel's alarm (with the
//! estimate's magnitude). `fdid demo` prints them as they happen; `fdid analyze` on a daemon
//! log prints those of the re-run.

use estimation::diagnosis::{COMPONENT_NAMES, Components, FaultClass, FaultEstimate};

use super::core::Core;

/// A diagnosis or alarm that rose or cleared.
#[derive(Debug, Clone, PartialEq)]
pub struct AlarmChange {
    /// Turbine time: the sample number times the sample time [s].
    pub time_s: f64,
    /// What: a component of the diagnosis bank (`pitch1_m1`, `converter`, …) or a fault channel
    /// of the observer (`alarm <channel>`).
    pub name: String,
    /// Raised (`true`) or cleared.
    pub raised: bool,
    /// The fault class and size the bank gives, or the estimate's magnitude; may be empty.
    pub detail: String,
}

/// Follows a core's steps and collects every [`AlarmChange`].
#[derive(Debug, Clone)]
pub struct AlarmTimeline {
    fault_names: Vec<String>,
    sample_time_s: f64,
    last_faulty: Components,
    last_alarms: Vec<bool>,
    changes: Vec<AlarmChange>,
}

impl AlarmTimeline {
    /// A timeline of `core`'s fault channels, at `sample_time_s` per sample [s].
    #[must_use]
    pub fn new(core: &Core, sample_time_s: f64) -> Self {
        Self {
            fault_names: core.fault_names(),
            sample_time_s,
            last_faulty: 0,
            last_alarms: Vec::new(),
            changes: Vec::new(),
        }
    }

    /// Every change so far, in time order.
    #[must_use]
    pub fn changes(&self) -> &[AlarmChange] {
        &self.changes
    }

    /// Takes the changes out.
    #[must_use]
    pub fn into_changes(self) -> Vec<AlarmChange> {
        self.changes
    }

    /// The changes of `core`'s last step.
    pub fn step(&mut self, core: &Core) {
        let Some(report) = core.last_report() else {
            return;
        };
        let time_s = report.sample as f64 * self.sample_time_s;
        if let Some(d) = &report.diagnosis {
            let faulty = d.step.faulty;
            for (c, name) in COMPONENT_NAMES.iter().enumerate() {
                let bit = 1 << c;
                if (faulty ^ self.last_faulty) & bit == 0 {
                    continue;
                }
                let raised = faulty & bit != 0;
                let detail = d
                    .step
                    .estimates
                    .get(c)
                    .filter(|_| raised)
                    .map(describe)
                    .unwrap_or_default();
                self.changes.push(AlarmChange {
                    time_s,
                    name: (*name).to_owned(),
                    raised,
                    detail,
                });
            }
            self.last_faulty = faulty;
        }
        let alarms = &report.step.alarms;
        self.last_alarms.resize(alarms.len(), false);
        for (i, (a, last)) in alarms.iter().zip(self.last_alarms.iter_mut()).enumerate() {
            if a.active == *last {
                continue;
            }
            let channel = self.fault_names.get(i).map_or("?", String::as_str);
            self.changes.push(AlarmChange {
                time_s,
                name: format!("alarm {channel}"),
                raised: a.active,
                detail: if a.active {
                    format!("|f̂| {:.4}", a.magnitude)
                } else {
                    String::new()
                },
            });
            *last = a.active;
        }
    }
}

/// The class and size of an isolated fault as far as the bank knows them at its raise.
#[must_use]
pub fn describe(e: &FaultEstimate) -> String {
    let v = e.value;
    match e.class {
        FaultClass::Unknown => String::new(),
        _ if !v.is_finite() => e.class.name().to_owned(),
        FaultClass::FixedValue => format!("fixed at {v:.4}"),
        FaultClass::Dynamics => format!("dynamics: ω_n {v:.2} rad/s, ζ {:.2}", e.damping_ratio),
        FaultClass::Efficiency => format!("efficiency {v:.3}"),
        class => format!("{} {v:.4}", class.name()),
    }
}

/// One change as the terminal shows it: `t = <time> s  RAISED |cleared  <name> (<detail>)`.
#[must_use]
pub fn format_change(change: &AlarmChange) -> String {
    format!(
        "  t = {:7.2} s  {}  {}{}",
        change.time_s,
        if change.raised { "RAISED " } else { "cleared" },
        change.name,
        if change.detail.is_empty() {
            String::new()
        } else {
            format!(" ({})", change.detail)
        }
    )
}
