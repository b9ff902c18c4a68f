//! `grasp track`: OC-SORT on MOTChallenge detections.

use crate::BadInput;
use anyhow::{anyhow, Context, Result};
use clap::ValueEnum;
use grasp_track::mot::{self, MotLimits, MotRow};
use grasp_track::{AssoFunc, ClassAwareOcSort, MultiObjectTracker, OcSort, OcSortConfig};
use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;

#[derive(Clone, Copy, ValueEnum)]
pub enum Asso {
    Iou,
    Giou,
    Diou,
    Ciou,
    CtDist,
}

/// Track detections with OC-SORT (Cao et al., CVPR 2023), as the reference
/// implementation noahcao/OC_SORT does.
///
/// Input: MOTChallenge det.txt lines `frame,id,x,y,w,h,score[,class,...]` (1-based frames,
/// id ignored, box as top-left and size; an 8th column other than -1 is the class).
/// Every frame from 1 to the last is fed to the tracker, also frames with no detection
/// (a gap ages the tracks frame by frame until none is left, then is skipped at once).
/// Limits: 64 MiB per line, 4,096 detections per frame.
/// Output: `frame,id,x,y,w,h,score,-1,-1,-1`, ids from 1. Defaults are the reference's.
#[derive(clap::Args)]
pub struct Args {
    /// Detections (MOTChallenge det.txt), or - for standard input.
    pub det: PathBuf,

    /// Output tracks file (MOTChallenge); - for standard output.
    #[arg(long, short)]
    pub out: PathBuf,

    /// Detections scoring above this start tracks and join the first association.
    #[arg(long, default_value_t = 0.6)]
    pub det_thresh: f64,

    /// Frames a track is kept without a match before it is deleted (at most 10000).
    #[arg(long, default_value_t = 30)]
    pub max_age: u32,

    /// Consecutive matches before a track is output (all are output in the first min_hits frames; at most 10000).
    #[arg(long, default_value_t = 3)]
    pub min_hits: u32,

    /// Minimum similarity (IoU or the chosen function) for a match.
    #[arg(long, default_value_t = 0.3)]
    pub iou_threshold: f64,

    /// Frames back to the observation the velocity direction is measured from (at most 1000).
    #[arg(long, default_value_t = 3)]
    pub delta_t: usize,

    /// Similarity function for association.
    #[arg(long, value_enum, default_value = "iou")]
    pub asso_func: Asso,

    /// Weight of the observation-centric momentum (velocity direction) term.
    #[arg(long, default_value_t = 0.2)]
    pub inertia: f64,

    /// Second association (BYTE) on low-score detections (min_conf < score < det_thresh).
    #[arg(long)]
    pub use_byte: bool,

    /// Lower score bound of the low-score detections used by BYTE.
    #[arg(long, default_value_t = 0.1)]
    pub min_conf: f64,

    /// One tracker per class (the class column); ids stay unique across classes.
    #[arg(long)]
    pub class_aware: bool,

    /// Frames in the sequence, when it ends with frames that have no detection [default: the last frame with one].
    #[arg(long)]
    pub frames: Option<u32>,
}

pub fn run(a: Args) -> Result<()> {
    let cfg = OcSortConfig {
        det_thresh: a.det_thresh,
        max_age: a.max_age,
        min_hits: a.min_hits,
        iou_threshold: a.iou_threshold,
        delta_t: a.delta_t,
        asso_func: match a.asso_func {
            Asso::Iou => AssoFunc::Iou,
            Asso::Giou => AssoFunc::Giou,
            Asso::Diou => AssoFunc::Diou,
            Asso::Ciou => AssoFunc::Ciou,
            Asso::CtDist => AssoFunc::CtDist,
        },
        inertia: a.inertia,
        use_byte: a.use_byte,
        min_conf: a.min_conf,
    };
    let label = a.det.display().to_string();
    // Streamed line by line: lines and frames are capped (MotLimits), and memory follows
    // the detections, not the frame numbers.
    let input: Box<dyn BufRead> = if a.det.as_os_str() == "-" {
        Box::new(std::io::stdin().lock())
    } else {
        let f = File::open(&a.det).map_err(|e| BadInput(anyhow!("{label}: {e}")))?;
        Box::new(BufReader::with_capacity(1 << 16, f))
    };
    let mut seq = match mot::read_det(input, &MotLimits::default()) {
        Ok(s) => s,
        Err(mot::MotError::Read(e)) => return Err(e).with_context(|| format!("reading {label}")),
        Err(e) => return Err(BadInput(anyhow!("{label}: {e}")).into()),
    };
    if let Some(n) = a.frames {
        seq.extend_to(n);
    }
    let mut tracker: Box<dyn MultiObjectTracker> = if a.class_aware {
        Box::new(ClassAwareOcSort::new(cfg).map_err(|e| BadInput(anyhow!("{e}")))?)
    } else {
        Box::new(OcSort::new(cfg).map_err(|e| BadInput(anyhow!("{e}")))?)
    };
    let rows: Vec<MotRow> = mot::run_sequence(tracker.as_mut(), &seq);
    if a.out.as_os_str() == "-" {
        mot::write_rows(std::io::stdout().lock(), &rows)?;
    } else {
        let write = |w: &mut dyn std::io::Write| mot::write_rows(w, &rows);
        crate::write_file(&a.out, &write)?;
        eprintln!(
            "{} frames, {} detections, {} track rows -> {}",
            seq.num_frames(),
            seq.num_detections(),
            rows.len(),
            a.out.display()
        );
    }
    Ok(())
}
