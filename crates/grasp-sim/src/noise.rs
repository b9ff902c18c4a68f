//! The simulated object detector: noiseless boxes in, realistic detections out.
//!
//! What a YOLO-class detector such as REACT's YOLOv8m backbone (paper IV-A) does to a
//! tabletop video, and what the tracker, the QSR source and state refinement must
//! absorb:
//!
//! * box jitter: each coordinate moves by a gaussian of `jitter_px + jitter_rel * size`;
//! * missed detections, independently per object and frame, more often for an object
//!   in the hand (partly hidden by the fingers);
//! * short occlusions: runs of consecutive misses;
//! * label confusions between look-alike classes (fork and spoon);
//! * false positives: a Poisson number per frame, of a random class, size and place,
//!   with low scores;
//! * detector scores from beta distributions, then the detection threshold alpha
//!   (paper IV-A: 0.194) applied as the real pipeline does.
//!
//! Detections come out sorted by decreasing score, as a detector's NMS output does, so
//! their order says nothing about identity.

use crate::rng::SimRng;
use crate::SimError;
use grasp_core::{BBox, ClassId, Object, Vocab};
use grasp_eval::truth::NoiseStats;
use serde::{Deserialize, Serialize};

/// A beta distribution given by its mean and concentration (`a + b`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScoreDist {
    /// The mean score.
    pub mean: f64,
    /// `a + b`: larger is narrower (the standard deviation is about
    /// `sqrt(mean (1 - mean) / concentration)`). 0: always the mean.
    pub concentration: f64,
}

impl ScoreDist {
    /// Draws one score, rounded to 1e-4.
    pub fn sample(&self, rng: &mut SimRng) -> f64 {
        if self.concentration <= 0.0 {
            return self.mean;
        }
        let a = self.mean * self.concentration;
        let b = (1.0 - self.mean) * self.concentration;
        crate::round(rng.beta(a, b), 1e4).clamp(0.0, 1.0)
    }

    pub(crate) fn validate(&self, what: &str) -> Result<(), SimError> {
        if !(self.mean > 0.0 && self.mean < 1.0) || self.concentration < 0.0 {
            return Err(SimError::Config(format!(
                "{what}: mean {} must be in (0, 1) and concentration {} >= 0",
                self.mean, self.concentration
            )));
        }
        Ok(())
    }
}

/// Two classes the detector mixes up, in both directions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Confusion {
    /// One class.
    pub a: String,
    /// The other class.
    pub b: String,
    /// Probability per detection of either class to come out as the other.
    pub prob: f64,
}

/// Perception noise of the simulated detector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseConfig {
    /// Gaussian jitter of each box coordinate, in pixels...
    pub jitter_px: f64,
    /// ...plus this fraction of the box's width (x) or height (y).
    pub jitter_rel: f64,
    /// Probability per object and frame of a missed detection.
    pub miss_prob: f64,
    /// Extra miss probability while the object is in the hand.
    pub held_miss_prob: f64,
    /// Probability per object and frame that an occlusion starts.
    pub occlusion_prob: f64,
    /// Length of an occlusion in frames, `[min, max]`, uniform.
    pub occlusion_frames: [u32; 2],
    /// Mean number of false positives per frame (before the threshold).
    pub false_positive_rate: f64,
    /// Scores of the false positives.
    pub false_positive_score: ScoreDist,
    /// Scores of true detections.
    pub true_score: ScoreDist,
    /// Look-alike classes.
    pub confusions: Vec<Confusion>,
    /// Detection threshold alpha: detections scoring below it are dropped.
    pub alpha: f64,
}

impl Default for NoiseConfig {
    /// Defaults for the dinner table at 640x480 and 30 fps. They describe a good
    /// detector on an easy scene, where the paper's pipeline reached an action accuracy
    /// of 0.9 to 1.0 (Table IV): a few pixels of jitter (YOLO on static objects),
    /// 3 % misses plus 5 % more for an object in the hand, an occlusion of 5 to 15
    /// frames (0.2 to 0.5 s) about every 10 s per object, a false positive every
    /// 20 frames of which a third falls under alpha, fork and spoon confused 2 % of the
    /// time, true scores around 0.85 (sd 0.08), false ones around 0.3 (sd 0.19).
    fn default() -> Self {
        Self {
            jitter_px: 1.5,
            jitter_rel: 0.02,
            miss_prob: 0.03,
            held_miss_prob: 0.05,
            occlusion_prob: 0.003,
            occlusion_frames: [5, 15],
            false_positive_rate: 0.05,
            false_positive_score: ScoreDist {
                mean: 0.3,
                concentration: 5.0,
            },
            true_score: ScoreDist {
                mean: 0.85,
                concentration: 20.0,
            },
            confusions: vec![Confusion {
                a: "fork".into(),
                b: "spoon".into(),
                prob: 0.02,
            }],
            alpha: 0.194,
        }
    }
}

impl NoiseConfig {
    /// A perfect detector: exact boxes, every object, no false positive, score 0.9.
    pub fn none() -> Self {
        Self {
            jitter_px: 0.0,
            jitter_rel: 0.0,
            miss_prob: 0.0,
            held_miss_prob: 0.0,
            occlusion_prob: 0.0,
            occlusion_frames: [0, 0],
            false_positive_rate: 0.0,
            false_positive_score: ScoreDist {
                mean: 0.3,
                concentration: 0.0,
            },
            true_score: ScoreDist {
                mean: 0.9,
                concentration: 0.0,
            },
            confusions: vec![],
            alpha: 0.194,
        }
    }

    /// Every probability in [0, 1], no negative rate or jitter, known classes in the
    /// confusions.
    ///
    /// # Errors
    ///
    /// [`SimError::Config`] naming the first parameter out of its range.
    pub fn validate(&self, vocab: &Vocab) -> Result<(), SimError> {
        let prob = |name: &str, p: f64| {
            if (0.0..=1.0).contains(&p) {
                Ok(())
            } else {
                Err(SimError::Config(format!(
                    "noise.{name} = {p}: a probability must be in [0, 1]"
                )))
            }
        };
        prob("miss_prob", self.miss_prob)?;
        prob("held_miss_prob", self.held_miss_prob)?;
        prob("occlusion_prob", self.occlusion_prob)?;
        prob("alpha", self.alpha)?;
        for (i, c) in self.confusions.iter().enumerate() {
            prob(&format!("confusions[{i}].prob"), c.prob)?;
            for n in [&c.a, &c.b] {
                if vocab.classes.get(n).is_none() {
                    return Err(SimError::Config(format!(
                        "noise.confusions[{i}]: class {n:?} is not in this scenario ({})",
                        vocab.classes.names().join(", ")
                    )));
                }
            }
        }
        for (name, x) in [
            ("jitter_px", self.jitter_px),
            ("jitter_rel", self.jitter_rel),
            ("false_positive_rate", self.false_positive_rate),
        ] {
            if !(x >= 0.0 && x.is_finite()) {
                return Err(SimError::Config(format!(
                    "noise.{name} = {x}: must be finite and >= 0"
                )));
            }
        }
        if self.occlusion_frames[0] > self.occlusion_frames[1] {
            return Err(SimError::Config(format!(
                "noise.occlusion_frames {:?}: min > max",
                self.occlusion_frames
            )));
        }
        self.true_score.validate("noise.true_score")?;
        self.false_positive_score
            .validate("noise.false_positive_score")?;
        Ok(())
    }
}

/// One true object in one frame, for the detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TrueBox {
    pub class: ClassId,
    pub bbox: BBox,
    /// In an agent's hand (more misses).
    pub held: bool,
}

/// A stateful simulated detector (occlusions last several frames).
#[derive(Debug, Clone)]
pub(crate) struct Detector {
    cfg: NoiseConfig,
    rng: SimRng,
    /// Remaining occluded frames per true object.
    occluded: Vec<u32>,
    confusions: Vec<(ClassId, ClassId, f64)>,
    /// Classes a false positive can take, with a typical size.
    fp_classes: Vec<(ClassId, (f64, f64))>,
    image: (f64, f64),
    pub stats: NoiseStats,
}

impl Detector {
    /// `cfg` must have been validated against `vocab`.
    pub fn new(
        cfg: &NoiseConfig,
        vocab: &Vocab,
        fp_classes: Vec<(ClassId, (f64, f64))>,
        image: (f64, f64),
        rng: SimRng,
    ) -> Self {
        let confusions = cfg
            .confusions
            .iter()
            .filter_map(|c| Some((vocab.classes.get(&c.a)?, vocab.classes.get(&c.b)?, c.prob)))
            .collect();
        Self {
            cfg: cfg.clone(),
            rng,
            occluded: Vec::new(),
            confusions,
            fp_classes,
            image,
            stats: NoiseStats::default(),
        }
    }

    fn jitter(&mut self, b: BBox) -> BBox {
        let sx = self.cfg.jitter_px + self.cfg.jitter_rel * b.width();
        let sy = self.cfg.jitter_px + self.cfg.jitter_rel * b.height();
        let mut j = BBox::new(
            b.x1 + sx * self.rng.normal(),
            b.y1 + sy * self.rng.normal(),
            b.x2 + sx * self.rng.normal(),
            b.y2 + sy * self.rng.normal(),
        );
        // Keep the box proper (at least 2 px) whatever the jitter.
        if j.x2 < j.x1 + 2.0 {
            let c = (j.x1 + j.x2) / 2.0;
            (j.x1, j.x2) = (c - 1.0, c + 1.0);
        }
        if j.y2 < j.y1 + 2.0 {
            let c = (j.y1 + j.y2) / 2.0;
            (j.y1, j.y2) = (c - 1.0, c + 1.0);
        }
        j
    }

    /// Clips to the image; `None` when less than 2 px of the box is in view.
    fn clip(&self, b: BBox) -> Option<BBox> {
        let c = crate::round_box(BBox::new(
            b.x1.max(0.0),
            b.y1.max(0.0),
            b.x2.min(self.image.0),
            b.y2.min(self.image.1),
        ));
        (c.width() >= 2.0 && c.height() >= 2.0).then_some(c)
    }

    fn confuse(&mut self, class: ClassId) -> ClassId {
        for i in 0..self.confusions.len() {
            let (a, b, p) = self.confusions[i];
            if class == a || class == b {
                if self.rng.chance(p) {
                    return if class == a { b } else { a };
                }
                return class;
            }
        }
        class
    }

    /// The detections of one frame, sorted by decreasing score, and for each true
    /// object its position among them (`None`: not detected).
    pub fn detect(&mut self, truth: &[TrueBox]) -> (Vec<Object>, Vec<Option<usize>>) {
        if self.occluded.len() < truth.len() {
            self.occluded.resize(truth.len(), 0);
        }
        self.stats.frames += 1;
        // (object, index of the true object or usize::MAX for a false positive)
        let mut dets: Vec<(Object, usize)> = Vec::with_capacity(truth.len() + 2);
        let [omin, omax] = self.cfg.occlusion_frames;
        for (i, t) in truth.iter().enumerate() {
            // Fixed order of draws per object so that a run is reproducible.
            let occl_start = self.rng.chance(self.cfg.occlusion_prob);
            let occl_len = self.rng.range_inclusive(omin as u64, omax as u64) as u32;
            let miss_p = self.cfg.miss_prob + if t.held { self.cfg.held_miss_prob } else { 0.0 };
            let miss = self.rng.chance(miss_p);
            let bbox = self.jitter(t.bbox);
            let score = self.cfg.true_score.sample(&mut self.rng);
            let class = self.confuse(t.class);

            if self.clip(t.bbox).is_none() {
                continue; // out of view: not a true instance
            }
            self.stats.true_instances += 1;
            if self.occluded[i] > 0 {
                self.occluded[i] -= 1;
                self.stats.occluded += 1;
                continue;
            }
            if occl_start && occl_len > 0 {
                self.occluded[i] = occl_len - 1;
                self.stats.occluded += 1;
                continue;
            }
            if miss {
                self.stats.missed += 1;
                continue;
            }
            if score < self.cfg.alpha {
                self.stats.below_alpha += 1;
                continue;
            }
            let Some(bbox) = self.clip(bbox) else {
                self.stats.missed += 1;
                continue;
            };
            if class != t.class {
                self.stats.confused += 1;
            }
            self.stats.detected += 1;
            dets.push((
                Object {
                    id: None,
                    class,
                    bbox,
                    score,
                },
                i,
            ));
        }
        let n_fp = self.rng.poisson(self.cfg.false_positive_rate);
        for _ in 0..n_fp {
            self.stats.false_positives_drawn += 1;
            let Some(&(class, (w, h))) = self.rng.pick(&self.fp_classes) else {
                break;
            };
            let (w, h) = (
                w * self.rng.uniform(0.7, 1.3),
                h * self.rng.uniform(0.7, 1.3),
            );
            let cx = self.rng.uniform(0.0, self.image.0);
            let cy = self.rng.uniform(0.0, self.image.1);
            let score = self.cfg.false_positive_score.sample(&mut self.rng);
            let b = BBox::new(cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0);
            let (Some(bbox), true) = (self.clip(b), score >= self.cfg.alpha) else {
                continue;
            };
            self.stats.false_positives_kept += 1;
            dets.push((
                Object {
                    id: None,
                    class,
                    bbox,
                    score,
                },
                usize::MAX,
            ));
        }
        // Decreasing score; ties keep the order (stable sort).
        dets.sort_by(|a, b| b.0.score.total_cmp(&a.0.score));
        let mut pos = vec![None; truth.len()];
        let mut objects = Vec::with_capacity(dets.len());
        for (k, (o, i)) in dets.into_iter().enumerate() {
            if i != usize::MAX {
                pos[i] = Some(k);
            }
            objects.push(o);
        }
        (objects, pos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vocab() -> (Vocab, ClassId, ClassId, ClassId) {
        let mut v = Vocab::default();
        let f = v.classes.intern("fork");
        let s = v.classes.intern("spoon");
        let k = v.classes.intern("knife");
        (v, f, s, k)
    }

    fn truth(f: ClassId, s: ClassId, k: ClassId) -> Vec<TrueBox> {
        [(f, 100.0), (s, 200.0), (k, 300.0)]
            .iter()
            .map(|&(c, x)| TrueBox {
                class: c,
                bbox: BBox::new(x, 100.0, x + 24.0, 196.0),
                held: false,
            })
            .collect()
    }

    #[test]
    fn perfect_detector_is_exact() {
        let (v, f, s, k) = vocab();
        let cfg = NoiseConfig::none();
        cfg.validate(&v).unwrap();
        let mut d = Detector::new(&cfg, &v, vec![], (640.0, 480.0), SimRng::seed_from_u64(1));
        let t = truth(f, s, k);
        let (objs, pos) = d.detect(&t);
        assert_eq!(objs.len(), 3);
        for (i, p) in pos.iter().enumerate() {
            let o = &objs[p.unwrap()];
            assert_eq!((o.class, o.bbox, o.score), (t[i].class, t[i].bbox, 0.9));
        }
    }

    #[test]
    fn rates_follow_the_config() {
        let (v, f, s, k) = vocab();
        let cfg = NoiseConfig {
            miss_prob: 0.1,
            occlusion_prob: 0.0,
            false_positive_rate: 0.5,
            confusions: vec![Confusion {
                a: "fork".into(),
                b: "spoon".into(),
                prob: 0.2,
            }],
            ..NoiseConfig::default()
        };
        cfg.validate(&v).unwrap();
        let mut d = Detector::new(
            &cfg,
            &v,
            vec![(k, (24.0, 96.0))],
            (640.0, 480.0),
            SimRng::seed_from_u64(2),
        );
        let t = truth(f, s, k);
        let n = 20_000;
        let mut knife_labels = 0;
        for _ in 0..n {
            let (objs, _) = d.detect(&t);
            knife_labels += objs.iter().filter(|o| o.class == k).count();
        }
        let st = &d.stats;
        let frac = |a: u64, b: u64| a as f64 / b as f64;
        assert_eq!(st.true_instances, 3 * n as u64);
        assert!((frac(st.missed, st.true_instances) - 0.1).abs() < 0.01);
        assert!((frac(st.false_positives_drawn, n as u64) - 0.5).abs() < 0.02);
        // Confusions only between fork and spoon: 2/3 of the objects can be confused.
        let conf = frac(st.confused, st.detected);
        assert!((conf - 0.2 * 2.0 / 3.0).abs() < 0.01, "{conf}");
        // The knife is never confused; knife labels = true knives + kept FPs.
        assert!(knife_labels as u64 >= st.false_positives_kept);
        // Below-alpha false positives are dropped.
        assert!(st.false_positives_kept < st.false_positives_drawn);
    }

    #[test]
    fn occlusions_are_runs() {
        let (v, f, s, k) = vocab();
        let cfg = NoiseConfig {
            miss_prob: 0.0,
            held_miss_prob: 0.0,
            occlusion_prob: 0.01,
            occlusion_frames: [6, 6],
            false_positive_rate: 0.0,
            confusions: vec![],
            true_score: ScoreDist {
                mean: 0.9,
                concentration: 0.0,
            },
            ..NoiseConfig::default()
        };
        let mut d = Detector::new(&cfg, &v, vec![], (640.0, 480.0), SimRng::seed_from_u64(3));
        let t = truth(f, s, k);
        let mut runs = Vec::new();
        let mut cur = 0;
        for _ in 0..20_000 {
            let (_, pos) = d.detect(&t);
            if pos[0].is_none() {
                cur += 1;
            } else if cur > 0 {
                runs.push(cur);
                cur = 0;
            }
        }
        assert!(!runs.is_empty());
        // Runs are 6 frames, or a multiple when a new one starts right after.
        assert!(runs.iter().all(|r| r % 6 == 0), "{runs:?}");
    }
}
