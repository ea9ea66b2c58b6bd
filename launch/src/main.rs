//! `vavswarm`: the one command of the project (everything it runs is in the library).

fn main() -> std::process::ExitCode {
    vavswarm::cli::main()
}
