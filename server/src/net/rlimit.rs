//! The descriptor limit: raised from the soft to the hard limit at start,
//! and the connection cap kept below it with room for the database, the
//! listeners and the logs.

/// Descriptors kept free of connections.
const RESERVE: u64 = 128;

/// Raise the soft `RLIMIT_NOFILE` to the hard one; returns the limit now in force.
#[cfg(unix)]
pub fn raise_nofile() -> Option<u64> {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit/setrlimit only read and write the struct we pass.
    unsafe {
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) != 0 {
            return None;
        }
        if lim.rlim_cur < lim.rlim_max {
            let raised = libc::rlimit {
                rlim_cur: lim.rlim_max,
                rlim_max: lim.rlim_max,
            };
            if libc::setrlimit(libc::RLIMIT_NOFILE, &raised) == 0 {
                lim.rlim_cur = lim.rlim_max;
            }
        }
    }
    #[allow(clippy::unnecessary_cast)] // rlim_t is not u64 on every unix
    Some(lim.rlim_cur as u64)
}

#[cfg(not(unix))]
pub fn raise_nofile() -> Option<u64> {
    None
}

/// The connection cap that fits under `nofile` descriptors.
pub fn connection_cap(wanted: usize, nofile: Option<u64>) -> usize {
    match nofile {
        Some(n) => wanted.min(n.saturating_sub(RESERVE).max(16) as usize),
        None => wanted,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cap_stays_below_the_descriptor_limit() {
        assert_eq!(connection_cap(4096, Some(1024)), 896);
        assert_eq!(connection_cap(200, Some(1024)), 200);
        assert_eq!(connection_cap(200, None), 200);
        assert!(raise_nofile().is_some_and(|n| n > 0));
    }
}
