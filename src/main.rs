//! The `gaitd` binary: everything lives in the library; see `gaitd::cli`.

fn main() {
    std::process::exit(gaitd::cli::run());
}
