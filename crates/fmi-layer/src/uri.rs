//! `fmuResourceLocation` → path. Masters spell the same directory in several ways
//! (`file:///p`, `file:/p`, `file:////p`, `file://localhost/p`, percent-escapes, and some
//! pass a bare path); all are accepted. The FMU ships no resources today, but a location
//! that cannot be read is reported (as a warning) instead of being silently misread.

use std::path::PathBuf;

/// Decodes `%XX` escapes; a `%` not followed by two hex digits is an error.
fn percent_decode(s: &str) -> Result<Vec<u8>, String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("invalid percent-escape at byte {i} of `{s}`"))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    Ok(out)
}

/// The directory named by a resource location as the master passed it (bytes of a C
/// string). A URI is ASCII; a bare path might not be, but one that is not UTF-8 cannot be
/// read unambiguously (the master's encoding is unknown), and replacing its bytes would
/// name another directory: it is refused, naming the first bad byte.
pub(crate) fn resource_path_bytes(location: &[u8]) -> Result<PathBuf, String> {
    let text = std::str::from_utf8(location).map_err(|e| {
        let at = e.valid_up_to();
        format!(
            "resource location `{}` is not valid UTF-8 (byte {:#04X} at offset {at}); a file URI spells such bytes as percent-escapes (%{:02X})",
            location.escape_ascii(),
            location[at],
            location[at]
        )
    })?;
    resource_path(text)
}

/// The directory named by a resource location.
pub(crate) fn resource_path(location: &str) -> Result<PathBuf, String> {
    let lower = location.to_ascii_lowercase();
    let rest = if lower.starts_with("file:") {
        &location[5..]
    } else if location.starts_with('/') {
        // A bare absolute path: not a URI, but unambiguous.
        location
    } else {
        return Err(format!(
            "resource location `{location}` is not a file URI (file:///path)"
        ));
    };
    let path_part = if let Some(after) = rest.strip_prefix("//") {
        // Authority form: `file://host/path`. Only an empty host or localhost names this
        // machine; `file:////p` has an empty authority followed by `//p`.
        let (host, path) = match after.find('/') {
            Some(k) => (&after[..k], &after[k..]),
            None => (after, ""),
        };
        if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
            return Err(format!(
                "resource location `{location}` names the remote host `{host}`"
            ));
        }
        path
    } else {
        rest
    };
    // Drop a query or fragment, which a file path cannot contain unescaped.
    let path_part = path_part.split(['?', '#']).next().unwrap_or(path_part);
    let bytes = percent_decode(path_part)?;
    if bytes.first() != Some(&b'/') {
        return Err(format!(
            "resource location `{location}` does not hold an absolute path"
        ));
    }
    // POSIX: repeated leading slashes name the root (`file:////p` → /p).
    let start = bytes.iter().take_while(|&&c| c == b'/').count() - 1;
    let bytes = bytes[start..].to_vec();
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStringExt;
        Ok(PathBuf::from(std::ffi::OsString::from_vec(bytes)))
    }
    #[cfg(not(unix))]
    {
        String::from_utf8(bytes)
            .map(PathBuf::from)
            .map_err(|_| format!("resource location `{location}` is not valid UTF-8"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_valid_spelling_gives_the_same_directory() {
        let want = PathBuf::from("/tmp/fmu dir/resources");
        for loc in [
            "file:///tmp/fmu%20dir/resources",
            "file:/tmp/fmu%20dir/resources",
            "file:////tmp/fmu%20dir/resources",
            "file://localhost/tmp/fmu%20dir/resources",
            "FILE:///tmp/fmu%20dir/resources",
            "file:///tmp/fmu dir/resources",
            "/tmp/fmu dir/resources",
        ] {
            assert_eq!(resource_path(loc).unwrap(), want, "{loc}");
        }
        assert_eq!(
            resource_path("file:///a%2Fb%25c/").unwrap(),
            PathBuf::from("/a/b%c/")
        );
    }

    #[test]
    fn a_location_that_is_not_utf8_is_refused_naming_the_byte() {
        let err = resource_path_bytes(b"file:///tmp/caf\xe9/resources").unwrap_err();
        assert!(err.contains("not valid UTF-8"), "{err}");
        assert!(err.contains("0xE9 at offset 15"), "{err}");
        assert!(err.contains("%E9"), "{err}");
        // The same directory spelled with a percent-escape is taken byte for byte.
        #[cfg(unix)]
        {
            use std::os::unix::ffi::OsStrExt;
            let p = resource_path_bytes(b"file:///tmp/caf%E9/resources").unwrap();
            assert_eq!(p.as_os_str().as_bytes(), b"/tmp/caf\xe9/resources");
        }
    }

    #[test]
    fn bad_locations_are_errors() {
        for loc in [
            "http://example.org/r",
            "file://otherhost/p",
            "file:///p%zz",
            "file:///p%2",
            "file:relative/p",
            "relative/p",
        ] {
            assert!(resource_path(loc).is_err(), "{loc}");
        }
    }
}
