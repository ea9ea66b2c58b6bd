//! `vavswarm`: the one command of the project. The command line is here; what each
//! subcommand runs is in the crates by role (`vavswarm-launcher`, `vavswarm-lab`, ...).

// The doc comments of clap arguments are the command's help text, where `<name>` is a placeholder.
#![allow(rustdoc::invalid_html_tags)]

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
