//! guidance (in progress)
