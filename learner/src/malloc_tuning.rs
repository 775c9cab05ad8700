//! Keeps freed activation buffers in the process.
//!
//! libtorch on the CPU frees and reallocates the same activation and gradient buffers on
//! every update. glibc's malloc hands blocks of 128 KiB and more back to the kernel
//! (mmap/munmap, and trimming the heap's top once 128 KiB are free), so each update
//! page-faulted them in again: 12 % of a 2×256 update's time went to the kernel. Raising
//! both thresholds keeps them; the learner's working set is a few tens of MB.

/// Largest mmap threshold glibc accepts on 64-bit (half its 64 MiB heap size).
const MMAP_THRESHOLD: i32 = 32 << 20;
/// Free memory at the heap's top that glibc may keep before trimming.
const TRIM_THRESHOLD: i32 = 1 << 30;

/// Raises glibc's mmap and trim thresholds, once per process (a no-op elsewhere).
pub fn keep_freed_buffers() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        // SAFETY: mallopt only changes allocator parameters; both values are in range.
        unsafe {
            if libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD) != 1
                || libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD) != 1
            {
                tracing::warn!("mallopt refused the learner's allocator thresholds");
            }
        }
    });
}
