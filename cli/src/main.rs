//! `vavswarm`: the one command of the project. The command line is here; what each
//! subcommand runs is in the crates by role (`vavswarm-launcher`, `vavswarm-lab`, ...).

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
