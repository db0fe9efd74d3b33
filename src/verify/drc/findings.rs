//! Violations and their per-rule tallies: every violation names its rule, position (um), lattice
//! index, measured value and limit. Tallies merge across threads; examples are kept in a
//! deterministic order (by lattice index, then position) and truncated.

use serde::Serialize;
use std::collections::BTreeMap;

/// Errors fail the check (exit 3); warnings are reported only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    Error,
    Warning,
}

/// One violation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Violation {
    pub rule: &'static str,
    /// Position (um) in the file's coordinates.
    pub position_um: [f64; 2],
    /// Nearest lattice site (i, j) when the finding is about a post or site.
    pub lattice_index: Option<[i64; 2]>,
    /// Measured value (in `unit`).
    pub measured: f64,
    /// The rule's limit (in `unit`).
    pub limit: f64,
    pub unit: &'static str,
    /// Extra context (cell name, reason).
    pub note: String,
}

/// A rule's tally.
#[derive(Debug, Clone, Default)]
pub struct Tally {
    pub count: u64,
    pub examples: Vec<Violation>,
}

/// Findings of any number of rules.
#[derive(Debug, Clone, Default)]
pub struct Findings {
    pub by_rule: BTreeMap<&'static str, Tally>,
    pub max_examples: usize,
}

fn key(v: &Violation) -> (i64, i64, i64, i64) {
    let [i, j] = v.lattice_index.unwrap_or([i64::MAX, i64::MAX]);
    (
        i,
        j,
        (v.position_um[0] * 1e4) as i64,
        (v.position_um[1] * 1e4) as i64,
    )
}

impl Findings {
    pub fn new(max_examples: usize) -> Self {
        Findings {
            by_rule: BTreeMap::new(),
            max_examples,
        }
    }

    /// Record one violation.
    pub fn push(&mut self, v: Violation) {
        let max = self.max_examples;
        let t = self.by_rule.entry(v.rule).or_default();
        t.count += 1;
        if t.examples.len() < 4 * max.max(1) {
            t.examples.push(v);
        } else {
            // Keep the smallest keys only, deterministic regardless of visiting order.
            t.examples.push(v);
            t.examples.sort_by_key(key);
            t.examples.truncate(max);
        }
    }

    /// Count `n` more violations of `rule` without an example.
    pub fn add_count(&mut self, rule: &'static str, n: u64) {
        self.by_rule.entry(rule).or_default().count += n;
    }

    /// Merge another set into this one.
    pub fn merge(&mut self, other: Findings) {
        for (rule, t) in other.by_rule {
            let e = self.by_rule.entry(rule).or_default();
            e.count += t.count;
            e.examples.extend(t.examples);
            e.examples.sort_by_key(key);
            e.examples.truncate(self.max_examples.max(1) * 4);
        }
    }

    /// Final form: examples sorted and truncated.
    pub fn finish(&mut self) {
        for t in self.by_rule.values_mut() {
            t.examples.sort_by_key(key);
            t.examples.dedup();
            t.examples.truncate(self.max_examples);
        }
    }

    /// Count of a rule (0 when absent).
    pub fn count(&self, rule: &str) -> u64 {
        self.by_rule.get(rule).map_or(0, |t| t.count)
    }
}
