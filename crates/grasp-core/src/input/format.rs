//! The three input formats and their recognition from the first frame line.

use serde_json::{Map, Value};

/// The input formats grasp reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Format {
    /// grasp's own JSON Lines: a header line, then one frame per line.
    Native,
    /// REACT / SGG-Benchmark PyTorch post-processor output, one JSON dump per line.
    ReactTorch,
    /// REACT ONNX output, one JSON dump per line.
    ReactOnnx,
}

impl Format {
    /// The name used on the command line (`--format`) and in reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Format::Native => "native",
            Format::ReactTorch => "react-torch",
            Format::ReactOnnx => "react-onnx",
        }
    }

    /// Recognizes the format from the keys of the first frame line: `objects` is
    /// native; else the REACT keys decide (a dump may carry a `frame` number too);
    /// else `frame` alone is a native frame without objects.
    pub(super) fn detect(obj: &Map<String, Value>) -> Option<Format> {
        if obj.contains_key("objects") {
            Some(Format::Native)
        } else if obj.contains_key("pred_labels") || obj.contains_key("pred_rel_scores") {
            Some(Format::ReactTorch)
        } else if obj.contains_key("rels") || obj.contains_key("boxes") {
            Some(Format::ReactOnnx)
        } else if obj.contains_key("frame") {
            Some(Format::Native)
        } else {
            None
        }
    }

    /// The REACT keys a native frame must not carry without `objects` (it would be a
    /// dump read as empty frames).
    pub(super) const REACT_KEYS: [&'static str; 6] = [
        "boxes",
        "pred_labels",
        "pred_scores",
        "rel_pair_idxs",
        "pred_rel_scores",
        "rels",
    ];
}
