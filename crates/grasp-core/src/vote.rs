//! Majority vote over labels.
//!
//! A detector's class label flickers from frame to frame (a cup seen as a bowl for a
//! frame or two). A node of the continuous scene graph, and a lost node waiting to be
//! re-identified, keep the label most of their detections gave, so that one bad
//! frame does not change what the node is. [`Vote`] is that count: small (a node sees
//! a handful of distinct labels), in first-seen order, ties going to the label seen
//! first so that the outcome never depends on hashing or on sort stability.

/// Counts of the labels seen for one node, in first-seen order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Vote<T> {
    counts: Vec<(T, u32)>,
}

impl<T> Default for Vote<T> {
    fn default() -> Self {
        Self { counts: Vec::new() }
    }
}

impl<T: Copy + PartialEq> Vote<T> {
    /// An empty vote.
    pub fn new() -> Self {
        Self::default()
    }

    /// Counts one observation of `label`.
    pub fn add(&mut self, label: T) {
        match self.counts.iter_mut().find(|(l, _)| *l == label) {
            Some((_, c)) => *c += 1,
            None => self.counts.push((label, 1)),
        }
    }

    /// Counts `label` and returns the majority afterwards.
    pub fn add_and_pick(&mut self, label: T) -> T {
        self.add(label);
        self.majority().unwrap_or(label)
    }

    /// The most frequent label, ties to the one seen first; `None` before any
    /// observation.
    pub fn majority(&self) -> Option<T> {
        let (first, rest) = self.counts.split_first()?;
        let mut best = *first;
        for &v in rest {
            if v.1 > best.1 {
                best = v;
            }
        }
        Some(best.0)
    }

    /// Label counts in first-seen order.
    pub fn counts(&self) -> &[(T, u32)] {
        &self.counts
    }

    /// Whether nothing was observed yet.
    pub fn is_empty(&self) -> bool {
        self.counts.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn majority_and_ties() {
        let mut v = Vote::new();
        assert_eq!(v.majority(), None);
        assert!(v.is_empty());
        v.add(5u32);
        v.add(7);
        assert_eq!(v.majority(), Some(5), "tie goes to first seen");
        v.add(7);
        assert_eq!(v.majority(), Some(7));
        assert_eq!(v.counts(), &[(5, 1), (7, 2)]);
        assert_eq!(v.add_and_pick(5), 5, "a later tie keeps the first seen");
        let mut w = Vote::new();
        assert_eq!(w.add_and_pick(3u32), 3);
    }
}
