//! `supple`: run, validate and inspect pipelines; fit models from demonstrations.

fn main() {
    std::process::exit(supple::commands::main(std::env::args_os().collect()));
}
