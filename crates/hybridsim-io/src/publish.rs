//! All-or-none output: a run's files appear in their directory together or
//! not at all.
//!
//! Every file is written into a fresh temporary directory beside the target
//! (`tempfile`: a random name, created exclusively, so a planted symlink or
//! another run cannot be written through), synced, and the directory is then
//! renamed into place. An existing output directory is moved aside first
//! and deleted only once the new one is in place; if anything fails it is
//! put back. Only a directory that holds nothing but what hybridsim wrote
//! there (its [`MANIFEST`]) is replaced: a user's file in it stops the run
//! before anything is touched. A write that its caller cancels
//! ([`Cancel`]: the command's SIGINT handler) removes its temporary
//! directory and fails with [`io::ErrorKind::Interrupted`] — the process is
//! the command's to end, never the library's. Temporaries left by runs that
//! were killed outright (SIGKILL) are removed by the next run into the same
//! place.

use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Files of an output directory: paths relative to it, and their bytes.
pub type Files<'a> = Vec<(String, crate::content::Content<'a>)>;

/// The list of the files an output directory holds, one relative path per
/// line, written into it last: what a later run may replace. Anything else
/// in the directory is someone else's, and the directory is left alone.
pub const MANIFEST: &str = ".hybridsim-output";

/// The marker of an output directory written before [`MANIFEST`] existed.
const MARKERS: [&str; 2] = ["summary.json", "fig4.json"];

/// The top-level files such an older output holds (and its `*.svg`,
/// `*.png` figures), and its subdirectories (`hybridsim fig4`'s runs).
const LEGACY_FILES: [&str; 5] = [
    "summary.json",
    "events.json",
    "trajectory.csv",
    "fig4.json",
    "runs.jsonl",
];
const LEGACY_DIRS: [&str; 2] = ["exact", "practical"];

/// The first entry of the existing directory `dir` (a relative path) that
/// this program did not write, if any: not listed in its [`MANIFEST`], or,
/// in an older output without one, not one of the names it writes. An
/// unmarked directory's first entry is foreign.
fn first_foreign(dir: &Path) -> io::Result<Option<String>> {
    let mut entries: Vec<String> = Vec::new();
    list_files(dir, "", &mut entries)?;
    entries.sort();
    let manifest = match fs::read_to_string(dir.join(MANIFEST)) {
        Ok(text) => Some(
            text.lines()
                .map(str::to_string)
                .collect::<std::collections::HashSet<_>>(),
        ),
        Err(e) if e.kind() == io::ErrorKind::NotFound => None,
        Err(e) => return Err(e),
    };
    let legacy = manifest.is_none() && MARKERS.iter().any(|m| dir.join(m).is_file());
    let ours = |rel: &str| match &manifest {
        Some(listed) => rel == MANIFEST || listed.contains(rel),
        None if legacy => match rel.split_once('/') {
            Some((top, _)) => LEGACY_DIRS.contains(&top),
            None => LEGACY_FILES.contains(&rel) || rel.ends_with(".svg") || rel.ends_with(".png"),
        },
        None => false,
    };
    Ok(entries.into_iter().find(|rel| !ours(rel)))
}

/// Every file below `dir` as a path relative to it (`prefix` joined), and
/// every directory with nothing in it as `name/`.
fn list_files(dir: &Path, prefix: &str, out: &mut Vec<String>) -> io::Result<()> {
    let mut any = false;
    for entry in fs::read_dir(dir)? {
        let entry = entry?;
        any = true;
        let name = entry.file_name().to_string_lossy().into_owned();
        let rel = if prefix.is_empty() {
            name
        } else {
            format!("{prefix}/{name}")
        };
        // A symlink is an entry of its own, never followed.
        if entry.file_type()?.is_dir() {
            list_files(&entry.path(), &rel, out)?;
        } else {
            out.push(rel);
        }
    }
    if !any && !prefix.is_empty() {
        out.push(format!("{prefix}/"));
    }
    Ok(())
}

/// Asks a write to stop: the caller's (the command's signal handler, a
/// test's flag). A staging that sees it removes its temporary directory and
/// fails with [`io::ErrorKind::Interrupted`]; the library never ends the
/// process.
#[derive(Clone)]
pub struct Cancel(Arc<dyn Fn() -> bool + Send + Sync>);

impl Cancel {
    /// A write nothing stops.
    pub fn never() -> Self {
        Cancel(Arc::new(|| false))
    }

    /// A write that stops once `stop()` is true.
    pub fn when(stop: impl Fn() -> bool + Send + Sync + 'static) -> Self {
        Cancel(Arc::new(stop))
    }

    /// Whether the write should stop.
    pub fn is_cancelled(&self) -> bool {
        (self.0)()
    }
}

impl std::fmt::Debug for Cancel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Cancel({})", self.is_cancelled())
    }
}

/// The error of a write that [`Cancel`] stopped.
pub fn interrupted() -> io::Error {
    io::Error::new(io::ErrorKind::Interrupted, "interrupted: no output was written")
}

/// Publishes `files` as the directory `dir`, all or none.
pub fn publish(dir: &Path, files: &Files<'_>) -> io::Result<()> {
    publish_with(dir, files, Cancel::never())
}

/// As [`publish`], stopped (nothing written) when `cancel` says so.
pub fn publish_with(dir: &Path, files: &Files<'_>, cancel: Cancel) -> io::Result<()> {
    let staging = Staging::new(dir, cancel)?;
    for (rel, bytes) in files {
        staging.write(rel, bytes)?;
    }
    staging.commit()
}

/// An output directory being written: files go into a temporary directory
/// beside `dir`, which [`Staging::commit`] renames into place. Dropped
/// without a commit, the temporary directory is removed.
pub struct Staging {
    dir: PathBuf,
    parent: PathBuf,
    name: String,
    tmp: tempfile::TempDir,
    cancel: Cancel,
    /// The files created, for the [`MANIFEST`].
    written: std::sync::Mutex<Vec<String>>,
}

impl Staging {
    /// Checks that `dir` may be replaced (absent, empty or an earlier output
    /// of hybridsim and nothing else) and creates the temporary directory;
    /// `cancel` stops the write.
    pub fn new(dir: &Path, cancel: Cancel) -> io::Result<Self> {
        let name = dir
            .file_name()
            .and_then(|n| n.to_str())
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "the output path has no directory name"))?
            .to_string();
        let parent = match dir.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if dir.exists() {
            if !dir.is_dir() {
                return Err(io::Error::new(
                    io::ErrorKind::AlreadyExists,
                    format!("{} exists and is not a directory", dir.display()),
                ));
            }
            if let Some(entry) = first_foreign(dir)? {
                return Err(io::Error::new(
                    io::ErrorKind::AlreadyExists,
                    format!(
                        "{} holds `{entry}`, which hybridsim did not write: the directory is left alone (nothing was touched); move that out or choose another directory",
                        dir.display()
                    ),
                ));
            }
        }
        fs::create_dir_all(&parent)?;
        remove_stale(&parent, &name);
        let pid = std::process::id();
        let tmp = tempfile::Builder::new()
            .prefix(&format!(".{name}.hybridsim-tmp-{pid}-"))
            .tempdir_in(&parent)?;
        Ok(Staging {
            dir: dir.to_path_buf(),
            parent,
            name,
            tmp,
            cancel,
            written: std::sync::Mutex::new(Vec::new()),
        })
    }

    /// Creates the file `rel` (a new file; parents made as needed) for a
    /// writer of its own. Sync it ([`File::sync_all`]) before the commit.
    pub fn create(&self, rel: &str) -> io::Result<File> {
        let path = self.tmp.path().join(rel);
        if let Some(sub) = path.parent() {
            fs::create_dir_all(sub)?;
        }
        let file = File::options().write(true).create_new(true).open(&path)?;
        if let Ok(mut w) = self.written.lock() {
            w.push(rel.replace('\\', "/"));
        }
        Ok(file)
    }

    /// Writes and syncs the file `rel`.
    pub fn write(&self, rel: &str, bytes: &crate::content::Content<'_>) -> io::Result<()> {
        let f = self.create(rel)?;
        let mut w = io::BufWriter::with_capacity(1 << 20, f);
        bytes.write_to(&mut w)?;
        let f = w.into_inner().map_err(io::IntoInnerError::into_error)?;
        f.sync_all()?;
        self.check()
    }

    /// What stops this write, for a writer of its own (the CSV thread).
    pub fn cancel(&self) -> Cancel {
        self.cancel.clone()
    }

    /// [`interrupted`] if the write was asked to stop (the temporary
    /// directory goes when the staging is dropped).
    pub fn check(&self) -> io::Result<()> {
        if self.cancel.is_cancelled() {
            Err(interrupted())
        } else {
            Ok(())
        }
    }

    /// Puts the directory in place of `dir` (an earlier output there is
    /// replaced; if anything fails it is put back).
    pub fn commit(self) -> io::Result<()> {
        let mut listed = self
            .written
            .lock()
            .map(|w| w.join("\n"))
            .map_err(|_| io::Error::other("the list of written files was poisoned"))?;
        listed.push('\n');
        self.write(MANIFEST, &crate::content::Content::Bytes(listed.into_bytes()))?;
        let Staging {
            dir,
            parent,
            name,
            tmp,
            cancel: _,
            written: _,
        } = self;
        sync_dir(tmp.path());
        let pid = std::process::id();
        if dir.exists() {
            let old = tempfile::Builder::new()
                .prefix(&format!(".{name}.hybridsim-old-{pid}-"))
                .tempdir_in(&parent)?
                .keep();
            // `old` is an empty placeholder: the previous output takes its name.
            fs::remove_dir(&old)?;
            fs::rename(&dir, &old)?;
            if let Err(e) = fs::rename(tmp.path(), &dir) {
                let _ = fs::rename(&old, &dir);
                return Err(e);
            }
            let _ = tmp.keep();
            let _ = fs::remove_dir_all(&old);
        } else {
            fs::rename(tmp.path(), &dir)?;
            let _ = tmp.keep();
        }
        sync_dir(&parent);
        Ok(())
    }
}

/// A file whose `flush` also makes it durable (`fsync`), for a writer that
/// ends in a thread of its own. On Linux it asks the kernel to start
/// writing back every 16 MB as it goes (`sync_file_range`), so that the
/// final sync of a large file waits for little.
pub struct DurableFile {
    file: File,
    written: u64,
    started: u64,
}

impl DurableFile {
    /// Bytes between two write-back requests.
    const WRITEBACK: u64 = 16 << 20;

    /// Wraps `file`.
    pub fn new(file: File) -> Self {
        DurableFile {
            file,
            written: 0,
            started: 0,
        }
    }
}

impl Write for DurableFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.file.write(buf)?;
        self.written += n as u64;
        #[cfg(target_os = "linux")]
        if self.written - self.started >= Self::WRITEBACK {
            use std::os::fd::AsRawFd;
            // SAFETY: a valid descriptor and range; the call only schedules
            // write-back, and its failure only loses that hint.
            unsafe {
                libc::sync_file_range(
                    self.file.as_raw_fd(),
                    self.started as libc::off64_t,
                    (self.written - self.started) as libc::off64_t,
                    libc::SYNC_FILE_RANGE_WRITE,
                );
            }
            self.started = self.written;
        }
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.sync_all()
    }
}

/// Removes temporaries `.{name}.hybridsim-{tmp,old}-PID-…` in `parent` left by
/// runs that no longer exist.
fn remove_stale(parent: &Path, name: &str) {
    let Ok(entries) = fs::read_dir(parent) else { return };
    let prefixes = [format!(".{name}.hybridsim-tmp-"), format!(".{name}.hybridsim-old-")];
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(s) = file_name.to_str() else { continue };
        let Some(rest) = prefixes.iter().find_map(|p| s.strip_prefix(p.as_str())) else {
            continue;
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        if pid != std::process::id() && !alive(pid) {
            let _ = fs::remove_dir_all(entry.path());
        }
    }
}

/// Whether process `pid` exists (Linux: `/proc/PID`; elsewhere assumed so,
/// which keeps the temporary).
fn alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new(&format!("/proc/{pid}")).exists()
    } else {
        true
    }
}

fn sync_dir(dir: &Path) {
    // Best effort: some file systems cannot sync a directory.
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}
