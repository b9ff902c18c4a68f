//! Perception on the server (`grasp serve --perception MODEL`): a request that
//! carries a camera image and no frame of its own gets the frame a model sees in
//! that image, as if the robot had sent it under `grasp/frame`.
//!
//! The model is behind the [`Perception`] trait (the CLI implements it with
//! `grasp-perceive`'s ONNX Runtime models), so this crate does not depend on a
//! runtime. [`ServedPerception::complete`] finds the image, checks it (numpy
//! `uint8`, `H x W x 3` or `3 x H x W`), runs the model on a blocking thread (a model
//! takes tens of milliseconds; the server's async workers keep serving other
//! robots meanwhile) and gives back the resulting native frame as a record
//! ([`FrameRecord`], numbered after the request's predecessors): no JSON text.
//! Everything after that is the path of a robot-sent frame: [`crate::FrameParser`]
//! checks it ([`FrameParser::parse_record`](crate::FrameParser::parse_record)) as the
//! request's `grasp/frame`.

use crate::frames::{FRAMES_KEY, FRAME_KEY};
use grasp_bank::{DType, NdArray, Value};
use grasp_core::input::FrameRecord;
use std::sync::Arc;

/// The observation key of the camera image by default (openpi's LIBERO and
/// single-camera examples).
pub const DEFAULT_IMAGE_KEY: &str = "observation/image";

/// Largest image accepted, in pixels (an 8k frame); the message size bound of the
/// server comes first in practice.
pub const MAX_IMAGE_PIXELS: usize = 1 << 26;

/// One RGB image, rows top to bottom, `width * height * 3` bytes.
#[derive(Debug, Clone, Copy)]
pub struct RgbImage<'a> {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The pixels, interleaved R, G, B.
    pub rgb: &'a [u8],
}

/// A model that turns an image into one native frame (a record: names, boxes and
/// scores as the model gives them, checked by the task's reader).
///
/// Implementations are shared by every connection (several robots at once), so
/// `perceive` takes `&self` and must serialise or pool what cannot run twice at a
/// time. It is called on a blocking thread.
pub trait Perception: Send + Sync {
    /// The native frame (what one line of the native input holds: `frame`, `t`,
    /// `objects`, optional `relations`; [`FrameRecord::from_frame`] makes it from a
    /// [`grasp_core::Frame`]) the model sees in `image`, numbered `index`; an error in
    /// words when the model fails.
    ///
    /// # Errors
    ///
    /// [`ModelError`]: the model's failure, its own error inside (the server fails
    /// that request with it).
    fn perceive(&self, image: RgbImage<'_>, index: u64) -> Result<FrameRecord, ModelError>;
}

/// Why a [`Perception`] model gave no frame: the implementation's own error, kept as
/// it is (so its type and causes survive), shown as its text.
#[derive(Debug)]
pub struct ModelError(Box<dyn std::error::Error + Send + Sync + 'static>);

impl ModelError {
    /// The model's error `e`.
    pub fn new(e: impl std::error::Error + Send + Sync + 'static) -> Self {
        Self(Box::new(e))
    }

    /// A failure with no error type of its own, in words.
    pub fn msg(text: impl Into<String>) -> Self {
        Self(text.into().into())
    }

    /// The model's error.
    pub fn inner(&self) -> &(dyn std::error::Error + Send + Sync + 'static) {
        &*self.0
    }
}

impl std::fmt::Display for ModelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for ModelError {}

impl PartialEq for ModelError {
    /// Two failures are equal when they read the same.
    fn eq(&self, other: &Self) -> bool {
        self.to_string() == other.to_string()
    }
}

impl Clone for ModelError {
    /// A copy in words (the model's error type is not `Clone`).
    fn clone(&self) -> Self {
        Self::msg(self.0.to_string())
    }
}

/// Why a request's image gave no frame ([`ServedPerception::complete`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PerceptionError {
    /// No image under the key and no frame of the robot's own.
    #[error("the observation has no camera image `{key}` and no `{FRAME_KEY}`: send the image (numpy uint8, H x W x 3) under `{key}` (or start the server with --perception-image KEY); its keys are [{}]", keys.join(", "))]
    NoImage {
        /// The image key.
        key: String,
        /// The observation's keys.
        keys: Vec<String>,
    },
    /// The value under the key is not an array.
    #[error("`{key}` must be a numpy uint8 image (H x W x 3), got {kind}")]
    NotAnArray {
        /// The image key.
        key: String,
        /// What it is (msgpack's word).
        kind: &'static str,
    },
    /// The array is not `uint8`.
    #[error("`{key}` has dtype {dtype}; a camera image must be uint8 (H x W x 3, values 0-255)")]
    DType {
        /// The image key.
        key: String,
        /// numpy's name of its dtype (`<f4`).
        dtype: String,
    },
    /// The array is not `H x W x 3` or `3 x H x W`.
    #[error("`{key}` has shape {shape:?}; a camera image is H x W x 3 (or 3 x H x W), RGB")]
    Shape {
        /// The image key.
        key: String,
        /// Its shape.
        shape: Vec<usize>,
    },
    /// Empty, or more than [`MAX_IMAGE_PIXELS`].
    #[error("`{key}` is {width} x {height} pixels: out of range (1 to {MAX_IMAGE_PIXELS} pixels)")]
    Size {
        /// The image key.
        key: String,
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
    },
    /// The model failed.
    #[error("perception: {0}")]
    Model(ModelError),
    /// The blocking thread that ran the model panicked or was cancelled.
    #[error("the perception thread failed: {0}")]
    Thread(String),
}

/// A [`Perception`] and where it finds the image in an observation.
#[derive(Clone)]
pub struct ServedPerception {
    /// The model.
    pub model: Arc<dyn Perception>,
    /// The observation key of the camera image: a top-level key (`observation/image`,
    /// `image`), else a path through nested maps separated by `/` (`images/cam_high`).
    pub image_key: String,
    /// The model's predicate names: the task's vocabulary takes them in, so that the
    /// live graph keeps every relation the model outputs (frames are otherwise read
    /// against the task's names only).
    pub predicates: Vec<String>,
}

impl std::fmt::Debug for ServedPerception {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ServedPerception")
            .field("image_key", &self.image_key)
            .finish_non_exhaustive()
    }
}

impl ServedPerception {
    /// The frame of a request that sent none: `None` when the robot sent frames
    /// itself (they win: the model is not run), else what the model sees in the
    /// request's image, numbered `index`.
    ///
    /// # Errors
    ///
    /// [`PerceptionError`]: the image is missing or not an RGB `uint8` array, or the
    /// model fails.
    pub async fn complete(
        &self,
        obs: &Value,
        index: u64,
    ) -> Result<Option<FrameRecord>, PerceptionError> {
        if obs.get(FRAME_KEY).is_some() || obs.get(FRAMES_KEY).is_some() {
            return Ok(None);
        }
        let arr = self.image_of(obs)?.clone();
        let model = self.model.clone();
        let key = self.image_key.clone();
        let frame = tokio::task::spawn_blocking(move || {
            let (width, height, rgb) = rgb_of(&arr, &key)?;
            model
                .perceive(
                    RgbImage {
                        width,
                        height,
                        rgb: &rgb,
                    },
                    index,
                )
                .map_err(PerceptionError::Model)
        })
        .await
        .map_err(|e| PerceptionError::Thread(e.to_string()))??;
        Ok(Some(frame))
    }

    /// The image array of `obs` under the key (module docs).
    fn image_of<'a>(&self, obs: &'a Value) -> Result<&'a NdArray, PerceptionError> {
        let key = &self.image_key;
        let found = obs.get(key).or_else(|| {
            key.split('/')
                .try_fold(obs, |v, part| v.get(part))
                .filter(|_| key.contains('/'))
        });
        let Some(v) = found else {
            let keys = obs
                .as_map()
                .map(|m| {
                    m.iter()
                        .filter_map(|(k, _)| k.as_str().map(str::to_owned))
                        .collect()
                })
                .unwrap_or_default();
            return Err(PerceptionError::NoImage {
                key: key.clone(),
                keys,
            });
        };
        v.as_ndarray().ok_or_else(|| PerceptionError::NotAnArray {
            key: key.clone(),
            kind: v.kind(),
        })
    }
}

/// Width, height and interleaved RGB bytes of an `H x W x 3` (as is) or `3 x H x W`
/// (transposed) `uint8` array.
fn rgb_of<'a>(
    a: &'a NdArray,
    key: &str,
) -> Result<(u32, u32, std::borrow::Cow<'a, [u8]>), PerceptionError> {
    if a.dtype() != DType::U8 {
        return Err(PerceptionError::DType {
            key: key.to_owned(),
            dtype: a.dtype().numpy_str().to_string(),
        });
    }
    let shape = a.shape();
    // H x W x 3 first: a 3 x W x 3 image is read as 3 rows of W pixels.
    let (h, w, chw) = match *shape {
        [h, w, 3] => (h, w, false),
        [3, h, w] => (h, w, true),
        _ => {
            return Err(PerceptionError::Shape {
                key: key.to_owned(),
                shape: shape.to_vec(),
            })
        }
    };
    if h == 0 || w == 0 || h.saturating_mul(w) > MAX_IMAGE_PIXELS {
        return Err(PerceptionError::Size {
            key: key.to_owned(),
            width: w,
            height: h,
        });
    }
    let data = a.data();
    let rgb = if chw {
        let plane = h * w;
        let mut v = vec![0u8; plane * 3];
        for (i, px) in v.chunks_exact_mut(3).enumerate() {
            for (c, p) in px.iter_mut().enumerate() {
                *p = data[c * plane + i];
            }
        }
        std::borrow::Cow::Owned(v)
    } else {
        std::borrow::Cow::Borrowed(data)
    };
    Ok((w as u32, h as u32, rgb))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    /// Records what it was given; answers a frame with one object whose box is the
    /// image's first red pixel.
    struct Fake(Mutex<Vec<(u32, u32, u64)>>);

    impl Perception for Fake {
        fn perceive(&self, img: RgbImage<'_>, index: u64) -> Result<FrameRecord, ModelError> {
            self.0.lock().unwrap().push((img.width, img.height, index));
            let i = img
                .rgb
                .chunks_exact(3)
                .position(|p| p == [255, 0, 0])
                .ok_or_else(|| ModelError::msg("no red pixel"))?;
            let (x, y) = ((i as u32 % img.width) as f64, (i as u32 / img.width) as f64);
            let mut rec = FrameRecord::new();
            rec.fill(&serde_json::json!({"frame": index, "objects": [
                {"label": "hand", "box": [x, y, x + 1.0, y + 1.0], "score": 0.9}]}))
                .map_err(ModelError::new)?;
            Ok(rec)
        }
    }

    fn served(key: &str) -> (ServedPerception, Arc<Fake>) {
        let fake = Arc::new(Fake(Mutex::new(Vec::new())));
        (
            ServedPerception {
                model: fake.clone(),
                image_key: key.into(),
                predicates: Vec::new(),
            },
            fake,
        )
    }

    /// The first object's box of a perceived frame.
    fn corners(rec: &FrameRecord) -> [f64; 4] {
        rec.objs[0].bbox.corners.map(|c| match c {
            grasp_core::input::Raw::F64(x) => x,
            other => panic!("{other:?}"),
        })
    }

    fn image(shape: Vec<usize>, data: Vec<u8>) -> Value {
        Value::NdArray(NdArray::new(DType::U8, shape, data).unwrap())
    }

    fn rt() -> tokio::runtime::Runtime {
        tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap()
    }

    #[test]
    fn an_image_becomes_the_frame_of_the_request() {
        let (p, fake) = served("observation/image");
        // 4 wide, 2 high, the red pixel at (2, 1).
        let mut px = vec![0u8; 24];
        px[18] = 255;
        let obs = Value::map([("observation/image", image(vec![2, 4, 3], px.clone()))]);
        let rec = rt().block_on(p.complete(&obs, 7)).unwrap().unwrap();
        assert_eq!(corners(&rec), [2.0, 1.0, 3.0, 2.0]);
        assert_eq!(fake.0.lock().unwrap()[0], (4, 2, 7));
        // The same image channels first, and nested under `images/cam`.
        let mut chw = vec![0u8; 24];
        for (i, v) in px.chunks_exact(3).enumerate() {
            for c in 0..3 {
                chw[c * 8 + i] = v[c];
            }
        }
        let (p, _) = served("images/cam");
        let obs = Value::map([("images", Value::map([("cam", image(vec![3, 2, 4], chw))]))]);
        let rec = rt().block_on(p.complete(&obs, 8)).unwrap().unwrap();
        assert_eq!(corners(&rec), [2.0, 1.0, 3.0, 2.0]);
    }

    #[test]
    fn frames_sent_by_the_robot_win() {
        let (p, fake) = served("image");
        let obs = Value::map([
            ("image", image(vec![1, 1, 3], vec![255, 0, 0])),
            ("grasp/frame", Value::from("{}")),
        ]);
        assert!(rt().block_on(p.complete(&obs, 0)).unwrap().is_none());
        assert!(fake.0.lock().unwrap().is_empty());
    }

    #[test]
    fn bad_images_are_clear_errors() {
        let (p, _) = served("image");
        let run = |obs: Value| rt().block_on(p.complete(&obs, 0)).unwrap_err().to_string();
        let e = run(Value::map([("state", Value::Nil)]));
        assert!(
            e.contains("no camera image `image`") && e.contains("[state]"),
            "{e}"
        );
        let e = run(Value::map([("image", Value::from("x"))]));
        assert!(e.contains("must be a numpy uint8 image"), "{e}");
        let f = NdArray::from_slice(vec![1, 1, 3], &[0.5f32, 0.5, 0.5]).unwrap();
        let e = run(Value::map([("image", Value::NdArray(f))]));
        assert!(e.contains("dtype <f4") && e.contains("uint8"), "{e}");
        let e = run(Value::map([("image", image(vec![2, 2], vec![0; 4]))]));
        assert!(e.contains("shape [2, 2]"), "{e}");
        let e = run(Value::map([("image", image(vec![0, 4, 3], vec![]))]));
        assert!(e.contains("out of range"), "{e}");
        // The model's own error comes through.
        let e = run(Value::map([("image", image(vec![1, 1, 3], vec![0, 0, 0]))]));
        assert!(e.contains("no red pixel"), "{e}");
    }
}
