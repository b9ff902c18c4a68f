//! Greedy non-maximum suppression, per class, for detector outputs that have none
//! (the Ultralytics export leaves it to the caller).

/// One candidate box: corners, score and class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// `[x1, y1, x2, y2]`.
    pub bbox: [f32; 4],
    /// Detection score.
    pub score: f32,
    /// Class index.
    pub class: usize,
}

/// Intersection over union of two `[x1, y1, x2, y2]` boxes (0 when both are empty).
pub fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let iw = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let ih = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = iw * ih;
    let area = |r: &[f32; 4]| (r[2] - r[0]).max(0.0) * (r[3] - r[1]).max(0.0);
    let union = area(a) + area(b) - inter;
    if union <= 0.0 {
        0.0
    } else {
        inter / union
    }
}

/// The indices of the boxes kept, best first: candidates in decreasing score order
/// (ties: the earlier first); a box is dropped when it overlaps a kept box of the same
/// class with IoU above `iou_threshold`. At most `max_keep` are kept.
pub fn nms(cands: &[Candidate], iou_threshold: f32, max_keep: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..cands.len()).collect();
    order.sort_by(|&a, &b| cands[b].score.total_cmp(&cands[a].score).then(a.cmp(&b)));
    let mut keep: Vec<usize> = Vec::new();
    for i in order {
        if keep.len() >= max_keep {
            break;
        }
        let c = &cands[i];
        if keep
            .iter()
            .all(|&k| cands[k].class != c.class || iou(&cands[k].bbox, &c.bbox) <= iou_threshold)
        {
            keep.push(i);
        }
    }
    keep
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(x: f32, score: f32, class: usize) -> Candidate {
        Candidate {
            bbox: [x, 0.0, x + 10.0, 10.0],
            score,
            class,
        }
    }

    #[test]
    fn suppresses_overlaps_of_one_class_only() {
        // Boxes 0 and 1 overlap with IoU 8/12 = 0.67; 2 overlaps 0 as much but is
        // another class; 3 is apart.
        let cands = [
            c(0.0, 0.9, 0),
            c(2.0, 0.8, 0),
            c(2.0, 0.7, 1),
            c(50.0, 0.95, 0),
        ];
        assert!((iou(&cands[0].bbox, &cands[1].bbox) - 8.0 / 12.0).abs() < 1e-6);
        assert_eq!(nms(&cands, 0.5, 100), vec![3, 0, 2]);
        // Above the overlap, both stay.
        assert_eq!(nms(&cands, 0.7, 100), vec![3, 0, 1, 2]);
        assert_eq!(nms(&cands, 0.5, 2), vec![3, 0]);
    }

    #[test]
    fn equal_scores_keep_the_earlier() {
        let cands = [c(0.0, 0.5, 0), c(1.0, 0.5, 0)];
        assert_eq!(nms(&cands, 0.5, 10), vec![0]);
        assert_eq!(iou(&[0.0, 0.0, 0.0, 0.0], &[0.0, 0.0, 0.0, 0.0]), 0.0);
    }
}
