//! Frames in: a video file (decoded by an `ffmpeg` subprocess writing raw RGB, with the
//! frame times from the video's own timestamps), image files (a directory, a glob or
//! one file, decoded with the `image` crate, timed by a frame rate), or a stream of
//! images on standard input (PNG or binary PPM, one after the other, as `ffmpeg -f
//! image2pipe` or a camera driver writes them).

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::sync::{Arc, Mutex};
use thiserror::Error;

/// Largest image accepted, in pixels (a 16k x 16k frame), so that no header makes us
/// allocate without bound.
pub const MAX_PIXELS: u64 = 1 << 28;

/// A problem with the input.
#[derive(Debug, Error)]
pub enum SourceError {
    /// The input does not exist or cannot be read.
    #[error("{path}: {msg}")]
    Open {
        /// The input.
        path: String,
        /// What was wrong.
        msg: String,
    },
    /// An image could not be decoded.
    #[error("{name}: {msg}")]
    Decode {
        /// The image (file name, or `<stdin> image N`).
        name: String,
        /// What was wrong.
        msg: String,
    },
    /// ffmpeg or ffprobe is missing or failed.
    #[error("{0}")]
    Ffmpeg(String),
    /// A video ended before the frames its container announces (a file cut short).
    /// The source ends with it; the frames before it were good.
    #[error("{path}: the video ended after {decoded} frames, but its container announces {announced} (is the file cut?)")]
    Short {
        /// The video.
        path: String,
        /// Frames decoded.
        decoded: u64,
        /// Frames the container announces (ffprobe's `nb_frames`).
        announced: u64,
    },
}

/// One RGB image.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Position in the input, from 0.
    pub index: u64,
    /// Time in seconds: the video's timestamp, or index / fps.
    pub t: f64,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height * 3` bytes, rows top to bottom.
    pub rgb: Vec<u8>,
    /// The image's file name, when it came from a file.
    pub name: Option<String>,
}

/// File name extensions read as images; anything else is a video.
pub const IMAGE_EXTENSIONS: [&str; 7] = ["png", "jpg", "jpeg", "ppm", "pnm", "bmp", "webp"];

fn is_image(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

/// Where frames come from.
pub enum Source {
    /// Image files, in order.
    Files {
        /// The files left.
        files: std::vec::IntoIter<PathBuf>,
        /// Frame rate that times them.
        fps: f64,
        /// Next index.
        next: u64,
    },
    /// A video through ffmpeg.
    Video(Box<Video>),
    /// PNG / PPM images on a reader (standard input).
    Stream {
        /// The reader.
        reader: Box<dyn BufRead + Send>,
        /// Frame rate that times them.
        fps: f64,
        /// Next index.
        next: u64,
        /// Set after an error or the end.
        done: bool,
    },
}

impl Source {
    /// Opens `input`: `-` for a stream of images on standard input, a directory (its
    /// image files in name order), a pattern with `*` or `?` in its file name (the
    /// matching image files in name order), an image file, or else a video file.
    /// `fps` times images (default 30); videos carry their own timestamps.
    ///
    /// # Errors
    ///
    /// [`SourceError::Open`] when the input does not exist, cannot be read or matches no
    /// image; those of [`Video::open`] for a video.
    pub fn open(input: &str, fps: Option<f64>) -> Result<Source, SourceError> {
        let fps = fps.unwrap_or(30.0);
        let open_err = |msg: String| SourceError::Open {
            path: input.to_owned(),
            msg,
        };
        if input == "-" {
            return Ok(Source::stream(
                Box::new(BufReader::new(std::io::stdin())),
                fps,
            ));
        }
        let path = Path::new(input);
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        let files = if name.contains(['*', '?']) && !path.exists() {
            let dir = match path.parent() {
                Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
                _ => PathBuf::from("."),
            };
            let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
                .map_err(|e| open_err(format!("reading {}: {e}", dir.display())))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| wildcard(name, n))
                        && p.is_file()
                })
                .collect();
            v.sort();
            if v.is_empty() {
                return Err(open_err("no file matches".into()));
            }
            v
        } else if path.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(path)
                .map_err(|e| open_err(e.to_string()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_file() && is_image(p))
                .collect();
            v.sort();
            if v.is_empty() {
                return Err(open_err(format!(
                    "no image files ({}) in the directory",
                    IMAGE_EXTENSIONS.join(", ")
                )));
            }
            v
        } else if path.is_file() {
            if is_image(path) {
                vec![path.to_path_buf()]
            } else {
                return Ok(Source::Video(Box::new(Video::open(path)?)));
            }
        } else {
            return Err(open_err("no such file or directory".into()));
        };
        Ok(Source::Files {
            files: files.into_iter(),
            fps,
            next: 0,
        })
    }

    /// A stream of PNG / PPM images on `reader`.
    pub fn stream(reader: Box<dyn BufRead + Send>, fps: f64) -> Source {
        Source::Stream {
            reader,
            fps,
            next: 0,
            done: false,
        }
    }

    /// Frames in the input when known ahead (image files, videos whose container says).
    pub fn len_hint(&self) -> Option<u64> {
        match self {
            Source::Files { files, .. } => Some(files.len() as u64),
            Source::Video(v) => v.frames,
            Source::Stream { .. } => None,
        }
    }

    /// Gives back the pixel buffer of an image done with, so that the next video frame
    /// is read into it instead of a new allocation (a 1280x720 frame is 2.7 MB).
    pub fn recycle(&mut self, rgb: Vec<u8>) {
        if let Source::Video(v) = self {
            v.spare = Some(rgb);
        }
    }

    /// The frame rate the frames are timed by (a video's average rate when known).
    pub fn fps(&self) -> Option<f64> {
        match self {
            Source::Files { fps, .. } | Source::Stream { fps, .. } => Some(*fps),
            Source::Video(v) => v.fps,
        }
    }
}

impl Iterator for Source {
    type Item = Result<Image, SourceError>;

    fn next(&mut self) -> Option<Self::Item> {
        match self {
            Source::Files { files, fps, next } => {
                let p = files.next()?;
                let index = *next;
                *next += 1;
                Some(read_image_file(&p).map(|(width, height, rgb)| Image {
                    index,
                    t: index as f64 / *fps,
                    width,
                    height,
                    rgb,
                    name: Some(p.display().to_string()),
                }))
            }
            Source::Video(v) => v.next_frame().transpose(),
            Source::Stream {
                reader,
                fps,
                next,
                done,
            } => {
                if *done {
                    return None;
                }
                let index = *next;
                match read_stream_image(reader.as_mut(), index) {
                    Ok(None) => {
                        *done = true;
                        None
                    }
                    Ok(Some((width, height, rgb))) => {
                        *next += 1;
                        Some(Ok(Image {
                            index,
                            t: index as f64 / *fps,
                            width,
                            height,
                            rgb,
                            name: None,
                        }))
                    }
                    Err(e) => {
                        *done = true;
                        Some(Err(e))
                    }
                }
            }
        }
    }
}

/// `*` any run of characters, `?` one character.
fn wildcard(pat: &str, name: &str) -> bool {
    let (p, n): (Vec<char>, Vec<char>) = (pat.chars().collect(), name.chars().collect());
    let (mut pi, mut ni, mut star, mut mark) = (0, 0, None, 0);
    while ni < n.len() {
        if pi < p.len() && (p[pi] == '?' || p[pi] == n[ni]) {
            pi += 1;
            ni += 1;
        } else if pi < p.len() && p[pi] == '*' {
            star = Some(pi);
            mark = ni;
            pi += 1;
        } else if let Some(s) = star {
            pi = s + 1;
            mark += 1;
            ni = mark;
        } else {
            return false;
        }
    }
    p[pi..].iter().all(|&c| c == '*')
}

fn limits() -> image::Limits {
    let mut l = image::Limits::default();
    l.max_image_width = Some(1 << 15);
    l.max_image_height = Some(1 << 15);
    l.max_alloc = Some(MAX_PIXELS * 4);
    l
}

fn decode_rgb(bytes: &[u8], name: &str) -> Result<(u32, u32, Vec<u8>), SourceError> {
    let derr = |msg: String| SourceError::Decode {
        name: name.to_owned(),
        msg,
    };
    let mut r = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| derr(e.to_string()))?;
    r.limits(limits());
    let img = r.decode().map_err(|e| derr(e.to_string()))?.to_rgb8();
    let (w, h) = img.dimensions();
    if w == 0 || h == 0 {
        return Err(derr("the image is empty".into()));
    }
    Ok((w, h, img.into_raw()))
}

fn read_image_file(p: &Path) -> Result<(u32, u32, Vec<u8>), SourceError> {
    let bytes = std::fs::read(p).map_err(|e| SourceError::Decode {
        name: p.display().to_string(),
        msg: e.to_string(),
    })?;
    decode_rgb(&bytes, &p.display().to_string())
}

/// The next PNG or PPM of a stream; None at a clean end.
fn read_stream_image(
    r: &mut dyn BufRead,
    index: u64,
) -> Result<Option<(u32, u32, Vec<u8>)>, SourceError> {
    let name = format!("<stdin> image {index}");
    let derr = |msg: String| SourceError::Decode {
        name: name.clone(),
        msg,
    };
    let head = r.fill_buf().map_err(|e| derr(e.to_string()))?;
    if head.is_empty() {
        return Ok(None);
    }
    if head.starts_with(b"\x89PNG") {
        // Signature, then chunks (length, type, data, CRC) up to IEND.
        let mut bytes = vec![0u8; 8];
        r.read_exact(&mut bytes)
            .map_err(|e| derr(format!("PNG signature: {e}")))?;
        loop {
            let mut hdr = [0u8; 8];
            r.read_exact(&mut hdr)
                .map_err(|e| derr(format!("PNG chunk header at byte {}: {e}", bytes.len())))?;
            let len = u32::from_be_bytes([hdr[0], hdr[1], hdr[2], hdr[3]]) as u64;
            if bytes.len() as u64 + len > MAX_PIXELS * 4 {
                return Err(derr(format!("PNG larger than {} bytes", MAX_PIXELS * 4)));
            }
            bytes.extend_from_slice(&hdr);
            let start = bytes.len();
            bytes.resize(start + len as usize + 4, 0);
            r.read_exact(&mut bytes[start..]).map_err(|e| {
                derr(format!(
                    "PNG chunk {:?} cut short: {e}",
                    String::from_utf8_lossy(&hdr[4..])
                ))
            })?;
            if &hdr[4..] == b"IEND" {
                break;
            }
        }
        decode_rgb(&bytes, &name).map(Some)
    } else if head.starts_with(b"P6") {
        let mut fields = Vec::new();
        let mut tok = Vec::new();
        let mut byte = [0u8; 1];
        let mut comment = false;
        // Magic, width, height, maxval, then one whitespace byte.
        while fields.len() < 4 {
            r.read_exact(&mut byte)
                .map_err(|e| derr(format!("PPM header: {e}")))?;
            let c = byte[0];
            if comment {
                comment = c != b'\n';
                continue;
            }
            if c == b'#' {
                comment = true;
            } else if c.is_ascii_whitespace() {
                if !tok.is_empty() {
                    fields.push(String::from_utf8_lossy(&tok).into_owned());
                    tok.clear();
                }
            } else if tok.len() < 16 {
                tok.push(c);
            } else {
                return Err(derr("PPM header field too long".into()));
            }
        }
        let num = |i: usize, what: &str| -> Result<u64, SourceError> {
            fields[i]
                .parse()
                .map_err(|_| derr(format!("PPM {what} {:?} is not a number", fields[i])))
        };
        let (w, h, max) = (num(1, "width")?, num(2, "height")?, num(3, "maxval")?);
        if max != 255 {
            return Err(derr(format!("PPM maxval {max}: only 8-bit (255) is read")));
        }
        if w == 0 || h == 0 || w * h > MAX_PIXELS || w > 1 << 15 || h > 1 << 15 {
            return Err(derr(format!("PPM size {w}x{h} out of range")));
        }
        let mut rgb = vec![0u8; (w * h * 3) as usize];
        r.read_exact(&mut rgb)
            .map_err(|e| derr(format!("PPM pixels cut short: {e}")))?;
        Ok(Some((w as u32, h as u32, rgb)))
    } else {
        Err(derr(format!(
            "not a PNG or binary PPM (P6) image: starts with {:?}",
            String::from_utf8_lossy(&head[..head.len().min(8)])
        )))
    }
}

/// A video decoded by `ffmpeg` into raw RGB frames on a pipe. The `showinfo` filter
/// reports each frame's presentation time on ffmpeg's standard error, read by a thread.
pub struct Video {
    path: PathBuf,
    child: Child,
    stdout: ChildStdout,
    times: Receiver<f64>,
    log: Arc<Mutex<Vec<String>>>,
    width: u32,
    height: u32,
    frames: Option<u64>,
    fps: Option<f64>,
    next: u64,
    done: bool,
    /// A buffer given back by [`Source::recycle`].
    spare: Option<Vec<u8>>,
}

/// The program names, overridable for installs outside the path.
fn ffmpeg_bin(name: &str) -> String {
    let var = format!("GRASP_{}", name.to_ascii_uppercase());
    std::env::var(var).unwrap_or_else(|_| name.to_owned())
}

/// The `showinfo` filter that reports frame times. By default it also checksums
/// every plane of every frame, about 1.4 ms of ffmpeg's CPU time per 1280x720 frame
/// (ffmpeg 5.1 alone under `time`, 300 frames); `checksum=0` (ffmpeg 4.4 and later)
/// turns that off. Older builds, which lack the option, get the plain
/// filter. Asked once per process of the ffmpeg in use.
fn showinfo_filter(ffmpeg: &str) -> &'static str {
    static FILTER: std::sync::OnceLock<&'static str> = std::sync::OnceLock::new();
    FILTER.get_or_init(|| {
        let help = Command::new(ffmpeg)
            .args(["-hide_banner", "-h", "filter=showinfo"])
            .stdin(Stdio::null())
            .stderr(Stdio::null())
            .output();
        match help {
            Ok(o) if String::from_utf8_lossy(&o.stdout).contains("checksum") => {
                "showinfo=checksum=0"
            }
            _ => "showinfo",
        }
    })
}

/// Asks for a 1 MiB pipe (Linux's default cap for unprivileged processes) instead of
/// 64 KiB: a 1280x720 RGB frame is 2.7 MB, which a small pipe passes in 42 rounds of
/// ffmpeg writing and grasp reading, two context switches each when both share a core.
/// Best effort: a refused size leaves the pipe as it was.
#[cfg(target_os = "linux")]
fn widen_pipe(pipe: &ChildStdout) {
    let _ = rustix::pipe::fcntl_setpipe_size(pipe, 1 << 20);
}

#[cfg(not(target_os = "linux"))]
fn widen_pipe(_: &ChildStdout) {}

impl Video {
    /// Probes `path` with ffprobe (size, frame count, rate) and starts ffmpeg.
    ///
    /// # Errors
    ///
    /// [`SourceError::Ffmpeg`] when ffprobe or ffmpeg is missing or fails (a file that is
    /// not a video).
    pub fn open(path: &Path) -> Result<Video, SourceError> {
        let ffprobe = ffmpeg_bin("ffprobe");
        let out = Command::new(&ffprobe)
            .args(["-v", "error", "-select_streams", "v:0", "-show_entries"])
            .arg("stream=width,height,nb_frames,avg_frame_rate")
            .args(["-of", "json"])
            .arg(path)
            .output()
            .map_err(|e| {
                SourceError::Ffmpeg(format!(
                    "running {ffprobe}: {e} (install ffmpeg, e.g. apt-get install ffmpeg, which ships ffprobe)"
                ))
            })?;
        if !out.status.success() {
            return Err(SourceError::Open {
                path: path.display().to_string(),
                msg: format!("ffprobe: {}", String::from_utf8_lossy(&out.stderr).trim()),
            });
        }
        let v: serde_json::Value = serde_json::from_slice(&out.stdout)
            .map_err(|e| SourceError::Ffmpeg(format!("ffprobe output: {e}")))?;
        let s = v["streams"].get(0).ok_or_else(|| SourceError::Open {
            path: path.display().to_string(),
            msg: "no video stream".into(),
        })?;
        let dim = |k: &str| s[k].as_u64().filter(|&d| d > 0 && d <= 1 << 15);
        let (Some(w), Some(h)) = (dim("width"), dim("height")) else {
            return Err(SourceError::Open {
                path: path.display().to_string(),
                msg: format!("video size {}x{} out of range", s["width"], s["height"]),
            });
        };
        let frames = s["nb_frames"].as_str().and_then(|n| n.parse().ok());
        let fps = s["avg_frame_rate"].as_str().and_then(|r| {
            let (a, b) = r.split_once('/')?;
            let (a, b): (f64, f64) = (a.parse().ok()?, b.parse().ok()?);
            (b > 0.0 && a > 0.0).then_some(a / b)
        });
        let ffmpeg = ffmpeg_bin("ffmpeg");
        let mut child = Command::new(&ffmpeg)
            .args([
                "-hide_banner",
                "-nostats",
                "-nostdin",
                "-loglevel",
                "info",
                "-noautorotate",
                "-i",
            ])
            .arg(path)
            .args([
                "-map",
                "0:v:0",
                "-vf",
                showinfo_filter(&ffmpeg),
                "-fps_mode",
                "passthrough",
            ])
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| {
                SourceError::Ffmpeg(format!(
                    "running {ffmpeg}: {e} (install ffmpeg, e.g. apt-get install ffmpeg)"
                ))
            })?;
        let stdout = child.stdout.take().expect("piped");
        widen_pipe(&stdout);
        let stderr = child.stderr.take().expect("piped");
        let (tx, times) = channel();
        let log = Arc::new(Mutex::new(Vec::new()));
        let log2 = Arc::clone(&log);
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines() {
                let Ok(line) = line else { break };
                if line.contains("Parsed_showinfo") && line.contains(" n:") {
                    if let Some(t) = line
                        .split("pts_time:")
                        .nth(1)
                        .and_then(|r| r.split_whitespace().next())
                        .and_then(|t| t.parse::<f64>().ok())
                    {
                        if tx.send(t).is_err() {
                            break;
                        }
                    }
                } else if !line.contains("Parsed_showinfo") {
                    let mut l = log2.lock().expect("log");
                    if l.len() >= 20 {
                        l.remove(0);
                    }
                    l.push(line);
                }
            }
        });
        Ok(Video {
            path: path.to_path_buf(),
            child,
            stdout,
            times,
            log,
            width: w as u32,
            height: h as u32,
            frames,
            fps,
            next: 0,
            done: false,
            spare: None,
        })
    }

    fn failure(&mut self, what: &str) -> SourceError {
        let status = self.child.wait().ok();
        let log = self.log.lock().map(|l| l.join("\n")).unwrap_or_default();
        SourceError::Ffmpeg(format!(
            "ffmpeg on {} {what} (exit {}): {}",
            self.path.display(),
            status
                .and_then(|s| s.code())
                .map_or("?".into(), |c| c.to_string()),
            log.trim()
        ))
    }

    fn next_frame(&mut self) -> Result<Option<Image>, SourceError> {
        if self.done {
            return Ok(None);
        }
        let n = self.width as usize * self.height as usize * 3;
        let mut rgb = self.spare.take().unwrap_or_default();
        // Every byte is overwritten by the read below (or the frame is an error).
        rgb.resize(n, 0);
        let mut got = 0;
        while got < n {
            match self.stdout.read(&mut rgb[got..]) {
                Ok(0) => break,
                Ok(k) => got += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    self.done = true;
                    return Err(SourceError::Ffmpeg(format!("reading ffmpeg's output: {e}")));
                }
            }
        }
        if got == 0 {
            self.done = true;
            let status = self
                .child
                .wait()
                .map_err(|e| SourceError::Ffmpeg(e.to_string()))?;
            if !status.success() {
                return Err(self.failure("failed"));
            }
            if self.next == 0 {
                return Err(SourceError::Open {
                    path: self.path.display().to_string(),
                    msg: "the video has no frames".into(),
                });
            }
            if let Some(announced) = self.frames.filter(|&n| self.next < n) {
                return Err(SourceError::Short {
                    path: self.path.display().to_string(),
                    decoded: self.next,
                    announced,
                });
            }
            return Ok(None);
        }
        if got < n {
            self.done = true;
            return Err(self.failure(&format!("ended inside frame {}", self.next)));
        }
        let index = self.next;
        self.next += 1;
        let t = match self.times.recv() {
            Ok(t) => t,
            Err(_) => {
                self.done = true;
                return Err(self.failure(&format!("gave no timestamp for frame {index}")));
            }
        };
        Ok(Some(Image {
            index,
            t,
            width: self.width,
            height: self.height,
            rgb,
            name: None,
        }))
    }
}

impl Drop for Video {
    fn drop(&mut self) {
        if !self.done {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wildcards() {
        assert!(wildcard("*.png", "frame_001.png"));
        assert!(wildcard("frame_??.png", "frame_01.png"));
        assert!(!wildcard("frame_??.png", "frame_001.png"));
        assert!(!wildcard("*.png", "a.jpg"));
        assert!(wildcard("*", ""));
    }

    fn png(w: u32, h: u32, px: [u8; 3]) -> Vec<u8> {
        let img = image::RgbImage::from_pixel(w, h, image::Rgb(px));
        let mut out = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
            .unwrap();
        out
    }

    #[test]
    fn a_stream_of_png_and_ppm_images() {
        let mut bytes = png(3, 2, [10, 20, 30]);
        bytes.extend_from_slice(b"P6\n# a comment\n2 1\n255\n");
        bytes.extend_from_slice(&[1, 2, 3, 4, 5, 6]);
        bytes.extend(png(1, 1, [7, 8, 9]));
        let src = Source::stream(Box::new(std::io::Cursor::new(bytes)), 10.0);
        let imgs: Vec<Image> = src.collect::<Result<_, _>>().unwrap();
        assert_eq!(imgs.len(), 3);
        assert_eq!(
            (imgs[0].width, imgs[0].height, &imgs[0].rgb[..3]),
            (3, 2, &[10, 20, 30][..])
        );
        assert_eq!(
            (imgs[1].width, imgs[1].rgb.clone()),
            (2, vec![1, 2, 3, 4, 5, 6])
        );
        assert_eq!((imgs[2].index, imgs[2].t), (2, 0.2));
    }

    #[test]
    fn a_cut_stream_names_the_image() {
        let mut bytes = png(3, 2, [10, 20, 30]);
        let cut = png(4, 4, [0, 0, 0]);
        bytes.extend_from_slice(&cut[..cut.len() - 6]);
        let mut src = Source::stream(Box::new(std::io::Cursor::new(bytes)), 10.0);
        assert!(src.next().unwrap().is_ok());
        let e = src.next().unwrap().unwrap_err().to_string();
        assert!(e.starts_with("<stdin> image 1: "), "{e}");
        assert!(src.next().is_none());
        let mut src = Source::stream(Box::new(std::io::Cursor::new(b"GIF89a".to_vec())), 10.0);
        assert!(src
            .next()
            .unwrap()
            .unwrap_err()
            .to_string()
            .contains("not a PNG"));
        let mut src = Source::stream(
            Box::new(std::io::Cursor::new(b"P6 99999 99999 255\n".to_vec())),
            10.0,
        );
        assert!(src
            .next()
            .unwrap()
            .unwrap_err()
            .to_string()
            .contains("out of range"));
    }

    /// Issue 25 row 7: `.ppm`, `.pnm`, `.bmp` and `.webp` are listed as image types,
    /// yet decoding them was "The image format Pnm is not supported" (the `image`
    /// crate's features). Every listed type decodes: a 2x2 image red, green / blue,
    /// white, written by ffmpeg (BMP, lossless WebP) or by hand (PPM).
    #[test]
    fn every_listed_image_type_decodes() {
        const PPM: &[u8] = b"P6\n2 2\n255\n\xff\x00\x00\x00\xff\x00\x00\x00\xff\xff\xff\xff";
        const BMP: &[u8] = &[
            0x42, 0x4d, 0x46, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x36, 0x00, 0x00, 0x00,
            0x28, 0x00, 0x00, 0x00, 0x02, 0x00, 0x00, 0x00, 0x02, 0x00, 0x00, 0x00, 0x01, 0x00,
            0x18, 0x00, 0x00, 0x00, 0x00, 0x00, 0x10, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
            0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xff, 0x00,
            0x00, 0xff, 0xff, 0xff, 0x00, 0x00, 0x00, 0x00, 0xff, 0x00, 0xff, 0x00, 0x00, 0x00,
        ];
        const WEBP: &[u8] = &[
            0x52, 0x49, 0x46, 0x46, 0x2c, 0x00, 0x00, 0x00, 0x57, 0x45, 0x42, 0x50, 0x56, 0x50,
            0x38, 0x4c, 0x1f, 0x00, 0x00, 0x00, 0x2f, 0x01, 0x40, 0x00, 0x00, 0x1f, 0x20, 0x10,
            0x48, 0xde, 0x1f, 0x3a, 0x8d, 0xf9, 0x17, 0x10, 0x14, 0xfc, 0x1f, 0xdd, 0xfc, 0x47,
            0x64, 0x0f, 0xe0, 0x06, 0x0c, 0x11, 0xfd, 0x0f, 0x01, 0x00,
        ];
        const RGB: [u8; 12] = [255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255];
        let mut jpeg = Vec::new();
        image::RgbImage::from_raw(2, 2, RGB.to_vec())
            .unwrap()
            .write_to(
                &mut std::io::Cursor::new(&mut jpeg),
                image::ImageFormat::Jpeg,
            )
            .unwrap();
        let png = {
            let mut out = Vec::new();
            image::RgbImage::from_raw(2, 2, RGB.to_vec())
                .unwrap()
                .write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
                .unwrap();
            out
        };
        let dir = tempfile::tempdir().unwrap();
        for ext in IMAGE_EXTENSIONS {
            let bytes: &[u8] = match ext {
                "png" => &png,
                "jpg" | "jpeg" => &jpeg,
                "ppm" | "pnm" => PPM,
                "bmp" => BMP,
                "webp" => WEBP,
                other => panic!("no test image for the listed type {other}"),
            };
            std::fs::write(dir.path().join(format!("{ext}.{ext}")), bytes).unwrap();
        }
        let imgs: Vec<Image> = Source::open(dir.path().to_str().unwrap(), None)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(imgs.len(), IMAGE_EXTENSIONS.len());
        for img in &imgs {
            let name = img.name.as_deref().unwrap();
            assert_eq!((img.width, img.height), (2, 2), "{name}");
            if !name.ends_with(".jpg") && !name.ends_with(".jpeg") {
                assert_eq!(img.rgb, RGB, "{name}");
            }
        }
    }

    #[test]
    fn directories_globs_and_missing_inputs() {
        let dir = tempfile::tempdir().unwrap();
        for (i, px) in [[255, 0, 0], [0, 255, 0]].iter().enumerate() {
            std::fs::write(dir.path().join(format!("f{i}.png")), png(2, 2, *px)).unwrap();
        }
        std::fs::write(dir.path().join("notes.txt"), "x").unwrap();
        let d = dir.path().to_str().unwrap();
        let imgs: Vec<Image> = Source::open(d, Some(2.0))
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(imgs.len(), 2);
        assert_eq!((imgs[1].t, &imgs[1].rgb[..3]), (0.5, &[0, 255, 0][..]));
        assert!(imgs[0].name.as_deref().unwrap().ends_with("f0.png"));
        let g = format!("{d}/f*.png");
        assert_eq!(Source::open(&g, None).unwrap().count(), 2);
        assert!(Source::open(&format!("{d}/none*.png"), None).is_err());
        let e = Source::open(&format!("{d}/missing.mp4"), None)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("no such file"), "{e}");
        std::fs::write(dir.path().join("bad.png"), b"\x89PNG garbage").unwrap();
        let mut s = Source::open(&format!("{d}/bad.png"), None).unwrap();
        assert!(s
            .next()
            .unwrap()
            .unwrap_err()
            .to_string()
            .contains("bad.png"));
    }
}
