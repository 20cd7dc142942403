//! The `capflow` command: the command line (`cli`) over the capflow library, with the
//! benchmark of `capflow bench` (`cli::bench`), which is not part of the library.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
