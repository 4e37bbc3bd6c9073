//! physics (in progress)
