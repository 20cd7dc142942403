//! The `capflow` command: a thin shell over [`capflow::cli`].

fn main() -> std::process::ExitCode {
    capflow::cli::main()
}
