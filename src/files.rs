//! Opening the files a command is given or finds in its folders: regular files only, opened
//! without blocking (a FIFO or a device is refused at once, never waited on or read without
//! end), read up to a stated size, and for gpusweep's own hidden files never through a link.

use std::fs::File;
use std::io::Read;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// Whether a symbolic link at the path itself is followed. A file the user names (a --config)
/// may be a link; a file inside an output or checkpoint folder is gpusweep's own and never is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Links {
    Follow,
    Refuse,
}

fn flags(links: Links) -> i32 {
    // O_NONBLOCK: opening a FIFO for reading returns at once instead of waiting for a writer,
    // and the fstat below refuses it. A regular file ignores the flag.
    libc::O_NONBLOCK
        | match links {
            Links::Follow => 0,
            Links::Refuse => libc::O_NOFOLLOW,
        }
}

fn explain(e: std::io::Error, links: Links) -> std::io::Error {
    if links == Links::Refuse && e.raw_os_error() == Some(libc::ELOOP) {
        return std::io::Error::other("a symbolic link, which gpusweep does not follow here");
    }
    e
}

/// Checks that `f` is a regular file.
fn regular(f: File) -> std::io::Result<File> {
    let t = f.metadata()?.file_type();
    if t.is_file() {
        return Ok(f);
    }
    let what = if t.is_dir() {
        "a folder"
    } else {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            "a FIFO"
        } else if t.is_char_device() || t.is_block_device() {
            "a device"
        } else if t.is_socket() {
            "a socket"
        } else {
            "not a plain file"
        }
    };
    Err(std::io::Error::other(format!("{what}, not a regular file")))
}

/// Opens `path` for reading: a regular file, else an error at once.
pub fn open_regular(path: &Path, links: Links) -> std::io::Result<File> {
    let f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(flags(links))
        .open(path)
        .map_err(|e| explain(e, links))?;
    regular(f)
}

/// Reads the regular file `path` whole, refusing one larger than `limit` bytes (by its size,
/// before reading, and again by what the read returns, for a file that grows meanwhile).
pub fn read_limited(path: &Path, links: Links, limit: u64) -> std::io::Result<Vec<u8>> {
    let f = open_regular(path, links)?;
    let too_large = || std::io::Error::other(format!("larger than {limit} bytes"));
    let len = f.metadata()?.len();
    if len > limit {
        return Err(too_large());
    }
    let mut bytes = Vec::with_capacity(len as usize);
    f.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_large());
    }
    Ok(bytes)
}

/// Reads gpusweep's own file `path` (in an output or checkpoint folder) whole: never through a
/// link, never a FIFO or device, at most `limit` bytes.
pub fn read_own(path: &Path, limit: u64) -> std::io::Result<Vec<u8>> {
    read_limited(path, Links::Refuse, limit)
}

/// Reads at most the first `limit` bytes of the regular file `path` (what is past them is not
/// read: for a file that is only ever small when it is ours).
pub fn read_head(path: &Path, links: Links, limit: u64) -> std::io::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    open_regular(path, links)?
        .take(limit)
        .read_to_end(&mut bytes)?;
    Ok(bytes)
}

/// Opens `path` (created with mode 0666 less the umask if missing) for appending, never through
/// a link, and only when it is a regular file.
pub fn append_own(path: &Path) -> std::io::Result<File> {
    let f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .mode(0o666)
        .custom_flags(flags(Links::Refuse))
        .open(path)
        .map_err(|e| explain(e, Links::Refuse))?;
    regular(f)
}

/// The owner of `path` when it is a symbolic link that another user owns: such a link as an
/// output folder (in a shared, sticky /tmp, say) points a run at whatever its owner chose, and
/// `--force` would clear files there.
pub fn foreign_link(path: &Path) -> Option<u32> {
    use std::os::unix::fs::MetadataExt;
    let m = std::fs::symlink_metadata(path).ok()?;
    // SAFETY: geteuid has no preconditions and cannot fail.
    #[allow(unsafe_code, reason = "the effective uid has no std accessor")]
    let me = unsafe { libc::geteuid() };
    (m.file_type().is_symlink() && m.uid() != me).then_some(m.uid())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_regular_files_are_read_and_links_only_when_followed() {
        // A folder of its own (tempfile is the report layer's crate, not this one's).
        let d = std::env::temp_dir().join(format!("gpusweep-files-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let file = d.join("a.toml");
        std::fs::write(&file, "k = 1\n").unwrap();
        let link = d.join("link");
        std::os::unix::fs::symlink(&file, &link).unwrap();
        assert_eq!(read_limited(&link, Links::Follow, 64).unwrap(), b"k = 1\n");
        let e = read_limited(&link, Links::Refuse, 64).unwrap_err();
        assert!(e.to_string().contains("symbolic link"), "{e}");
        let e = read_limited(&file, Links::Follow, 5).unwrap_err();
        assert!(e.to_string().contains("larger than 5 bytes"), "{e}");
        assert_eq!(read_head(&file, Links::Refuse, 3).unwrap(), b"k =");
        // A FIFO with no writer: refused at once (a blocking open would hang here).
        let fifo = d.join("fifo");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        #[allow(unsafe_code, reason = "mkfifo has no std wrapper")]
        let made = unsafe { libc::mkfifo(c.as_ptr(), 0o600) };
        assert_eq!(made, 0);
        let e = read_limited(&fifo, Links::Follow, 64).unwrap_err();
        assert!(e.to_string().contains("a FIFO"), "{e}");
        let e = append_own(&fifo).unwrap_err();
        assert!(e.to_string().contains("FIFO") || e.raw_os_error() == Some(libc::ENXIO));
        let e = read_limited(Path::new("/dev/zero"), Links::Follow, 64).unwrap_err();
        assert!(e.to_string().contains("a device"), "{e}");
        let e = read_limited(&d, Links::Follow, 64).unwrap_err();
        assert!(e.to_string().contains("a folder"), "{e}");
        let e = append_own(&link).unwrap_err();
        assert!(e.to_string().contains("symbolic link"), "{e}");
        assert_eq!(
            std::fs::read(&file).unwrap(),
            b"k = 1\n",
            "the target is untouched"
        );
        std::fs::remove_dir_all(&d).unwrap();
    }
}
