//! Multi-process tests of the kalmap process group.
