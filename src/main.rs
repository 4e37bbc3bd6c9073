//! The `rearrange` binary: parses flags, runs the library, prints, and maps errors to exit codes.

fn main() {
    std::process::exit(rearrange::cli::run());
}
