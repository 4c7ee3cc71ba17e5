//! Keeps glibc's malloc from handing the networks' large tensors back to the kernel.
//!
//! Every training step and every batch of inference allocates and frees tensors of 1–32 MiB
//! (a `small` body network's heatmaps at batch 16 are 31.5 MiB). glibc serves such blocks with
//! `mmap` until a free raises its threshold, and trims the heap's top whenever more than twice
//! that threshold lies free; either way the next step's tensors come back as fresh pages the
//! kernel must fault in and zero. Measured on the 2-core development machine (2026-12-23,
//! `train body --preset plain-vit --batch 16`, two threads, seconds per step over steps 5–30):
//! 2.36–2.84 with glibc's defaults (five runs), 2.01–2.27 with a fixed 32 MiB mmap threshold
//! and a 1 GiB trim threshold (five runs; paired runs 8–24 % faster), the kernel's share of the
//! process's time 13.0–13.6 % → 2.1–2.4 %, minor page faults 3.9 → 0.32 million, the peak
//! resident memory the same (about 1 GiB). The demo: 28.8–30.1 → 26.8–28.0 s, its peak memory
//! 416–445 → 496–520 MiB, since freed memory now stays with the process until it exits.
//! Also measured, and not worth a C dependency or a re-exec: glibc's transparent huge pages on
//! top (`GLIBC_TUNABLES=glibc.malloc.hugetlb=1`, which no `mallopt` sets) 1.86–2.21 (four
//! runs), mimalloc 2.23 and with large OS pages 1.94–2.27 (three runs), jemalloc 4.23 and with
//! transparent huge pages 2.51. glibc's defaults, the thresholds, the huge pages and mimalloc
//! (eight of those runs) trained to the same loss, to every digit, over the 30 steps of one
//! seed: where memory comes from changes no number.

/// Blocks at least this large are still served by `mmap`: glibc's own ceiling for its moving
/// threshold on 64-bit targets, and above the largest tensor of the shipped networks at batch 16.
pub const MMAP_THRESHOLD_BYTES: i32 = 32 << 20;

/// Free memory at the heap's top above which glibc returns it to the kernel.
pub const TRIM_THRESHOLD_BYTES: i32 = 1 << 30;

/// Whether the user set glibc's malloc parameters themselves (`GLIBC_TUNABLES` naming
/// `glibc.malloc.*`, or the older `MALLOC_*_` variables); theirs are then left alone.
pub fn user_chose(vars: impl IntoIterator<Item = (String, String)>) -> bool {
    vars.into_iter().any(|(name, value)| {
        (name == "GLIBC_TUNABLES" && value.contains("glibc.malloc."))
            || (name.starts_with("MALLOC_") && name.ends_with('_'))
    })
}

/// Sets the thresholds above unless the user chose their own; a no-op off glibc.
pub fn keep_large_blocks() {
    if user_chose(std::env::vars_os().filter_map(|(name, value)| {
        Some((
            name.into_string().ok()?,
            value.into_string().unwrap_or_default(),
        ))
    })) {
        tracing::debug!("malloc parameters left as the environment sets them");
        return;
    }
    set_thresholds();
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn set_thresholds() {
    // SAFETY: mallopt only sets allocator parameters; it is called before any other thread
    // exists, and glibc serialises it against allocation in any case.
    let set = unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1
            && libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES) == 1
    };
    if !set {
        tracing::debug!("glibc refused the malloc thresholds; its defaults stay");
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn set_thresholds() {}

#[cfg(test)]
mod tests {
    use super::*;

    fn vars(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
        pairs
            .iter()
            .map(|(n, v)| (n.to_string(), v.to_string()))
            .collect()
    }

    #[test]
    fn users_malloc_settings_win() {
        assert!(user_chose(vars(&[(
            "GLIBC_TUNABLES",
            "glibc.malloc.hugetlb=1"
        )])));
        assert!(user_chose(vars(&[
            ("MALLOC_ARENA_MAX", "x"),
            ("MALLOC_TRIM_THRESHOLD_", "0")
        ])));
        assert!(!user_chose(vars(&[(
            "GLIBC_TUNABLES",
            "glibc.rtld.optional_static_tls=4096"
        )])));
        assert!(!user_chose(vars(&[
            ("MALLOC_ARENA_MAX", "2"),
            ("PATH", "/bin")
        ])));
        assert!(!user_chose(Vec::new()));
    }

    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    #[test]
    fn glibc_accepts_the_thresholds() {
        // mallopt returns 1 on success and 0 for a value it refuses (older glibc versions refuse
        // an mmap threshold above 32 MiB).
        let accepted = unsafe {
            (
                libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES),
                libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES),
            )
        };
        assert_eq!(accepted, (1, 1));
    }
}
