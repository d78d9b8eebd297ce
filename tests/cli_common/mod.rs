//! Helpers shared by the `gearpair` CLI tests: run the built binary, read its streams.
#![allow(dead_code)] // each test file uses a subset

use std::process::{Command, Output};

/// Runs the `gearpair` binary cargo built for these tests.
pub fn gearpair(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gearpair"))
        .args(args)
        .output()
        .expect("the gearpair binary runs")
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).unwrap()
}
