//! Unpacking an FMU: a zip archive, into a fresh temporary directory, with
//! no path escaping it. An entry whose name is absolute, holds `..` or a
//! drive prefix, or that is a symbolic link is refused before anything is
//! written, so a crafted FMU cannot write outside the directory or make a
//! later entry do so.

use crate::FmuError;
use std::io::Read;
use std::path::{Component, Path, PathBuf};

/// The unpacked FMU: its directory (removed when this is dropped) and its
/// `modelDescription.xml`.
#[derive(Debug)]
pub struct Unpacked {
    /// The directory.
    pub dir: tempfile::TempDir,
    /// `modelDescription.xml`, as text.
    pub description: String,
}

/// The relative path an entry named `name` may be written at, or why not.
fn safe_path(name: &str) -> Result<PathBuf, String> {
    if name.contains('\\') || name.contains('\0') {
        return Err(format!("entry `{name}` has a backslash or NUL in its name"));
    }
    let path = Path::new(name);
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::Normal(part) => out.push(part),
            Component::CurDir => {}
            Component::ParentDir => return Err(format!("entry `{name}` leaves the archive (`..`)")),
            Component::RootDir | Component::Prefix(_) => return Err(format!("entry `{name}` is an absolute path")),
        }
    }
    Ok(out)
}

/// Unpacks the FMU at `file`.
pub fn unpack(file: &Path) -> Result<Unpacked, FmuError> {
    let bytes = std::fs::File::open(file).map_err(|e| FmuError::Read(e.to_string()))?;
    // Buffered: the archive's directory is read in small pieces.
    let mut zip = zip::ZipArchive::new(std::io::BufReader::new(bytes)).map_err(|e| FmuError::NotZip(e.to_string()))?;
    // Every entry checked before the first is written.
    let mut plan = Vec::with_capacity(zip.len());
    for i in 0..zip.len() {
        let entry = zip.by_index_raw(i).map_err(|e| FmuError::NotZip(e.to_string()))?;
        let name = entry.name().map_err(|e| FmuError::NotZip(e.to_string()))?.to_string();
        if entry.is_symlink() {
            return Err(FmuError::UnsafeEntry(format!("entry `{name}` is a symbolic link")));
        }
        let path = safe_path(&name).map_err(FmuError::UnsafeEntry)?;
        plan.push((path, entry.is_dir()));
    }
    let dir = tempfile::Builder::new()
        .prefix("hybridsim-fmu-")
        .tempdir()
        .map_err(|e| FmuError::Read(format!("cannot create a temporary directory: {e}")))?;
    let mut description = None;
    for (i, (path, is_dir)) in plan.into_iter().enumerate() {
        // What a run reads: the description, the binaries and the
        // resources (sources and documentation stay in the archive).
        let needed =
            path == Path::new("modelDescription.xml") || path.starts_with("binaries") || path.starts_with("resources");
        if path.as_os_str().is_empty() || !needed {
            continue;
        }
        let target = dir.path().join(&path);
        let write = |e: std::io::Error| FmuError::Read(format!("cannot unpack `{}`: {e}", path.display()));
        if is_dir {
            std::fs::create_dir_all(&target).map_err(write)?;
            continue;
        }
        if let Some(parent) = target.parent() {
            std::fs::create_dir_all(parent).map_err(write)?;
        }
        let mut entry = zip.by_index(i).map_err(|e| FmuError::NotZip(e.to_string()))?;
        let mut data = Vec::with_capacity(entry.size() as usize);
        entry
            .read_to_end(&mut data)
            .map_err(|e| FmuError::NotZip(e.to_string()))?;
        std::fs::write(&target, &data).map_err(write)?;
        if path == Path::new("modelDescription.xml") {
            let text = String::from_utf8(data)
                .map_err(|_| FmuError::Description("modelDescription.xml is not UTF-8".into()))?;
            description = Some(text);
        }
    }
    let description = description.ok_or(FmuError::NoDescription)?;
    Ok(Unpacked { dir, description })
}

/// The platform directory of the binaries, as the standard names it for
/// this machine: FMI 2 `linux64`, `win64`, `darwin64`; FMI 3
/// `x86_64-linux`, `aarch64-darwin`, ….
pub fn platform_dir(version: crate::description::Version) -> Option<String> {
    use std::env::consts::{ARCH, OS};
    match version {
        crate::description::Version::Fmi2 => match (OS, ARCH) {
            ("linux", "x86_64") => Some("linux64".into()),
            ("linux", "x86") => Some("linux32".into()),
            ("windows", "x86_64") => Some("win64".into()),
            ("windows", "x86") => Some("win32".into()),
            ("macos", _) => Some("darwin64".into()),
            _ => None,
        },
        crate::description::Version::Fmi3 => {
            let os = match OS {
                "linux" => "linux",
                "windows" => "windows",
                "macos" => "darwin",
                _ => return None,
            };
            Some(format!("{ARCH}-{os}"))
        }
    }
}

/// The shared library's file name for `identifier` on this platform (the
/// standard's: no `lib` prefix).
pub fn library_name(identifier: &str) -> String {
    format!("{identifier}{}", std::env::consts::DLL_SUFFIX)
}
