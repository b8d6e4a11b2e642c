//! Output files that only appear under their final name once complete.
//!
//! A [`PendingFile`] is written as `.<file name>.partial-XXXXXX` in the folder of the final path
//! and renamed onto the final path by [`PendingFile::commit`]. If it is dropped without a commit
//! (an error, a panic, a Ctrl-C that the caller turns into an early return) the temporary file is
//! removed; if the process is killed, only the `.partial-` file is left behind, never a file that
//! looks complete. The final file gets the permissions of an ordinary new file.

use std::ffi::OsString;
use std::fs::File;
use std::io::{self, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use tempfile::NamedTempFile;

use super::OutputError;

/// A file being written, committed atomically to its final path.
///
/// It implements [`Write`] and [`Seek`] (unbuffered, straight to the file), so it can be given
/// directly to [`McapRunWriter`](super::McapRunWriter) (whose chunks are written in large
/// pieces) or, inside a [`std::io::BufWriter`], to anything that writes small pieces.
#[derive(Debug)]
pub struct PendingFile {
    temp: NamedTempFile,
    final_path: PathBuf,
}

impl PendingFile {
    /// Creates the temporary file `.<file name>.partial-XXXXXX` beside `final_path`. The final
    /// path is not touched until [`commit`](Self::commit).
    pub fn create(final_path: &Path) -> Result<Self, OutputError> {
        let file_name = final_path.file_name().ok_or_else(|| OutputError::File {
            path: final_path.to_path_buf(),
            source: io::Error::new(io::ErrorKind::InvalidInput, "not a file path"),
        })?;
        let dir = match final_path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let mut prefix = OsString::from(".");
        prefix.push(file_name);
        prefix.push(".partial-");
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).rand_bytes(6);
        // The permissions of an ordinary new file (0666 less the umask), not tempfile's 0600.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(std::fs::Permissions::from_mode(0o666));
        }
        let temp = builder
            .tempfile_in(dir)
            .map_err(|source| OutputError::File {
                path: dir.join(&prefix),
                source,
            })?;
        Ok(Self {
            temp,
            final_path: final_path.to_path_buf(),
        })
    }

    /// The temporary file, to write to.
    pub fn file(&mut self) -> &mut File {
        self.temp.as_file_mut()
    }

    /// Where the file is being written now.
    pub fn temp_path(&self) -> &Path {
        self.temp.path()
    }

    /// Where the file will be after [`commit`](Self::commit).
    pub fn final_path(&self) -> &Path {
        &self.final_path
    }

    /// Flushes and syncs the file, renames it onto the final path (atomically replacing any
    /// existing file) and syncs the folder so that the rename is durable.
    pub fn commit(mut self) -> Result<(), OutputError> {
        let temp_path = self.temp.path().to_path_buf();
        let in_temp = |source| OutputError::File {
            path: temp_path.clone(),
            source,
        };
        self.temp.as_file_mut().flush().map_err(in_temp)?;
        self.temp.as_file().sync_all().map_err(in_temp)?;
        let final_path = self.final_path;
        // On failure the PersistError hands the temporary file back; dropping it removes it.
        self.temp
            .persist(&final_path)
            .map_err(|e| OutputError::File {
                path: final_path.clone(),
                source: e.error,
            })?;
        sync_parent(&final_path)
    }
}

/// Syncs the folder holding `path`, making a rename into it durable.
#[cfg(unix)]
fn sync_parent(path: &Path) -> Result<(), OutputError> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|source| OutputError::File {
            path: dir.to_path_buf(),
            source,
        })
}

/// Folders cannot be synced here; the rename is as durable as the platform makes it.
#[cfg(not(unix))]
fn sync_parent(_path: &Path) -> Result<(), OutputError> {
    Ok(())
}

impl Write for PendingFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.temp.as_file_mut().write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.temp.as_file_mut().write_all(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.temp.as_file_mut().flush()
    }
}

impl Seek for PendingFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.temp.as_file_mut().seek(pos)
    }

    fn stream_position(&mut self) -> io::Result<u64> {
        self.temp.as_file_mut().stream_position()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_pending_temp_name_is_hidden_partial() {
        let dir = tempfile::tempdir().unwrap();
        let p = PendingFile::create(&dir.path().join("run.mcap")).unwrap();
        let name = p
            .temp_path()
            .file_name()
            .unwrap()
            .to_str()
            .unwrap()
            .to_string();
        assert!(name.starts_with(".run.mcap.partial-"), "{name}");
        assert_eq!(name.len(), ".run.mcap.partial-".len() + 6);
        assert_eq!(p.temp_path().parent(), Some(dir.path()));
    }

    #[cfg(unix)]
    #[test]
    fn output_pending_file_has_ordinary_permissions() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let ordinary = dir.path().join("ordinary");
        File::create(&ordinary).unwrap();
        let path = dir.path().join("run.mcap");
        PendingFile::create(&path).unwrap().commit().unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&path), mode(&ordinary));
    }

    #[test]
    fn output_pending_error_names_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("no-such-folder").join("run.csv");
        let e = PendingFile::create(&missing).unwrap_err().to_string();
        assert!(e.contains("no-such-folder"), "{e}");
    }
}
