//! The `rearrange` binary: parses flags, runs the library, prints, and maps errors to exit codes.

fn main() {
    // Rust ignores SIGPIPE, so printing into a closed pipe (`rearrange inspect x.ply | head`)
    // would panic in `println!`; restore the default so the process ends quietly like other
    // command-line tools.
    #[cfg(unix)]
    // SAFETY: called before any other thread exists; SIG_DFL is a valid disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    std::process::exit(rearrange::cli::run());
}
