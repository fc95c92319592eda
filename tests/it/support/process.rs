//! `relight serve` as a child process: started in a folder, its address read from its log,
//! then stopped with SIGINT or SIGTERM (a clean stop) or SIGKILL (`kill -9`: no clean-up at all).

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::Receiver;
use std::time::Duration;

pub struct ServeProcess {
    child: Child,
    /// `host:port` it listens on.
    pub address: String,
    lines: Receiver<String>,
    /// Everything it logged so far (read by `log`).
    log: String,
}

impl ServeProcess {
    /// Runs `relight serve ARGS` in `cwd` and waits (up to two minutes: it may bake) until
    /// it says where it listens.
    pub fn start(cwd: &Path, args: &[&str]) -> ServeProcess {
        ServeProcess::start_with(cwd, args, &[])
    }

    /// `start`, with the environment variables `unset` removed.
    pub fn start_with(cwd: &Path, args: &[&str], unset: &[&str]) -> ServeProcess {
        let mut command = Command::new(env!("CARGO_BIN_EXE_relight"));
        command
            .arg("serve")
            .args(args)
            .current_dir(cwd)
            .env("RUST_LOG", "info")
            .stderr(Stdio::piped())
            .stdout(Stdio::null());
        for name in unset {
            command.env_remove(name);
        }
        let mut child = command.spawn().expect("starting relight serve");
        let stderr = child.stderr.take().expect("stderr");
        let (sender, lines) = std::sync::mpsc::channel::<String>();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if sender.send(line).is_err() {
                    break;
                }
            }
        });
        let mut log = String::new();
        let address = loop {
            let Ok(line) = lines.recv_timeout(Duration::from_secs(120)) else {
                let _ = child.kill();
                panic!("relight serve did not start listening:\n{log}");
            };
            log.push_str(&line);
            log.push('\n');
            if let Some(rest) = line.split("serving on http://").nth(1) {
                break rest
                    .chars()
                    .take_while(|c| c.is_ascii_digit() || *c == '.' || *c == ':')
                    .collect::<String>();
            }
        };
        ServeProcess {
            child,
            address,
            lines,
            log,
        }
    }

    pub fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.address)
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// What it logged up to now.
    pub fn log(&mut self) -> &str {
        while let Ok(line) = self.lines.recv_timeout(Duration::from_millis(100)) {
            self.log.push_str(&line);
            self.log.push('\n');
        }
        &self.log
    }

    /// `kill -9`: the process gets no chance to finish anything.
    pub fn kill_hard(mut self) -> String {
        let _ = self.child.kill();
        let _ = self.child.wait();
        self.log().to_string()
    }

    /// SIGINT (Ctrl-C), then waits up to 20 s for it to exit; its status and log.
    pub fn interrupt(self) -> (ExitStatus, String) {
        self.stop_with("INT")
    }

    /// SIGTERM (what a service manager or `docker stop` sends), then as `interrupt`.
    pub fn terminate(self) -> (ExitStatus, String) {
        self.stop_with("TERM")
    }

    /// Sends `kill -SIGNAL`, then waits up to 20 s for it to exit; its status and log.
    fn stop_with(mut self, signal: &str) -> (ExitStatus, String) {
        let signalled = Command::new("kill")
            .arg(format!("-{signal}"))
            .arg(self.child.id().to_string())
            .status()
            .expect("kill");
        assert!(signalled.success(), "kill -{signal}");
        let deadline = std::time::Instant::now() + Duration::from_secs(20);
        let status = loop {
            if let Some(status) = self.child.try_wait().expect("wait") {
                break status;
            }
            if std::time::Instant::now() > deadline {
                let log = self.kill_hard();
                panic!("relight serve did not stop on SIG{signal}:\n{log}");
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let log = self.log().to_string();
        (status, log)
    }
}

impl Drop for ServeProcess {
    fn drop(&mut self) {
        // A test that failed half-way leaves no server behind.
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
