//! Scoring the engine against the truth of a recording: per fault channel, how well the
//! estimate tracks the true fault and how the alarm behaves.
//!
//! Definitions (times in seconds, `Ts` the sample time):
//! - *window*: the samples where the true fault is active;
//! - *RMS inside*: RMS of `f̂ − f` over the window, skipping the first `settling_s` after the
//!   window opens (the estimate's convergence time, stated by the caller);
//! - *RMS outside*: RMS of `f̂ − f` outside every window (there `f = 0`);
//! - *detection delay*: from the window's start to the first sample where the alarm is
//!   active (none if it never rises inside the window);
//! - *clearing delay*: from the window's end to the first sample where the alarm is no longer
//!   active (none if it stays up to the end of the run);
//! - *false alarms*: alarm raises outside every window, and the time the alarm is active
//!   outside every window, excluding the clearing after a window (until the alarm first drops
//!   after it).

/// The series of one fault channel.
#[derive(Debug, Clone, Copy)]
pub struct ChannelSeries<'a> {
    /// True fault value per sample (0 outside the window) [unit of the channel].
    pub truth: &'a [f64],
    /// Whether the true fault is active per sample.
    pub active: &'a [bool],
    /// The estimate `f̂` per sample.
    pub estimate: &'a [f64],
    /// Whether the channel's alarm is active per sample.
    pub alarm: &'a [bool],
}

/// One fault window and the alarm's response to it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowScore {
    /// Window start [s].
    pub start_s: f64,
    /// Window end [s] (first sample after it).
    pub end_s: f64,
    /// RMS of `f̂ − f` inside the window after the settling time.
    pub rms_inside: f64,
    /// RMS of the true fault inside the window after the settling time (the fault's size).
    pub rms_fault: f64,
    /// Detection delay [s], if the alarm rose inside the window.
    pub detection_delay_s: Option<f64>,
    /// Clearing delay [s], if the alarm dropped after the window.
    pub clearing_delay_s: Option<f64>,
}

/// The score of one fault channel.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelScore {
    /// Every window of the run.
    pub windows: Vec<WindowScore>,
    /// RMS of `f̂ − f` outside every window.
    pub rms_outside: f64,
    /// Alarm raises outside every window.
    pub false_alarms: usize,
    /// Time the alarm is active outside every window (clearing after a window excluded) [s].
    pub false_alarm_s: f64,
    /// When each false alarm rose [s].
    pub false_alarm_starts_s: Vec<f64>,
}

/// Contiguous runs of `true` as `[start, end)` sample indices.
fn runs(flags: &[bool]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    for (k, &f) in flags.iter().enumerate() {
        match (f, start) {
            (true, None) => start = Some(k),
            (false, Some(s)) => {
                out.push((s, k));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, flags.len()));
    }
    out
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0_usize), |(s, n), v| (s + v * v, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}

/// Scores one channel; `ts` is the sample time [s], `settling_s` the time after a window's
/// start that the RMS inside skips.
#[must_use]
pub fn score_channel(series: &ChannelSeries<'_>, ts: f64, settling_s: f64) -> ChannelScore {
    let n = series
        .truth
        .len()
        .min(series.active.len())
        .min(series.estimate.len())
        .min(series.alarm.len());
    let active = series.active.get(..n).unwrap_or_default();
    let alarm = series.alarm.get(..n).unwrap_or_default();
    let error = |k: usize| -> f64 {
        series.estimate.get(k).copied().unwrap_or(f64::NAN)
            - series.truth.get(k).copied().unwrap_or(f64::NAN)
    };
    let settle = (settling_s / ts).round() as usize;
    let windows_idx = runs(active);
    // Samples excused from the false-alarm count: every window and the clearing after it.
    let mut excused = active.to_vec();
    let mut windows = Vec::with_capacity(windows_idx.len());
    for &(start, end) in &windows_idx {
        let detection = (start..end).find(|&k| alarm.get(k) == Some(&true));
        let clearing = (end..n).find(|&k| alarm.get(k) == Some(&false));
        for slot in excused.iter_mut().take(clearing.unwrap_or(n)).skip(end) {
            *slot = true;
        }
        let from = (start + settle).min(end);
        windows.push(WindowScore {
            start_s: start as f64 * ts,
            end_s: end as f64 * ts,
            rms_inside: rms((from..end).map(error)),
            rms_fault: rms((from..end).map(|k| series.truth.get(k).copied().unwrap_or(0.0))),
            detection_delay_s: detection.map(|k| (k - start) as f64 * ts),
            clearing_delay_s: clearing.map(|k| (k - end) as f64 * ts),
        });
    }
    let outside = (0..n).filter(|&k| !active.get(k).copied().unwrap_or(false));
    let rms_outside = rms(outside.map(error));
    let mut false_alarms = 0;
    let mut false_samples = 0_usize;
    let mut false_alarm_starts_s = Vec::new();
    for k in 0..n {
        let up = alarm.get(k).copied().unwrap_or(false);
        let ok = excused.get(k).copied().unwrap_or(false);
        if up && !ok {
            false_samples += 1;
            let rose = k == 0 || !alarm.get(k - 1).copied().unwrap_or(false);
            let previous_excused = k > 0 && excused.get(k - 1).copied().unwrap_or(false);
            if rose || previous_excused {
                false_alarms += 1;
                false_alarm_starts_s.push(k as f64 * ts);
            }
        }
    }
    ChannelScore {
        windows,
        rms_outside,
        false_alarms,
        false_alarm_s: false_samples as f64 * ts,
        false_alarm_starts_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_delays_rms_and_false_alarms() {
        let ts = 0.1;
        // 100 samples; fault active 20..60 with value 2; estimate converges after 5 samples.
        let truth: Vec<f64> = (0..100)
            .map(|k| if (20..60).contains(&k) { 2.0 } else { 0.0 })
            .collect();
        let active: Vec<bool> = truth.iter().map(|&v| v != 0.0).collect();
        let estimate: Vec<f64> = (0..100)
            .map(|k| match k {
                20..=24 => 1.0,
                25..=59 => 2.1,
                _ => 0.0,
            })
            .collect();
        // Alarm from 23 to 64 (clears 5 samples after the window), and a false one at 80..83.
        let alarm: Vec<bool> = (0..100)
            .map(|k| (23..65).contains(&k) || (80..83).contains(&k))
            .collect();
        let s = score_channel(
            &ChannelSeries {
                truth: &truth,
                active: &active,
                estimate: &estimate,
                alarm: &alarm,
            },
            ts,
            0.5,
        );
        assert_eq!(s.windows.len(), 1);
        let w = s.windows[0];
        assert!((w.start_s - 2.0).abs() < 1e-12 && (w.end_s - 6.0).abs() < 1e-12);
        assert!((w.rms_inside - 0.1).abs() < 1e-12);
        assert!((w.rms_fault - 2.0).abs() < 1e-12);
        assert!((w.detection_delay_s.unwrap() - 0.3).abs() < 1e-12);
        assert!((w.clearing_delay_s.unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(s.false_alarms, 1);
        assert!((s.false_alarm_s - 0.3).abs() < 1e-12);
        assert!(s.rms_outside.abs() < 1e-12);
    }

    #[test]
    fn missed_fault_and_stuck_alarm() {
        let ts = 1.0;
        let active = [false, true, true, false, false];
        let truth = [0.0, 1.0, 1.0, 0.0, 0.0];
        let s = score_channel(
            &ChannelSeries {
                truth: &truth,
                active: &active,
                estimate: &[0.0; 5],
                alarm: &[false; 5],
            },
            ts,
            0.0,
        );
        assert_eq!(s.windows[0].detection_delay_s, None);
        assert_eq!(s.windows[0].clearing_delay_s, Some(0.0));
        let s = score_channel(
            &ChannelSeries {
                truth: &truth,
                active: &active,
                estimate: &truth,
                alarm: &[false, false, true, true, true],
            },
            ts,
            0.0,
        );
        assert_eq!(s.windows[0].detection_delay_s, Some(1.0));
        assert_eq!(s.windows[0].clearing_delay_s, None);
        assert_eq!(s.false_alarms, 0);
    }
}
