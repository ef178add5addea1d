//! Keeps freed memory in the process for reuse, for the DPL's training, evaluation,
//! benchmarks and node.
//!
//! glibc's malloc serves a large request (above 128 KB, a threshold it raises up to 32 MB)
//! with fresh pages from `mmap` and gives freed memory at the top of its heap back to the
//! kernel. candle allocates a new buffer for every tensor, so a training step or an encoder
//! pass that allocates and frees the same sizes again and again pays a page fault per 4 KB
//! page and the kernel's zeroing every time. Measured on this project's machine (one thread,
//! busy): the paper-size encoder over 15 windows took 8.4 ms of CPU time per pass by default
//! and 5.3 ms with this setting; a default-size training step ~15 % less.

use std::sync::OnceLock;

/// Makes malloc serve every size from its heap (`M_MMAP_MAX` = 0) and keep freed memory
/// (`M_TRIM_THRESHOLD` = 2 GB) from then on, for the whole process; a no-op except on
/// Linux with glibc. Returns whether the setting is in force.
pub fn keep_freed_memory() -> bool {
    static APPLIED: OnceLock<bool> = OnceLock::new();
    *APPLIED.get_or_init(|| {
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        // SAFETY: mallopt only changes malloc's tuning parameters.
        unsafe {
            libc::mallopt(libc::M_MMAP_MAX, 0) == 1 && libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX) == 1
        }
        #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
        false
    })
}

#[cfg(test)]
mod tests {
    #[test]
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn applies_on_glibc_and_allocations_still_work() {
        assert!(super::keep_freed_memory());
        assert!(super::keep_freed_memory(), "a second call reports the same");
        let mut big = vec![0.0f32; 20 << 20]; // 80 MB: from the heap now, not from mmap
        big[(20 << 20) - 1] = 2.0;
        assert_eq!((big[0], big[10 << 20], big[(20 << 20) - 1]), (0.0, 0.0, 2.0));
    }
}
