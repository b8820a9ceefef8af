//! Writing session files so that a crash (`kill -9`) or a power cut never
//! leaves a half-written file under a valid name: a file is written to
//! `<name>.partial`, flushed to stable storage, renamed, and its directory
//! flushed too (a rename lives in the directory, so without that a power
//! cut can undo it while later writes that depend on it survive). An append
//! to a line-oriented file (`timestamps.csv`) is whole or nothing: when the
//! write fails part way (a full disk stops it at a page boundary), the file
//! is cut back to its length before the write.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// `path` with `.partial` appended: where [`write_atomically`] stages it.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".partial");
    PathBuf::from(tmp)
}

/// Flush directory `dir` (its entries: creations and renames) to stable
/// storage.
pub fn sync_dir(dir: &Path) -> std::io::Result<()> {
    File::open(dir)?.sync_all()
}

/// The directory holding `path` (`.` for a bare file name).
pub fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Create `path` holding `bytes`: write `path.partial`, flush it to disk
/// when `fsync`, and rename it to `path`. Readers see the old file or the
/// new one, never a part. The rename survives a power cut only once the
/// directory is flushed ([`sync_dir`]; [`write_atomically`] does both).
pub fn write_renamed(path: &Path, bytes: &[u8], fsync: bool) -> std::io::Result<()> {
    let tmp = partial_path(path);
    let mut f = File::create(&tmp)?;
    f.write_all(bytes)?;
    if fsync {
        f.sync_data()?;
    }
    drop(f);
    std::fs::rename(&tmp, path)
}

/// [`write_renamed`], then (when `fsync`) flush the directory so the
/// rename itself survives a power cut.
pub fn write_atomically(path: &Path, bytes: &[u8], fsync: bool) -> std::io::Result<()> {
    write_renamed(path, bytes, fsync)?;
    if fsync {
        sync_dir(parent_dir(path))?;
    }
    Ok(())
}

/// Append `bytes` (whole lines) to `path`, created when missing, through
/// `write` (normally `write_all`; a test double may fail part way), then
/// flush it to disk when `fsync`. Whole or nothing: when `write` fails, the
/// file is cut back to its length before, so a reader never meets a torn
/// line, and the error is returned.
pub fn append_whole(
    path: &Path,
    bytes: &[u8],
    fsync: bool,
    write: impl FnOnce(&mut File, &[u8]) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)?;
    let before = f.metadata()?.len();
    if let Err(e) = write(&mut f, bytes) {
        // Cutting back frees what was written, so it works on a full disk;
        // if even that fails, the reader drops the torn last line.
        if let Err(cut) = f.set_len(before) {
            tracing::error!(
                "{}: cannot cut a torn append back to {before} bytes: {cut}",
                path.display()
            );
        }
        return Err(e);
    }
    if fsync {
        f.sync_data()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_append_leaves_the_file_as_it_was() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        append_whole(&path, b"a,1\n", true, |f, b| f.write_all(b)).unwrap();
        let err = append_whole(&path, b"b,2\nc,3\n", true, |f, b| {
            f.write_all(&b[..5])?;
            Err(std::io::Error::from_raw_os_error(28))
        })
        .unwrap_err();
        assert_eq!(err.raw_os_error(), Some(28));
        assert_eq!(std::fs::read(&path).unwrap(), b"a,1\n", "no torn line");
        append_whole(&path, b"d,4\n", false, |f, b| f.write_all(b)).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"a,1\nd,4\n");
    }

    #[test]
    fn an_atomic_write_replaces_the_file_and_leaves_no_partial() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("session.toml");
        write_atomically(&path, b"one", true).unwrap();
        write_atomically(&path, b"two", true).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"two");
        assert!(!partial_path(&path).exists());
    }
}
