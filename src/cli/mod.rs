//! The `relight` command line: argument types and one function per command, over the library.

pub mod source;
