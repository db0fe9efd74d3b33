//! The process's heap policy: keep freed memory for reuse instead of handing it back to the
//! kernel.
//!
//! glibc's malloc serves a large block (above 128 KiB, rising with use) by a fresh `mmap`
//! and returns it on `free`, so every image-sized buffer a restorer or a propagation step
//! allocates faults its pages in again, about a microsecond per 4 KiB page: a quarter of a
//! 256 x 256 Richardson-Lucy run was kernel time (`perf stat`: 1.3 M page faults, 1.5 s of
//! 6.2 s). With the thresholds raised, freed blocks stay in the heap and the next buffer of
//! the size reuses their pages. The cost is resident memory: the heap keeps its high-water
//! mark until the process ends, which a batch tool can afford.
//!
//! Called once, first thing, by the binary (and by the benchmarks, which give their Python
//! peer the same policy through the equivalent `GLIBC_TUNABLES`, [`GLIBC_TUNABLES`]). A
//! no-op on other C libraries.

/// The mmap threshold: blocks below it come from the heap (32 MiB, glibc's largest on 64-bit
/// systems: a 2048 x 2048 `f64` image).
pub const MMAP_THRESHOLD: i32 = 32 << 20;
/// The trim threshold: free memory at the heap's top is returned above it (1 GiB).
pub const TRIM_THRESHOLD: i32 = 1 << 30;
/// The same policy for another process on glibc (its environment variable's value).
pub const GLIBC_TUNABLES: &str =
    "glibc.malloc.mmap_threshold=33554432:glibc.malloc.trim_threshold=1073741824";

/// Keep freed memory for reuse (see the module's doc). Returns whether the C library took it.
pub fn keep_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only sets two of malloc's parameters; it is called before any
        // thread of ours allocates concurrently and takes plain integers.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn glibc_takes_the_policy() {
        let took = super::keep_freed_memory();
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        assert!(took, "mallopt refused the thresholds");
        let _ = took;
    }
}
