//! The `metafab` binary: parses the command line (in `cli`), runs the library, and turns an
//! error into a one-line message on stderr and a non-zero exit code. Nothing else lives here.

mod cli;

fn main() {
    metafab::alloc::keep_freed_memory();
    let code = match cli::run() {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    };
    std::process::exit(code);
}
