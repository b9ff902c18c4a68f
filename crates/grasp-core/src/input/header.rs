//! The optional header line (`{"header": {...}}`): source, fps, class and predicate
//! names, agent classes, and for REACT dumps the label base and image size.

use super::check::{array, finite, invalid, string_list, uint, View};
use super::{FrameBuilder, InputError, Location};
use serde_json::Value;

/// The optional first line of a native stream (`{"header": {...}}`). REACT dumps may
/// carry the same header line to give class and predicate names once.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Header {
    /// Who produced the stream (a detector, the simulator), for the report.
    pub source: Option<String>,
    /// Frame rate, to time frames that carry no `t`; the caller can override it.
    pub fps: Option<f64>,
    /// Class names, so that REACT labels (integers) can be named.
    pub classes: Vec<String>,
    /// Predicate names: REACT relation labels, and distributions given as arrays.
    pub predicates: Vec<String>,
    /// Classes whose objects are agents (the subjects of functional relations such as
    /// `holding`, which trigger actions in Algorithm 1).
    pub agent_classes: Option<Vec<String>>,
    /// REACT dumps: the index of the first real class in `classes` order (1 when
    /// labels are 1-based with background at 0 omitted from `classes`). Default 1.
    pub label_base: Option<u32>,
    /// REACT ONNX dumps: the original image `[width, height]`, to undo the 640
    /// letterbox. Without it boxes stay in the letterboxed frame.
    pub image_size: Option<[f64; 2]>,
}

impl FrameBuilder {
    pub(super) fn read_header(&mut self, h: &Value, at: &Location) -> Result<(), InputError> {
        let h = h.as_object().ok_or_else(|| {
            invalid(
                at,
                "header",
                format!("expected an object, found {}", View::json(Some(h)).kind()),
            )
        })?;
        let mut header = Header::default();
        if let Some(v) = h.get("source") {
            header.source = Some(
                v.as_str()
                    .ok_or_else(|| invalid(at, "header.source", "expected a string"))?
                    .to_owned(),
            );
        }
        if let Some(v) = h.get("fps") {
            let fps = finite(View::json(Some(v)), at, "header.fps")?;
            if fps <= 0.0 {
                return Err(invalid(
                    at,
                    "header.fps",
                    format!("{fps} is not a positive rate"),
                ));
            }
            header.fps = Some(fps);
        }
        if let Some(v) = h.get("classes") {
            header.classes = string_list(v, at, "header.classes")?;
        }
        if let Some(v) = h.get("predicates") {
            header.predicates = string_list(v, at, "header.predicates")?;
        }
        if let Some(v) = h.get("agent_classes") {
            header.agent_classes = Some(string_list(v, at, "header.agent_classes")?);
        }
        if let Some(v) = h.get("label_base") {
            let b = uint(View::json(Some(v)), at, "header.label_base")?;
            if b > 1 {
                return Err(invalid(at, "header.label_base", "expected 0 or 1"));
            }
            header.label_base = Some(b as u32);
        }
        if let Some(v) = h.get("image_size") {
            let a = array(v, at, "header.image_size")?;
            if a.len() != 2 {
                return Err(invalid(at, "header.image_size", "expected [width, height]"));
            }
            let w = finite(View::json(Some(&a[0])), at, "header.image_size[0]")?;
            let hh = finite(View::json(Some(&a[1])), at, "header.image_size[1]")?;
            if w <= 0.0 || hh <= 0.0 {
                return Err(invalid(
                    at,
                    "header.image_size",
                    "width and height must be positive",
                ));
            }
            header.image_size = Some([w, hh]);
        }
        let names = std::mem::take(&mut header.predicates);
        let preds: Vec<_> = names.iter().map(|p| self.pred_id(p)).collect();
        header.predicates = names;
        self.header_preds = self.lists.share(&preds);
        self.header = header;
        Ok(())
    }
}
