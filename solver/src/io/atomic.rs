//! Atomic file replacement: the new content goes to a temporary file beside the
//! target, is synced, and is renamed over the target only once complete. A reader
//! sees the old file or the new one, never half of one; a failure (or a dropped,
//! uncommitted [`AtomicFile`]) leaves the old file, or none, and no temporary file.
//!
//! A process killed outright (SIGKILL, power loss) cannot remove its temporary
//! file: one `.armsim-<name>.tmp-<pid>-XXXXXX` may be left beside the target, never
//! under the target's name. The next run into that folder removes it
//! ([`remove_stale_temporaries`]): the pid in the name says whether its writer is
//! still alive, so a concurrent writer's file is left alone.

use std::io::{self, Write};
use std::path::{Path, PathBuf};

use tempfile::NamedTempFile;

/// What separates a temporary file's target name from the writer's pid.
const TEMP_MARK: &str = ".tmp-";

/// A file could not be written; `path` is the target (the temporary file's name
/// is an implementation detail).
#[derive(Debug, thiserror::Error)]
#[error("{}: {source}", path.display())]
pub struct WriteError {
    pub path: PathBuf,
    #[source]
    pub source: io::Error,
}

impl WriteError {
    fn at(path: &Path) -> impl FnOnce(io::Error) -> WriteError + '_ {
        move |source| WriteError {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// A file being written in place of `target`. Write to it, then [`commit`]; if it
/// is dropped without a commit (an error on the way, a panic), the temporary file
/// is removed and the target is untouched.
///
/// Unbuffered: wrap it (or let the CSV writer, which buffers, write to it) when
/// writing in small pieces.
///
/// [`commit`]: AtomicFile::commit
#[derive(Debug)]
pub struct AtomicFile {
    target: PathBuf,
    temp: NamedTempFile,
}

impl AtomicFile {
    /// Creates the temporary file `.armsim-<name>.tmp-<pid>-XXXXXX` in the target's
    /// folder (the same file system, so the rename is atomic; the name says who left
    /// it should the process be killed, and the pid whether that writer is still
    /// running). The folder must exist.
    pub fn create(target: impl AsRef<Path>) -> Result<AtomicFile, WriteError> {
        let target = target.as_ref();
        let name = target.file_name().ok_or_else(|| WriteError {
            path: target.to_path_buf(),
            source: io::Error::new(io::ErrorKind::InvalidInput, "not a file path"),
        })?;
        let folder = target
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let prefix = format!(
            ".armsim-{}{TEMP_MARK}{}-",
            name.to_string_lossy(),
            std::process::id()
        );
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix);
        // What `File::create` gives (0o666 less the umask): tempfile's default,
        // 0o600, would make results unreadable to everyone but their owner.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(std::fs::Permissions::from_mode(0o666));
        }
        let temp = builder
            .tempfile_in(folder)
            .map_err(WriteError::at(target))?;
        Ok(AtomicFile {
            target: target.to_path_buf(),
            temp,
        })
    }

    /// The file this one will replace.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Syncs the content to disk and renames the temporary file over the target.
    pub fn commit(self) -> Result<(), WriteError> {
        let at_target = || WriteError::at(&self.target);
        self.temp.as_file().sync_all().map_err(at_target())?;
        // On failure the temporary file comes back inside the error and is
        // removed when that is dropped.
        self.temp
            .persist(&self.target)
            .map_err(|e| WriteError::at(&self.target)(e.error))?;
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.temp.write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.temp.write_all(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.temp.flush()
    }
}

/// Writes `bytes` to `path` atomically (see the module doc). The folder must exist.
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<(), WriteError> {
    let mut file = AtomicFile::create(path)?;
    file.write_all(bytes)
        .map_err(WriteError::at(&file.target))?;
    file.commit()
}

/// The pid of the process that wrote the temporary file `name`, if `name` is one
/// of ours (`.armsim-<target>.tmp-<pid>-XXXXXX`); `Some(None)` for one of ours
/// without a pid (written before the pid was part of the name).
fn temporary_owner(name: &str) -> Option<Option<u32>> {
    let rest = name.strip_prefix(".armsim-")?;
    // The last mark: the target's own name may contain `.tmp-` too.
    let at = rest.rfind(TEMP_MARK)?;
    let tail = &rest[at + TEMP_MARK.len()..];
    Some(tail.split_once('-').and_then(|(pid, _)| pid.parse().ok()))
}

/// Whether process `pid` exists (signal 0 checks without sending anything). Where
/// that cannot be asked, every writer counts as alive, so nothing is removed.
fn process_alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        let Ok(pid) = libc::pid_t::try_from(pid) else {
            return false;
        };
        // SAFETY: kill with signal 0 only checks that `pid` exists and may be
        // signalled; it has no other effect.
        if unsafe { libc::kill(pid, 0) } == 0 {
            return true;
        }
        // EPERM: it exists but belongs to someone else.
        io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// Removes the temporary files of writers that are gone (killed before their
/// commit) from `folder`; returns how many. A missing folder has none. Temporary
/// files of running processes, this one included, and every other file are left.
pub fn remove_stale_temporaries(folder: impl AsRef<Path>) -> Result<usize, WriteError> {
    let folder = folder.as_ref();
    let entries = match std::fs::read_dir(folder) {
        Ok(e) => e,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(WriteError::at(folder)(e)),
    };
    let mut removed = 0;
    for entry in entries {
        let entry = entry.map_err(WriteError::at(folder))?;
        let name = entry.file_name();
        let Some(owner) = temporary_owner(&name.to_string_lossy()) else {
            continue;
        };
        if owner.is_some_and(process_alive) {
            continue;
        }
        let path = entry.path();
        match std::fs::remove_file(&path) {
            Ok(()) => removed += 1,
            // Another process cleaning the same folder got there first.
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            Err(e) => return Err(WriteError::at(&path)(e)),
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    fn leftovers(dir: &Path) -> Vec<std::ffi::OsString> {
        fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .filter(|n| n.to_string_lossy().contains(".tmp-"))
            .collect()
    }

    #[test]
    fn atomic_write_replaces_whole_files_and_leaves_nothing_on_error() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("summary.json");
        write_atomic(&p, b"first").unwrap();
        write_atomic(&p, b"second, longer").unwrap();
        assert_eq!(fs::read_to_string(&p).unwrap(), "second, longer");
        // The rename target is a directory: the write fails and the temporary
        // file is removed.
        let blocked = d.path().join("blocked");
        fs::create_dir_all(blocked.join("inner")).unwrap();
        assert!(write_atomic(&blocked, b"x").is_err());
        assert!(leftovers(d.path()).is_empty(), "{:?}", leftovers(d.path()));
        // A missing directory is an error naming the path.
        let e = write_atomic(d.path().join("no/such/dir/x.json"), b"x").unwrap_err();
        assert!(e.to_string().contains("no/such/dir"), "{e}");
    }

    #[test]
    fn an_uncommitted_file_leaves_the_old_content_and_no_temporary_file() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("out.csv");
        write_atomic(&p, b"old").unwrap();
        let mut f = AtomicFile::create(&p).unwrap();
        f.write_all(b"new, half written").unwrap();
        // Before the commit the target still holds the old content, and the
        // temporary file is beside it under a name that says who wrote it.
        assert_eq!(fs::read_to_string(&p).unwrap(), "old");
        let names: Vec<String> = leftovers(d.path())
            .iter()
            .map(|n| n.to_string_lossy().into_owned())
            .collect();
        assert_eq!(names.len(), 1);
        assert!(names[0].starts_with(".armsim-out.csv.tmp-"), "{names:?}");
        drop(f);
        assert_eq!(fs::read_to_string(&p).unwrap(), "old");
        assert!(leftovers(d.path()).is_empty());
    }

    #[test]
    fn a_path_without_a_file_name_is_refused() {
        let e = write_atomic("/", b"x").unwrap_err();
        assert_eq!(e.source.kind(), io::ErrorKind::InvalidInput);
        assert!(e.to_string().contains("not a file path"), "{e}");
    }

    #[test]
    fn temporary_names_give_their_writer() {
        assert_eq!(
            temporary_owner(".armsim-summary.json.tmp-4242-aB3xYz"),
            Some(Some(4242))
        );
        // A target whose own name holds the mark: the last one counts.
        assert_eq!(
            temporary_owner(".armsim-a.tmp-b.csv.tmp-17-Qw12er"),
            Some(Some(17))
        );
        assert_eq!(temporary_owner(".armsim-old.csv.tmp-Qw12er"), Some(None));
        assert_eq!(temporary_owner("summary.json"), None);
        assert_eq!(temporary_owner(".plot.tmp-1-2.png"), None);
    }

    #[cfg(unix)]
    #[test]
    fn stale_temporaries_go_and_live_writers_and_results_stay() {
        let d = tempfile::tempdir().unwrap();
        // A pid that is gone: a child that has been waited for (its pid is free
        // until the system reuses it, which a test this short does not see).
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let stale = format!(".armsim-plot.png.tmp-{dead}-AbC123");
        let legacy = ".armsim-timeseries.csv.tmp-XyZ789";
        let mine = format!(".armsim-summary.json.tmp-{}-Def456", std::process::id());
        for name in [stale.as_str(), legacy, mine.as_str(), "summary.json"] {
            fs::write(d.path().join(name), b"x").unwrap();
        }
        // This process's own live file, made the ordinary way.
        let live = AtomicFile::create(d.path().join("report.md")).unwrap();
        assert_eq!(remove_stale_temporaries(d.path()).unwrap(), 2);
        let mut left: Vec<String> = fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left.len(), 3, "{left:?}");
        assert!(left.contains(&mine) && left.contains(&"summary.json".to_string()));
        assert!(left.iter().any(|n| n.starts_with(".armsim-report.md.tmp-")));
        live.commit().unwrap();
        assert_eq!(remove_stale_temporaries(d.path().join("none")).unwrap(), 0);
    }

    #[cfg(unix)]
    #[test]
    fn files_get_the_permissions_of_file_create() {
        use std::os::unix::fs::PermissionsExt;
        let d = tempfile::tempdir().unwrap();
        let ours = d.path().join("atomic");
        let plain = d.path().join("plain");
        write_atomic(&ours, b"x").unwrap();
        fs::write(&plain, b"x").unwrap();
        let mode = |p: &Path| fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&ours), mode(&plain));
    }
}
