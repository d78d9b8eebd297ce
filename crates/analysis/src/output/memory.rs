//! Memory bounds for the size options of a run, checked before anything is allocated: a
//! run that cannot fit is refused with the options that make it large, instead of being
//! killed by the kernel after minutes (`bifurcation --speeds 1000000000` asked for 24 GB).

use std::fmt::Write as _;

/// One term of an estimate: what is stored, the options it grows with, bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct MemoryItem {
    pub what: String,
    pub options: &'static str,
    pub bytes: f64,
}

/// An estimate of the memory a run holds at its peak, as a sum of terms. Counts are
/// `f64` so that absurd options (1e300 s) give a huge estimate, not an overflow.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MemoryEstimate {
    pub items: Vec<MemoryItem>,
}

impl MemoryEstimate {
    pub fn add(&mut self, what: impl Into<String>, options: &'static str, bytes: f64) {
        self.items.push(MemoryItem {
            what: what.into(),
            options,
            bytes: bytes.max(0.0),
        });
    }

    pub fn total(&self) -> f64 {
        self.items.iter().map(|i| i.bytes).sum()
    }

    /// `Err` with a message naming the total, the limit and every term (largest first,
    /// with its options) when the total exceeds `limit`.
    pub fn check(&self, what: &str, limit: &MemoryLimit) -> Result<(), String> {
        let total = self.total();
        if total <= limit.bytes {
            return Ok(());
        }
        let mut items: Vec<&MemoryItem> = self.items.iter().filter(|i| i.bytes > 0.0).collect();
        items.sort_by(|a, b| b.bytes.total_cmp(&a.bytes));
        let mut msg = format!(
            "{what} would need about {} of memory, more than the limit of {} ({}):",
            bytes_text(total),
            bytes_text(limit.bytes),
            limit.source
        );
        for (k, i) in items.iter().enumerate() {
            let sep = if k == 0 { " " } else { "; " };
            let _ = write!(
                msg,
                "{sep}{} {} ({})",
                i.what,
                bytes_text(i.bytes),
                i.options
            );
        }
        if let Some(top) = items.first() {
            let _ = write!(msg, "; the largest term is set by {}", top.options);
        }
        Err(msg)
    }
}

/// `1.5 GB`, `12 MB`, `980 B` (decimal units, 3 significant digits).
pub(crate) fn bytes_text(b: f64) -> String {
    const UNITS: [&str; 7] = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    if !b.is_finite() {
        return "an unbounded amount".into();
    }
    let mut v = b;
    let mut u = 0;
    while v >= 1000.0 && u + 1 < UNITS.len() {
        v /= 1000.0;
        u += 1;
    }
    if u + 1 == UNITS.len() && v >= 1000.0 {
        return format!("{b:.2e} B");
    }
    let digits = if v >= 100.0 || u == 0 {
        0
    } else if v >= 10.0 {
        1
    } else {
        2
    };
    format!("{v:.digits$} {}", UNITS[u])
}

/// The most a run may hold, and where the number comes from.
#[derive(Debug, Clone, PartialEq)]
pub struct MemoryLimit {
    pub bytes: f64,
    pub source: String,
}

/// Used when the physical memory cannot be read (not Linux): a size every machine that
/// runs these sweeps has.
pub(crate) const FALLBACK_LIMIT: f64 = 4e9;

impl MemoryLimit {
    /// Half of the physical memory (`MemTotal` of /proc/meminfo), else 4 GB. Half, not
    /// all: the rest is needed by the operating system, the page cache of the output being
    /// written (tens of MB per simulated second) and whatever else runs; a run that
    /// needs more would swap or be killed. MemTotal rather than MemAvailable so that the
    /// same command is accepted or refused the same way every time on one machine.
    pub fn half_of_physical() -> MemoryLimit {
        match physical_memory() {
            Some(total) => MemoryLimit {
                bytes: total / 2.0,
                source: format!(
                    "half of the {} physical memory in /proc/meminfo",
                    bytes_text(total)
                ),
            },
            None => MemoryLimit {
                bytes: FALLBACK_LIMIT,
                source: "the physical memory could not be read".into(),
            },
        }
    }
}

/// `MemTotal` from /proc/meminfo (bytes).
pub(crate) fn physical_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    parse_mem_total(&text)
}

fn parse_mem_total(meminfo: &str) -> Option<f64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemTotal:"))?;
    let mut parts = line["MemTotal:".len()..].split_whitespace();
    let value: f64 = parts.next()?.parse().ok()?;
    let scale = match parts.next() {
        Some("kB") => 1024.0,
        None => 1.0,
        Some(_) => return None,
    };
    Some(value * scale).filter(|b| *b > 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mem_total_is_read_in_bytes() {
        let text = "MemTotal:       24683536 kB\nMemFree:         1000 kB\n";
        assert_eq!(parse_mem_total(text), Some(24683536.0 * 1024.0));
        assert_eq!(parse_mem_total("MemFree: 1 kB\n"), None);
        assert_eq!(parse_mem_total("MemTotal: lots\n"), None);
        if std::path::Path::new("/proc/meminfo").exists() {
            let m = physical_memory().unwrap();
            assert!(m > 1e8, "{m}");
            let limit = MemoryLimit::half_of_physical();
            assert_eq!(limit.bytes, m / 2.0);
        }
    }

    #[test]
    fn bytes_are_written_readably() {
        assert_eq!(bytes_text(980.0), "980 B");
        assert_eq!(bytes_text(1.5e9), "1.50 GB");
        assert_eq!(bytes_text(24e9), "24.0 GB");
        assert_eq!(bytes_text(123.4e12), "123 TB");
        assert_eq!(bytes_text(f64::INFINITY), "an unbounded amount");
        assert!(bytes_text(1e30).contains("e30"));
    }

    #[test]
    fn check_names_the_terms_largest_first() {
        let mut e = MemoryEstimate::default();
        e.add("the speed list", "--speeds", 8e9);
        e.add("the figure", "--plot-size", 6.5e6);
        e.add("nothing", "--never", 0.0);
        let limit = MemoryLimit {
            bytes: 4e9,
            source: "test".into(),
        };
        let msg = e.check("the sweep", &limit).unwrap_err();
        assert!(
            msg.starts_with("the sweep would need about 8.01 GB"),
            "{msg}"
        );
        assert!(msg.contains("limit of 4.00 GB (test)"), "{msg}");
        let speeds = msg.find("--speeds").unwrap();
        let plot = msg.find("--plot-size").unwrap();
        assert!(speeds < plot, "{msg}");
        assert!(!msg.contains("--never"), "{msg}");
        assert!(
            msg.ends_with("the largest term is set by --speeds"),
            "{msg}"
        );
        let big = MemoryLimit {
            bytes: 1e10,
            source: "test".into(),
        };
        assert!(e.check("the sweep", &big).is_ok());
    }
}
