//! Opening the files vge reads, whatever a path points at: only regular files are opened (a
//! FIFO would block the open or the read forever, a device such as `/dev/zero` never ends), and
//! whole-file reads are bounded by what the caller can need. Every reader goes through here.

use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

/// Text files vge reads whole (transfer functions, scenes, sessions, configs): at most this many
/// bytes.
pub const MAX_TEXT_BYTES: u64 = 64 << 20;

/// What a path that is not a regular file is, for the message.
fn what(m: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = m.file_type();
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if m.is_dir() {
        "a folder"
    } else {
        "not a regular file"
    }
}

fn not_regular(m: &std::fs::Metadata) -> io::Error {
    io::Error::new(
        io::ErrorKind::InvalidInput,
        format!("{}: vge reads regular files only", what(m)),
    )
}

/// Opens `path` for reading when it is a regular file (symbolic links followed), else an error
/// saying what it is, without opening it (opening a FIFO blocks until a writer comes).
pub fn open_regular(path: &Path) -> io::Result<File> {
    let m = std::fs::metadata(path)?;
    if !m.is_file() {
        return Err(not_regular(&m));
    }
    let f = File::open(path)?;
    // The path may have been swapped between the check and the open: the handle decides.
    let m = f.metadata()?;
    if !m.is_file() {
        return Err(not_regular(&m));
    }
    Ok(f)
}

/// The whole of regular file `path`, refused when it holds more than `limit` bytes (checked
/// from its size before reading, and while reading, in case it grows).
pub fn read_regular(path: &Path, limit: u64) -> io::Result<Vec<u8>> {
    let f = open_regular(path)?;
    let len = f.metadata()?.len();
    if len > limit {
        return Err(too_big(len, limit));
    }
    let mut out = Vec::with_capacity(len as usize);
    f.take(limit + 1).read_to_end(&mut out)?;
    if out.len() as u64 > limit {
        return Err(too_big(out.len() as u64, limit));
    }
    Ok(out)
}

/// [`read_regular`] as UTF-8 text, at most [`MAX_TEXT_BYTES`].
pub fn read_text(path: &Path) -> io::Result<String> {
    let b = read_regular(path, MAX_TEXT_BYTES)?;
    String::from_utf8(b).map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))
}

fn too_big(len: u64, limit: u64) -> io::Error {
    io::Error::new(
        io::ErrorKind::InvalidData,
        format!("{len} bytes, more than the {limit} this file can need"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_regular_files_open_and_reads_are_bounded() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.txt");
        std::fs::write(&p, "hello").unwrap();
        assert_eq!(read_text(&p).unwrap(), "hello");
        assert!(
            read_regular(&p, 4)
                .unwrap_err()
                .to_string()
                .contains("more than the 4")
        );
        let e = open_regular(d.path()).unwrap_err().to_string();
        assert!(e.contains("a folder"), "{e}");
        #[cfg(unix)]
        {
            let e = open_regular(Path::new("/dev/zero"))
                .unwrap_err()
                .to_string();
            assert!(e.contains("a device"), "{e}");
            let link = d.path().join("zero.vsm");
            std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
            let e = read_regular(&link, 1 << 20).unwrap_err().to_string();
            assert!(e.contains("a device"), "{e}");
            let fifo = d.path().join("f.nrrd");
            let ok = std::process::Command::new("mkfifo").arg(&fifo).status();
            if ok.is_ok_and(|s| s.success()) {
                // Returns at once: the FIFO is never opened.
                let e = open_regular(&fifo).unwrap_err().to_string();
                assert!(e.contains("a FIFO"), "{e}");
            }
        }
    }
}
