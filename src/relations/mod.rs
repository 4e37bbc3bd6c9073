//! relations (in progress)
