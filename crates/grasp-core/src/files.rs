//! All-or-nothing file output: a set of files written at once
//! ([`write_all_atomic`]), or one written as a stream goes ([`StreamFile`]).
//!
//! A learned domain, its problem and its report belong together: a reader that finds
//! the domain of one run next to the report of another draws wrong conclusions. So
//! the outputs of one run are written as a set: every file is first staged as a
//! temporary in the target folder, then renamed into place. A file that is replaced
//! is first moved to a backup name, so that if a rename fails midway the files
//! already replaced get their old contents back and the new ones are removed: the
//! folder holds either all new files or all old ones, never a mix, and no temporary
//! or backup file is left behind.
//!
//! A target that is not a regular file (a device such as `/dev/null`, a FIFO, a socket,
//! or a symbolic link to one, such as `/dev/stdout`) is written through in place, after
//! the regular files are in: renaming over it would replace the device with a plain
//! file, and as root that breaks every later reader of `/dev/null`.

use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// One output file: its name in the folder and how to write its contents.
pub type OutputFile<'a> = (&'a str, &'a dyn Fn(&mut dyn Write) -> io::Result<()>);

/// A tag unique to this process and call, so that concurrent writers (threads or
/// processes) into one folder never share a temporary name.
fn unique_tag() -> String {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    format!(
        "{}-{}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    )
}

/// Writes `write`'s output to a new file at `path`, flushed to disk.
fn stage(path: &Path, write: &dyn Fn(&mut dyn Write) -> io::Result<()>) -> io::Result<()> {
    let mut f = BufWriter::new(File::create(path)?);
    write(&mut f)?;
    f.into_inner().map_err(|e| e.into_error())?.sync_all()
}

/// Whether `path` exists and, followed through symbolic links, is neither a regular
/// file nor a directory: a device, FIFO or socket, written in place, never replaced.
fn is_special(path: &Path) -> bool {
    fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir())
}

/// Writes `write`'s output into the existing special file at `path`.
fn write_through(path: &Path, write: &dyn Fn(&mut dyn Write) -> io::Result<()>) -> io::Result<()> {
    let mut f = BufWriter::new(fs::OpenOptions::new().write(true).open(path)?);
    write(&mut f)?;
    f.flush()
}

/// Puts the folder back as it was: each replaced file gets its backup back, each
/// file that did not exist before is removed. Latest first.
fn roll_back(done: &[(PathBuf, Option<PathBuf>)]) {
    for (fin, backup) in done.iter().rev() {
        match backup {
            Some(b) => {
                let _ = fs::rename(b, fin);
            }
            None => {
                let _ = fs::remove_file(fin);
            }
        }
    }
}

/// Writes every file into `dir` (created if missing), whole or not at all, and
/// returns their paths in order.
///
/// All files are staged as temporaries (`.{name}.tmp…`) first; a failing writer
/// removes them and leaves the folder untouched. Then each existing file is moved to
/// a backup (`.{name}.bak…`) and its temporary renamed into place; if any of these
/// renames fails, the files already replaced are restored from their backups, the
/// new ones are removed, and the error is returned. Special targets (see the module
/// docs) are written last, in place; if one fails, the regular files are rolled back
/// too. On success the backups are deleted.
///
/// # Errors
///
/// The first [`io::Error`]: creating `dir`, a writer's own error, or a failed rename or
/// in-place write (after the rollback above).
pub fn write_all_atomic(dir: &Path, files: &[OutputFile<'_>]) -> io::Result<Vec<PathBuf>> {
    fs::create_dir_all(dir)?;
    let tag = unique_tag();
    let (special, regular): (Vec<_>, Vec<_>) = files
        .iter()
        .enumerate()
        .partition(|(_, (name, _))| is_special(&dir.join(name)));
    let mut temps: Vec<(PathBuf, PathBuf)> = Vec::with_capacity(regular.len());
    for (_, (name, write)) in &regular {
        let tmp = dir.join(format!(".{name}.tmp{tag}"));
        temps.push((tmp.clone(), dir.join(name)));
        if let Err(e) = stage(&tmp, *write) {
            for (tmp, _) in &temps {
                let _ = fs::remove_file(tmp);
            }
            return Err(e);
        }
    }

    // (final path, its backup when it replaced a file)
    let mut done: Vec<(PathBuf, Option<PathBuf>)> = Vec::with_capacity(temps.len());
    for (i, ((tmp, fin), (_, (name, _)))) in temps.iter().zip(&regular).enumerate() {
        let step = (|| {
            let backup = match fs::symlink_metadata(fin) {
                // A directory is not replaced: the rename below fails on it.
                Ok(m) if !m.is_dir() => {
                    let b = dir.join(format!(".{name}.bak{tag}"));
                    fs::rename(fin, &b)?;
                    Some(b)
                }
                _ => None,
            };
            if let Err(e) = fs::rename(tmp, fin) {
                if let Some(b) = &backup {
                    let _ = fs::rename(b, fin);
                }
                return Err(e);
            }
            Ok(backup)
        })();
        match step {
            Ok(backup) => done.push((fin.clone(), backup)),
            Err(e) => {
                roll_back(&done);
                for (tmp, _) in &temps[i..] {
                    let _ = fs::remove_file(tmp);
                }
                return Err(e);
            }
        }
    }
    for (_, (name, write)) in &special {
        if let Err(e) = write_through(&dir.join(name), *write) {
            roll_back(&done);
            return Err(e);
        }
    }
    for (_, backup) in &done {
        if let Some(b) = backup {
            let _ = fs::remove_file(b);
        }
    }
    // The paths in the order of `files`.
    let mut paths: Vec<(usize, PathBuf)> = regular
        .iter()
        .map(|(i, _)| *i)
        .zip(done.into_iter().map(|(fin, _)| fin))
        .chain(special.iter().map(|(i, (name, _))| (*i, dir.join(name))))
        .collect();
    paths.sort_by_key(|(i, _)| *i);
    Ok(paths.into_iter().map(|(_, p)| p).collect())
}

/// Writes one file atomically: readers see the old contents or the new ones, never
/// a partial file. The folder of `path` is created if missing.
///
/// # Errors
///
/// An [`io::Error`] of kind [`InvalidInput`](io::ErrorKind::InvalidInput) when `path` has no
/// UTF-8 file name; otherwise as [`write_all_atomic`].
pub fn write_atomic(
    path: &Path,
    write: impl Fn(&mut dyn Write) -> io::Result<()>,
) -> io::Result<PathBuf> {
    let (dir, name) = split(path)?;
    let mut out = write_all_atomic(dir, &[(name, &write)])?;
    Ok(out.remove(0))
}

/// One output file written as a stream goes (frames as they are perceived, a
/// timeline as the demonstration is learned), whole or absent all the same: the
/// bytes go to a temporary in the target's folder (`.{name}.{tag}.partial`) that
/// [`commit`](Self::commit) flushes, syncs and renames into place; dropped
/// uncommitted (an error stopped the writer), the temporary is removed, so the
/// folder never holds half a file. A special target (a device, a FIFO, a link to
/// one; see the module docs) is written through in place instead, never replaced.
pub struct StreamFile {
    w: BufWriter<File>,
    path: PathBuf,
    /// The temporary renamed at commit; `None` when written through.
    tmp: Option<PathBuf>,
    committed: bool,
}

impl StreamFile {
    /// Starts the file at `path`, creating its folder if needed.
    ///
    /// # Errors
    /// When `path` has no file name, or the folder or the temporary cannot be
    /// created (or the special file opened).
    pub fn create(path: &Path) -> io::Result<StreamFile> {
        let (dir, name) = split(path)?;
        fs::create_dir_all(dir)?;
        let path = dir.join(name);
        if is_special(&path) {
            let f = fs::OpenOptions::new().write(true).open(&path)?;
            return Ok(StreamFile {
                w: BufWriter::with_capacity(1 << 16, f),
                path,
                tmp: None,
                committed: false,
            });
        }
        let tmp = dir.join(format!(".{name}.{}.partial", unique_tag()));
        let f = File::create(&tmp)?;
        Ok(StreamFile {
            w: BufWriter::with_capacity(1 << 16, f),
            path,
            tmp: Some(tmp),
            committed: false,
        })
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flushes and syncs what was written and renames the temporary to the final
    /// name (a special target is only flushed); returns the final path.
    ///
    /// # Errors
    /// When flushing, syncing or renaming fails; the temporary is removed then.
    pub fn commit(mut self) -> io::Result<PathBuf> {
        self.w.flush()?;
        if let Some(tmp) = &self.tmp {
            self.w.get_ref().sync_all()?;
            fs::rename(tmp, &self.path)?;
        }
        self.committed = true;
        Ok(self.path.clone())
    }
}

impl Write for StreamFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.w.write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.w.write_all(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.w.flush()
    }
}

impl Drop for StreamFile {
    fn drop(&mut self) {
        if let (false, Some(tmp)) = (self.committed, &self.tmp) {
            let _ = fs::remove_file(tmp);
        }
    }
}

/// The folder (`.` for a bare name) and the file name of `path`.
fn split(path: &Path) -> io::Result<(&Path, &str)> {
    let name = path.file_name().and_then(|n| n.to_str()).ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{}: not a file name", path.display()),
        )
    })?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    Ok((dir, name))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(what: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("grasp-core-atomic-{what}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn atomic_write_leaves_nothing_on_error() {
        let dir = scratch("error");
        let ok = |w: &mut dyn Write| w.write_all(b"ok");
        let fail = |_: &mut dyn Write| Err(io::Error::other("disk full"));
        assert!(write_all_atomic(&dir, &[("a.txt", &ok), ("b.txt", &fail)]).is_err());
        assert_eq!(
            fs::read_dir(&dir).unwrap().count(),
            0,
            "no partial or temporary file"
        );
        write_all_atomic(&dir, &[("a.txt", &ok), ("b.txt", &ok)]).unwrap();
        assert_eq!(fs::read_to_string(dir.join("b.txt")).unwrap(), "ok");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_rename_restores_the_files_already_replaced() {
        let dir = scratch("rename");
        fs::create_dir_all(dir.join("b.txt")).unwrap();
        fs::write(dir.join("b.txt").join("keep"), "x").unwrap();
        fs::write(dir.join("a.txt"), "old").unwrap();
        let new = |w: &mut dyn Write| w.write_all(b"new");
        // a.txt is replaced first; b.txt is a non-empty directory, so its rename fails.
        let c = |w: &mut dyn Write| w.write_all(b"new c");
        assert!(
            write_all_atomic(&dir, &[("a.txt", &new), ("c.txt", &c), ("b.txt", &new)]).is_err()
        );
        assert_eq!(fs::read_to_string(dir.join("a.txt")).unwrap(), "old");
        assert_eq!(
            names(&dir),
            ["a.txt", "b.txt"],
            "c.txt did not exist before; no temporary or backup file"
        );
        assert_eq!(
            fs::read_to_string(dir.join("b.txt").join("keep")).unwrap(),
            "x"
        );

        fs::remove_dir_all(dir.join("b.txt")).unwrap();
        let paths = write_all_atomic(&dir, &[("a.txt", &new), ("b.txt", &new)]).unwrap();
        assert_eq!(paths, [dir.join("a.txt"), dir.join("b.txt")]);
        assert_eq!(fs::read_to_string(dir.join("a.txt")).unwrap(), "new");
        assert_eq!(names(&dir), ["a.txt", "b.txt"], "backups removed");
        fs::remove_dir_all(&dir).unwrap();
    }

    /// `dir/out.fifo`, made by `mkfifo`.
    fn make_fifo(dir: &Path) -> PathBuf {
        let fifo = dir.join("out.fifo");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(made.success());
        fifo
    }

    /// A FIFO stands for `/dev/null` and `/dev/stdout`: a test must never risk
    /// replacing the real ones.
    #[test]
    fn a_special_file_is_written_through_not_replaced() {
        use std::os::unix::fs::FileTypeExt;
        let dir = scratch("fifo");
        fs::create_dir_all(&dir).unwrap();
        let fifo = make_fifo(&dir);
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || fs::read_to_string(fifo).unwrap())
        };
        let a = |w: &mut dyn Write| w.write_all(b"a");
        let b = |w: &mut dyn Write| w.write_all(b"through the pipe");
        let paths = write_all_atomic(&dir, &[("out.fifo", &b), ("a.txt", &a)]).unwrap();
        assert_eq!(paths, [fifo.clone(), dir.join("a.txt")]);
        // Checked before joining: a reader blocked on a FIFO that was replaced never ends.
        assert!(fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
        assert_eq!(reader.join().unwrap(), "through the pipe");
        assert_eq!(fs::read_to_string(dir.join("a.txt")).unwrap(), "a");
        assert_eq!(names(&dir), ["a.txt", "out.fifo"], "no temporary left");

        // Through a symbolic link, as `/dev/stdout` is one: the link stays a link.
        let link = dir.join("link");
        std::os::unix::fs::symlink(&fifo, &link).unwrap();
        let reader = std::thread::spawn(move || fs::read_to_string(fifo).unwrap());
        write_atomic(&link, |w| w.write_all(b"linked")).unwrap();
        assert!(fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(reader.join().unwrap(), "linked");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_stream_file_appears_whole_at_commit_and_not_at_all_when_dropped() {
        let dir = scratch("stream");
        let path = dir.join("frames.jsonl");
        let mut f = StreamFile::create(&path).unwrap();
        f.write_all(b"line 1\n").unwrap();
        f.flush().unwrap();
        assert!(
            !path.exists(),
            "nothing under the final name before the commit"
        );
        assert_eq!(names(&dir).len(), 1);
        assert_eq!(f.commit().unwrap(), path);
        assert_eq!(fs::read_to_string(&path).unwrap(), "line 1\n");
        assert_eq!(names(&dir), ["frames.jsonl"]);

        // An error stops the writer: the old file stays, the temporary goes.
        let mut f = StreamFile::create(&path).unwrap();
        f.write_all(b"half").unwrap();
        drop(f);
        assert_eq!(fs::read_to_string(&path).unwrap(), "line 1\n");
        assert_eq!(names(&dir), ["frames.jsonl"]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_stream_file_writes_through_a_fifo() {
        use std::os::unix::fs::FileTypeExt;
        let dir = scratch("stream-fifo");
        fs::create_dir_all(&dir).unwrap();
        let fifo = make_fifo(&dir);
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || fs::read_to_string(fifo).unwrap())
        };
        let mut f = StreamFile::create(&fifo).unwrap();
        f.write_all(b"streamed").unwrap();
        assert_eq!(f.commit().unwrap(), fifo);
        assert!(fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
        assert_eq!(reader.join().unwrap(), "streamed");
        assert_eq!(names(&dir), ["out.fifo"]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn write_atomic_replaces_one_file() {
        let dir = scratch("single");
        let path = dir.join("x.json");
        write_atomic(&path, |w| w.write_all(b"1")).unwrap();
        assert_eq!(write_atomic(&path, |w| w.write_all(b"2")).unwrap(), path);
        assert_eq!(fs::read_to_string(&path).unwrap(), "2");
        assert!(write_atomic(&path, |_| Err(io::Error::other("no"))).is_err());
        assert_eq!(fs::read_to_string(&path).unwrap(), "2");
        assert_eq!(names(&dir), ["x.json"]);
        fs::remove_dir_all(&dir).unwrap();
    }
}
