//! language (in progress)
