//! Pure estimation mathematics for the fault-monitoring daemon (thesis chapters 3–7): models,
//! existence analysis, LMI design of the augmented unknown-input observers, the runtime
//! observer, signal compensation and alarm logic. No tokio, no sockets, no files.
//!
//! Empty until the observer-design issue lands; the workspace reserves its place so that the
//! design tool, the daemon and offline analysis share one implementation.
