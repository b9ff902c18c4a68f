//! The scene graphs of GraSP-VLA.
//!
//! * [`multilayer`]: the per-frame multi-layer scene graph `G' = {V, E, L}` (paper
//!   III-A): one argmax per layer inside that layer's predicates, so up to
//!   `n (n - 1) x 4` edges.
//! * [`continuous`]: the continuous scene graph `G+` (paper III-B): persistent nodes,
//!   per pair and layer a bounded state history with state refinement (theta) and the
//!   confidence update (sigma), plus the decay and removal the paper leaves implicit.
//! * [`qsr`]: qualitative spatial relations computed from boxes (left of, right of,
//!   above, below, inside a reference; an agent holding what its box overlaps), the
//!   relation source for detector-only input such as the dinner table.

pub mod continuous;
pub mod multilayer;
pub mod qsr;

pub use continuous::{Change, ContinuousGraph, GraphConfig, NodeState};
pub use multilayer::{Edge, FrameGraph, MultiLayerBuilder, MultiLayerConfig, Node};
pub use qsr::{QsrConfig, QsrMemory, QsrRules, QsrSource};
