//! What the machine has: the memory available now, for the budget checks before a volume's
//! renderer is built.

/// The memory this machine has available now (Linux's MemAvailable), if it says: what a
/// renderer's `vge_render::memory_estimate` is checked against when no budget is given.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}
