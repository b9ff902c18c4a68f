//! Smooth trajectories: polylines traversed with a minimum-jerk time profile.
//!
//! A human reaching movement is well described by the minimum-jerk profile (Flash and
//! Hogan, 1985): position `s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5` of the way along the
//! path, zero velocity and acceleration at both ends. The simulated hands and people
//! follow polylines through free "lanes" of the scene (so that an empty hand never
//! brushes an object it is not about to grasp) with that profile over the whole
//! polyline: the speed is smooth, the path has corners.

/// A point in image coordinates (pixels, y down).
pub type Pt = (f64, f64);

/// The minimum-jerk profile on [0, 1].
pub fn min_jerk(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
}

/// A polyline parametrised by arc length.
#[derive(Debug, Clone)]
pub struct Path {
    pts: Vec<Pt>,
    cum: Vec<f64>,
}

impl Path {
    /// A path through `pts`; consecutive duplicates are dropped. Must not be empty.
    pub fn new(pts: &[Pt]) -> Self {
        let mut p: Vec<Pt> = Vec::with_capacity(pts.len());
        for &q in pts {
            if p.last().is_none_or(|l| dist(*l, q) > 1e-9) {
                p.push(q);
            }
        }
        assert!(!p.is_empty(), "a path needs a point");
        let mut cum = vec![0.0];
        for w in p.windows(2) {
            cum.push(cum.last().unwrap() + dist(w[0], w[1]));
        }
        Self { pts: p, cum }
    }

    /// A path through `pts` whose interior corners are replaced by quadratic Bezier
    /// arcs starting `radius` pixels before the corner (less on short segments: at
    /// most half of each adjacent segment). The curve stays inside the triangle of
    /// the corner and its two tangent points.
    pub fn rounded(pts: &[Pt], radius: f64) -> Self {
        let base = Path::new(pts);
        let p = &base.pts;
        if p.len() < 3 || radius <= 0.0 {
            return base;
        }
        const STEPS: usize = 8;
        let mut out = vec![p[0]];
        for i in 1..p.len() - 1 {
            let (a, c, b) = (p[i - 1], p[i], p[i + 1]);
            let r = radius.min(dist(a, c) / 2.0).min(dist(c, b) / 2.0);
            let toward = |from: Pt, to: Pt, d: f64| {
                let l = dist(from, to);
                (
                    from.0 + (to.0 - from.0) * d / l,
                    from.1 + (to.1 - from.1) * d / l,
                )
            };
            let s = toward(c, a, r);
            let e = toward(c, b, r);
            for k in 0..=STEPS {
                let t = k as f64 / STEPS as f64;
                let u = 1.0 - t;
                out.push((
                    u * u * s.0 + 2.0 * u * t * c.0 + t * t * e.0,
                    u * u * s.1 + 2.0 * u * t * c.1 + t * t * e.1,
                ));
            }
        }
        out.push(p[p.len() - 1]);
        Path::new(&out)
    }

    /// The arc length in pixels.
    pub fn len(&self) -> f64 {
        *self.cum.last().unwrap()
    }

    /// Whether the path has no length (a single point).
    pub fn is_empty(&self) -> bool {
        self.len() == 0.0
    }

    /// The last point.
    pub fn end(&self) -> Pt {
        *self.pts.last().unwrap()
    }

    /// The point at arc length `s` (clamped).
    pub fn at(&self, s: f64) -> Pt {
        let s = s.clamp(0.0, self.len());
        let i = match self.cum.iter().position(|&c| c >= s) {
            Some(0) | None => return if s <= 0.0 { self.pts[0] } else { self.end() },
            Some(i) => i,
        };
        let (a, b) = (self.pts[i - 1], self.pts[i]);
        let seg = self.cum[i] - self.cum[i - 1];
        let f = if seg > 0.0 {
            (s - self.cum[i - 1]) / seg
        } else {
            1.0
        };
        (a.0 + (b.0 - a.0) * f, a.1 + (b.1 - a.1) * f)
    }

    /// The point at normalised time `tau` in [0, 1] under the minimum-jerk profile.
    pub fn at_time(&self, tau: f64) -> Pt {
        self.at(self.len() * min_jerk(tau))
    }
}

fn dist(a: Pt, b: Pt) -> f64 {
    ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt()
}

/// Number of frames for a movement of `len` pixels at an average `speed` (px/s),
/// at least `min_s` seconds, at least one frame.
pub fn move_frames(len: f64, speed: f64, min_s: f64, fps: f64) -> usize {
    let s = (len / speed.max(1e-9)).max(min_s);
    ((s * fps).round() as usize).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_jerk_is_smooth_and_monotone() {
        assert_eq!(min_jerk(0.0), 0.0);
        assert_eq!(min_jerk(1.0), 1.0);
        assert!((min_jerk(0.5) - 0.5).abs() < 1e-12);
        let mut last = 0.0;
        for i in 1..=100 {
            let v = min_jerk(i as f64 / 100.0);
            assert!(v >= last);
            last = v;
        }
    }

    #[test]
    fn path_by_arc_length() {
        let p = Path::new(&[(0.0, 0.0), (0.0, 0.0), (10.0, 0.0), (10.0, 10.0)]);
        assert_eq!(p.len(), 20.0);
        assert_eq!(p.at(5.0), (5.0, 0.0));
        assert_eq!(p.at(15.0), (10.0, 5.0));
        assert_eq!(p.at(99.0), (10.0, 10.0));
        assert_eq!(p.at_time(0.0), (0.0, 0.0));
        assert_eq!(p.at_time(1.0), (10.0, 10.0));
        assert_eq!(Path::new(&[(1.0, 2.0)]).at_time(0.5), (1.0, 2.0));
    }

    #[test]
    fn rounded_corners_stay_near_the_polyline() {
        let pts = [(0.0, 0.0), (100.0, 0.0), (100.0, 100.0)];
        let p = Path::rounded(&pts, 30.0);
        assert_eq!(p.at(0.0), (0.0, 0.0));
        assert_eq!(p.end(), (100.0, 100.0));
        // Shorter than the polyline (the corner is cut), never by much.
        assert!(p.len() < 200.0 && p.len() > 180.0, "{}", p.len());
        // The turn happens inside the corner's triangle.
        for i in 0..=100 {
            let (x, y) = p.at(p.len() * i as f64 / 100.0);
            assert!((-1e-9..=100.0 + 1e-9).contains(&x) && (-1e-9..=100.0 + 1e-9).contains(&y));
            assert!(x >= 70.0 - 1e-9 || y.abs() < 1e-9, "{x} {y}");
            assert!(y <= 30.0 + 1e-9 || (x - 100.0).abs() < 1e-9, "{x} {y}");
        }
        // Short segments get a smaller radius.
        let q = Path::rounded(&[(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)], 30.0);
        assert!(q.len() > 17.0);
    }
}
