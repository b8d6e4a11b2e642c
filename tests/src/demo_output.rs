//! Reading `fdid demo`'s terminal output in tests.

/// `(time [s], raised, name)` of every alarm line `fdid demo` printed
/// (`  t = <time> s  RAISED |cleared  <name> (<detail>)`, `fdid::run::timeline::format_change`).
#[must_use]
pub fn alarm_lines(stdout: &str) -> Vec<(f64, bool, String)> {
    stdout
        .lines()
        .filter_map(|line| {
            let rest = line.trim_start().strip_prefix("t = ")?;
            let (time, rest) = rest.split_once(" s  ")?;
            let (raised, name) = if let Some(n) = rest.strip_prefix("RAISED ") {
                (true, n)
            } else {
                (false, rest.strip_prefix("cleared")?)
            };
            let name = name.trim().split(" (").next()?.to_owned();
            Some((time.trim().parse().ok()?, raised, name))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_lines_of_a_rise_and_a_clear_are_read() {
        let out = "fdid demo\n  t =   20.06 s  RAISED   pitch1_m1 (fixed at 5.0000)\n  \
                   … t = 3.0 s of 40 s\n  t =  112.66 s  cleared  alarm rotor speed sensor \
                   (omega_r)\n";
        assert_eq!(
            super::alarm_lines(out),
            vec![
                (20.06, true, "pitch1_m1".to_owned()),
                (112.66, false, "alarm rotor speed sensor".to_owned()),
            ]
        );
    }
}
