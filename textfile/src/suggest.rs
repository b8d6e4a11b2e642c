//! Did-you-mean suggestions for unknown names.

/// Edit distance in characters between `a` and `b`: insertions, deletions, substitutions and
/// swaps of two neighbours each count 1 (optimal string alignment).
#[must_use]
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    // Three rows of the table: two rows back (for swaps), the previous and the current.
    let mut before: Vec<usize> = vec![0; b.len() + 1];
    let mut previous: Vec<usize> = (0..=b.len()).collect();
    for (i, &ca) in a.iter().enumerate() {
        let mut current = vec![i + 1; b.len() + 1];
        for (j, &cb) in b.iter().enumerate() {
            let substitute = previous[j] + usize::from(ca != cb);
            let mut best = substitute.min(previous[j + 1] + 1).min(current[j] + 1);
            if i > 0 && j > 0 && a.get(i - 1) == Some(&cb) && b.get(j - 1) == Some(&ca) {
                best = best.min(before[j - 1] + 1);
            }
            current[j + 1] = best;
        }
        before = std::mem::replace(&mut previous, current);
    }
    previous[b.len()]
}

/// The candidate `word` was most likely meant to be: one that differs only in case, else the
/// nearest within an edit distance of a third of the word's length (at least 1), else the
/// shortest that `word` (of 3 characters or more) abbreviates. `None` when nothing is close.
///
/// ```
/// let names = ["tick_deadline_ms", "input_timeout_ms", "interface"];
/// assert_eq!(textfile::closest("interfase", names), Some("interface"));
/// assert_eq!(textfile::closest("tick_deadline", names), Some("tick_deadline_ms"));
/// assert_eq!(textfile::closest("colour", names), None);
/// ```
pub fn closest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let candidates: Vec<&str> = candidates.into_iter().filter(|c| *c != word).collect();
    if let Some(same) = candidates.iter().find(|c| c.eq_ignore_ascii_case(word)) {
        return Some(same);
    }
    let limit = (word.chars().count() / 3).max(1);
    let near = candidates
        .iter()
        .map(|c| (edit_distance(word, c), *c))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c);
    near.or_else(|| {
        candidates
            .iter()
            .filter(|c| word.chars().count() >= 3 && c.starts_with(word))
            .min_by_key(|c| c.len())
            .copied()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_counts_each_edit_once() {
        assert_eq!(edit_distance("", ""), 0);
        assert_eq!(edit_distance("abc", ""), 3);
        assert_eq!(edit_distance("", "ab"), 2);
        assert_eq!(edit_distance("duraton", "duration"), 1);
        assert_eq!(edit_distance("valeu", "value"), 1);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("çb", "bç"), 1);
    }

    #[test]
    fn closest_prefers_case_then_distance_then_abbreviation() {
        let names = ["A", "B_d1", "B_d2", "shear_exponent", "start"];
        assert_eq!(closest("a", names), Some("A"));
        assert_eq!(closest("b_d1", names), Some("B_d1"));
        assert_eq!(closest("shear_expnent", names), Some("shear_exponent"));
        assert_eq!(closest("shear", names), Some("shear_exponent"));
        assert_eq!(closest("strat", names), Some("start"));
        assert_eq!(closest("xyz", names), None);
        assert_eq!(closest("start", names), None, "an allowed name is no typo");
    }
}
