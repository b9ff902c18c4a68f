//! Loaded models shared by several callers at once (`grasp serve --perception`: every
//! robot connection).
//!
//! A model run needs its session to itself (ONNX Runtime's `run` takes it mutably, and
//! the letterbox buffer is the model's), so a caller takes a model from the pool and
//! gives it back. One model is a mutex: ONNX Runtime already spreads one run over all
//! cores (its intra-op threads), so two concurrent runs on the same cores would not
//! finish sooner, and each extra session holds another copy of the weights. Several
//! sessions with fewer threads each split the cores between callers instead (a GPU,
//! or many cores). A caller waiting for a model blocks its thread: call from a
//! blocking thread, never from an async worker.

use crate::{Model, RuntimeError};
use grasp_core::{ClassId, Frame, PredId, Vocab};
use std::sync::{Condvar, Mutex};

/// Copies of one model, lent out one caller at a time each (see the module docs).
pub struct ModelPool {
    idle: Mutex<Vec<Model>>,
    freed: Condvar,
    vocab: Vocab,
    class_ids: Vec<ClassId>,
    pred_ids: Vec<PredId>,
    fps: f64,
}

impl ModelPool {
    /// A pool of `models` (copies of one model: the names are the first's), whose
    /// frames are timed at `fps` (frame `index` at `index / fps` seconds).
    ///
    /// # Panics
    /// When `models` is empty.
    pub fn new(models: Vec<Model>, fps: f64) -> ModelPool {
        let first = models.first().expect("a pool of at least one model");
        let mut vocab = Vocab::default();
        let class_ids = first
            .class_names()
            .iter()
            .map(|n| vocab.classes.intern(n))
            .collect();
        let pred_ids = first
            .predicate_names()
            .iter()
            .map(|n| vocab.predicates.intern(n))
            .collect();
        ModelPool {
            idle: Mutex::new(models),
            freed: Condvar::new(),
            vocab,
            class_ids,
            pred_ids,
            fps,
        }
    }

    /// The names the pool's frames use.
    pub fn vocab(&self) -> &Vocab {
        &self.vocab
    }

    /// The model's class names.
    pub fn class_names(&self) -> Vec<String> {
        self.vocab.classes.names().to_vec()
    }

    /// The model's predicate names (none for a detector).
    pub fn predicate_names(&self) -> Vec<String> {
        self.vocab.predicates.names().to_vec()
    }

    /// Frame `index` as a free model sees the `width` x `height` RGB image `rgb`
    /// (waiting for a model to be free), in [`vocab`](Self::vocab)'s names.
    ///
    /// # Errors
    /// When the image's size does not match its bytes or the model fails
    /// ([`Model::infer_rgb`]).
    pub fn perceive(
        &self,
        width: u32,
        height: u32,
        rgb: &[u8],
        index: u64,
    ) -> Result<Frame, RuntimeError> {
        let mut lease = self.take();
        let m = lease.model.as_mut().expect("leased");
        let d = m.infer_rgb(width, height, rgb)?;
        Ok(d.to_frame(
            index,
            index as f64 / self.fps,
            &self.class_ids,
            &self.pred_ids,
        ))
    }

    /// A model, waiting for one to be free; it goes back when the lease drops
    /// (a panicking run too, so the pool never shrinks).
    fn take(&self) -> Lease<'_> {
        let mut idle = self.idle.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if let Some(m) = idle.pop() {
                return Lease {
                    pool: self,
                    model: Some(m),
                };
            }
            idle = self.freed.wait(idle).unwrap_or_else(|e| e.into_inner());
        }
    }
}

/// A model taken from a [`ModelPool`].
struct Lease<'a> {
    pool: &'a ModelPool,
    model: Option<Model>,
}

impl Drop for Lease<'_> {
    fn drop(&mut self) {
        if let Some(m) = self.model.take() {
            self.pool
                .idle
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push(m);
            self.pool.freed.notify_one();
        }
    }
}
