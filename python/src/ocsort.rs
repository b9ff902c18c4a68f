//! `OCSort`: grasp-track's OC-SORT port behind boxmot's `OcSort.update` array layout, so a
//! boxmot user swaps one class for the other.

use grasp_track::mot::MAX_DETECTIONS_PER_FRAME;
use grasp_track::{AssoFunc, ClassAwareOcSort, Detection, OcSort, OcSortConfig, Track};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

enum Inner {
    Agnostic(Box<OcSort>),
    PerClass(ClassAwareOcSort),
}

/// OC-SORT (Cao et al., CVPR 2023), the port in grasp-track that reproduces the reference
/// (and boxmot 25's `OcSort`) row for row.
///
/// `update(dets)` (or boxmot's `update(dets, img)`, the image ignored) takes a float array
/// (N, 6) `[x1, y1, x2, y2, score, class]`, at most 4,096 rows, and returns an (M, 8)
/// float64 array `[x1, y1, x2, y2, id, score, class, det_index]` as boxmot's
/// `OcSort.update` does: ids from 0, `det_index` the row of `dets` the track took this
/// frame. Defaults are boxmot's (`det_thresh` 0.3, others as the reference).
#[pyclass(module = "grasp._native", name = "OCSort")]
pub struct PyOcSort {
    inner: Inner,
    dets: Vec<Detection>,
    out: Vec<Track>,
}

fn asso(name: &str) -> PyResult<AssoFunc> {
    Ok(match name {
        "iou" => AssoFunc::Iou,
        "giou" => AssoFunc::Giou,
        "diou" => AssoFunc::Diou,
        "ciou" => AssoFunc::Ciou,
        "centroid" | "ct_dist" => AssoFunc::CtDist,
        other => {
            return Err(PyValueError::new_err(format!(
                "asso_func = {other:?}: expected one of \"iou\", \"giou\", \"diou\", \"ciou\", \"ct_dist\""
            )))
        }
    })
}

#[pymethods]
impl PyOcSort {
    #[new]
    #[pyo3(signature = (det_thresh=0.3, max_age=30, min_hits=3, iou_threshold=0.3, delta_t=3, inertia=0.2, use_byte=false, per_class=false, min_conf=0.1, asso_func="iou"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        det_thresh: f64,
        max_age: u32,
        min_hits: u32,
        iou_threshold: f64,
        delta_t: usize,
        inertia: f64,
        use_byte: bool,
        per_class: bool,
        min_conf: f64,
        asso_func: &str,
    ) -> PyResult<Self> {
        let cfg = OcSortConfig {
            det_thresh,
            max_age,
            min_hits,
            iou_threshold,
            delta_t,
            asso_func: asso(asso_func)?,
            inertia,
            use_byte,
            min_conf,
        };
        let bad = |e: grasp_track::ConfigError| PyValueError::new_err(e.to_string());
        let inner = if per_class {
            Inner::PerClass(ClassAwareOcSort::new(cfg).map_err(bad)?)
        } else {
            Inner::Agnostic(Box::new(OcSort::new(cfg).map_err(bad)?))
        };
        Ok(Self {
            inner,
            dets: Vec::new(),
            out: Vec::new(),
        })
    }

    /// Frames processed so far.
    #[getter]
    fn frame_count(&self) -> u64 {
        match &self.inner {
            Inner::Agnostic(t) => t.frame_count(),
            Inner::PerClass(t) => t.frame_count(),
        }
    }

    /// Processes one frame (call it for every frame, also those without detections).
    /// `img` and `embs` are accepted for boxmot's call, `update(dets, img)`, and ignored:
    /// OC-SORT uses no appearance.
    #[pyo3(signature = (dets, img=None, embs=None))]
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        dets: &Bound<'py, PyAny>,
        img: Option<&Bound<'py, PyAny>>,
        embs: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let _ = (img, embs);
        let arr: PyReadonlyArray2<'py, f64> = match dets.extract() {
            Ok(a) => a,
            Err(_) => {
                let np = py.import("numpy")?;
                let conv = np.call_method1("asarray", (dets, np.getattr("float64")?))?;
                let ndim: usize = conv.getattr("ndim")?.extract()?;
                if ndim != 2 {
                    let shape = conv.getattr("shape")?.str()?.to_string();
                    return Err(PyValueError::new_err(format!(
                        "dets: expected an array of shape (N, 6) [x1, y1, x2, y2, score, class], got shape {shape}"
                    )));
                }
                conv.extract()?
            }
        };
        let shape = arr.shape();
        if shape[1] != 6 {
            return Err(PyValueError::new_err(format!(
                "dets: expected an array of shape (N, 6) [x1, y1, x2, y2, score, class], got shape ({}, {})",
                shape[0], shape[1]
            )));
        }
        // Association costs grow with the square of the detections: 60,000 would ask for
        // tens of gigabytes. The cap of `grasp learn` and `grasp track`.
        if shape[0] > MAX_DETECTIONS_PER_FRAME {
            return Err(PyValueError::new_err(format!(
                "dets: {} detections in one frame, more than the cap of {MAX_DETECTIONS_PER_FRAME} per frame",
                shape[0]
            )));
        }
        self.dets.clear();
        let view = arr.as_array();
        for (i, row) in view.rows().into_iter().enumerate() {
            let v = [row[0], row[1], row[2], row[3], row[4], row[5]];
            if let Some(j) = v.iter().position(|x| !x.is_finite()) {
                return Err(PyValueError::new_err(format!(
                    "dets[{i}, {j}] = {}: expected a finite number",
                    v[j]
                )));
            }
            let c = v[5];
            if c < 0.0 || c.fract() != 0.0 || c > f64::from(u32::MAX) {
                return Err(PyValueError::new_err(format!(
                    "dets[{i}, 5] = {c}: expected a class id (a non-negative integer)"
                )));
            }
            self.dets.push(Detection {
                bbox: [v[0], v[1], v[2], v[3]],
                score: v[4],
                class: Some(c as u32),
            });
        }
        let (inner, dets, out) = (&mut self.inner, &self.dets, &mut self.out);
        py.detach(|| match inner {
            Inner::Agnostic(t) => t.update_into(dets, out),
            Inner::PerClass(t) => t.update_into(dets, out),
        });
        let mut flat = Vec::with_capacity(self.out.len() * 8);
        for t in &self.out {
            flat.extend_from_slice(&t.bbox);
            flat.push((t.id - 1) as f64);
            flat.push(t.score);
            flat.push(t.class.map_or(-1.0, f64::from));
            flat.push(t.det_index.map_or(-1.0, |i| i as f64));
        }
        let m = self.out.len();
        // The Vec becomes the array's buffer (no copy); reshape is a view of it.
        PyArray1::from_vec(py, flat).reshape([m, 8])
    }
}
