//! Victoria Park (placeholder).
