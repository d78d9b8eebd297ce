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

/// Starts the `gearpair` binary with its output streams captured, for tests that act on
/// the running process.
pub fn spawn_gearpair(args: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_gearpair"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the gearpair binary starts")
}

/// Names of the files in `dir` that start with `prefix`.
pub fn files_starting_with(dir: &std::path::Path, prefix: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(prefix))
        .collect();
    v.sort();
    v
}

/// Waits until a file whose name starts with `prefix` appears in `dir` (the temporary
/// file of an output: the command has passed its checks and started the run), or the
/// child exits. Returns false if the child exited first.
pub fn wait_for_file(child: &mut std::process::Child, dir: &std::path::Path, prefix: &str) -> bool {
    // A generous bound, only so that a broken binary cannot hang the suite; the wait
    // ends as soon as the file exists.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while std::time::Instant::now() < deadline {
        if !files_starting_with(dir, prefix).is_empty() {
            return true;
        }
        if child.try_wait().unwrap().is_some() {
            return false;
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    false
}

/// Sends `signal` (`INT` is what Ctrl-C sends, `KILL` a crash) to the child. Two
/// signals sent back to back may merge into one, so a test that needs two waits for the
/// effect of the first (see [`StderrWatch`]).
pub fn signal(child: &std::process::Child, signal: &str) {
    let pid = child.id().to_string();
    let status = Command::new("kill")
        .args([&format!("-{signal}"), pid.as_str()])
        .status()
        .expect("kill runs");
    assert!(status.success(), "kill -{signal} {pid} failed");
}

/// The stderr of a spawned child, read line by line on a thread, so that a test can wait
/// for a message (e.g. that the first Ctrl-C was seen) before its next step.
pub struct StderrWatch {
    lines: std::sync::mpsc::Receiver<String>,
    pub seen: String,
}

impl StderrWatch {
    pub fn new(child: &mut std::process::Child) -> StderrWatch {
        use std::io::BufRead;
        let stderr = child.stderr.take().expect("stderr is piped");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stderr).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        StderrWatch {
            lines: rx,
            seen: String::new(),
        }
    }

    /// Waits for a line containing `needle`; false if stderr closed first.
    pub fn wait_for(&mut self, needle: &str) -> bool {
        let bound = std::time::Duration::from_secs(120);
        while let Ok(line) = self.lines.recv_timeout(bound) {
            self.seen.push_str(&line);
            self.seen.push('\n');
            if line.contains(needle) {
                return true;
            }
        }
        false
    }

    /// Everything until stderr closes.
    pub fn rest(&mut self) -> &str {
        while let Ok(line) = self.lines.recv() {
            self.seen.push_str(&line);
            self.seen.push('\n');
        }
        &self.seen
    }
}
