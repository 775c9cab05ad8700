//! One supervised role process: started in its own process group (so a terminal's
//! Ctrl-C reaches only the launcher, which then stops the fleet in order), its stdout
//! and stderr appended to `logs/NAME.log`, its JSON `ready` line awaited for the
//! metrics address, and its `stopped` line kept for the summary.

use anyhow::{Context, bail};
use deadend_common::net::lifecycle::{self, AnyEvent, Event, Up};
use serde::de::DeserializeOwned;
use serde_json::Value;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::net::SocketAddr;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How to start one role, again after a crash.
#[derive(Debug, Clone)]
pub struct RoleSpec {
    /// `shard-0`, `learner`, `actor-1`, ...
    pub name: String,
    pub program: PathBuf,
    pub args: Vec<String>,
    /// Niceness added to the fleet's own for this process (0: the same; higher yields
    /// the CPU to the others; the sum stops at 19).
    pub nice: i32,
}

impl RoleSpec {
    /// The file after `--config`, if any.
    pub fn config_file(&self) -> Option<&Path> {
        let i = self.args.iter().position(|a| a == "--config")?;
        self.args.get(i + 1).map(Path::new)
    }
}

#[derive(Debug, Default)]
struct Lines {
    ready: Option<Up>,
    stopped: Option<Value>,
}

/// A running (or finished) role process.
pub struct Supervised {
    pub spec: RoleSpec,
    child: Child,
    lines: Arc<Mutex<Lines>>,
    reader: Option<std::thread::JoinHandle<()>>,
    /// Times this role was restarted after a crash.
    pub restarts: u32,
    /// When each restart after a death of its own happened, oldest first (the restart
    /// budget counts those within its window; a chaos kill is not one).
    restarted_at: Vec<Instant>,
    /// Killed on purpose ([`Self::kill_now`]) since the last start.
    killed_on_purpose: bool,
    pub metrics: Option<SocketAddr>,
    /// `LOG_DIR/NAME.log`, where its output goes.
    pub log: PathBuf,
    /// Seconds from the last [`Self::stop`]'s SIGTERM to the exit (none: not stopped
    /// that way, or it had exited already).
    pub stop_seconds: Option<f64>,
    /// Restarted and not ready yet: the supervisor's loop goes on meanwhile.
    pub restarting: Option<Restarting>,
}

/// A restart whose ready line has not come yet.
#[derive(Debug, Clone, Copy)]
pub struct Restarting {
    /// When the death was seen, on the run's clock (seconds).
    pub died_at: f64,
    pub since: Instant,
}

fn open_log(path: &Path) -> anyhow::Result<File> {
    OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .with_context(|| format!("cannot open log {}", path.display()))
}

impl Supervised {
    /// Starts the process; its output goes to `log_dir/NAME.log`.
    pub fn start(spec: RoleSpec, log_dir: &Path) -> anyhow::Result<Self> {
        let log_path = log_dir.join(format!("{}.log", spec.name));
        let mut log = open_log(&log_path)?;
        writeln!(log, "# {} {}", spec.program.display(), spec.args.join(" "))?;
        // The config file is rewritten at a restart; its text here keeps what each start
        // of the process ran with.
        if let Some(path) = spec.config_file() {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            for line in text.lines() {
                writeln!(log, "#> {line}")?;
            }
        }
        let mut command = Command::new(&spec.program);
        command
            .args(&spec.args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::from(log.try_clone()?))
            .process_group(0);
        let parent = std::process::id() as libc::pid_t;
        // SAFETY: getpriority(2) on the calling thread; it cannot fail for these arguments.
        let base = unsafe { libc::getpriority(libc::PRIO_PROCESS, 0) };
        let (nice, target) = (spec.nice, (base + spec.nice).min(19));
        // SAFETY: the closure runs in the forked child before exec and calls only
        // async-signal-safe functions (prctl, getppid, raise, setpriority).
        unsafe {
            command.pre_exec(move || {
                // Linux keeps niceness per thread; the exec'd main thread and every
                // thread it starts inherit this one.
                if nice != 0 && libc::setpriority(libc::PRIO_PROCESS, 0, target) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // A fleet killed with SIGKILL cannot stop its children: the kernel sends
                // them SIGTERM then (they checkpoint and exit as at a normal stop).
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // The fleet may have died before the line above took effect.
                if libc::getppid() != parent {
                    libc::raise(libc::SIGTERM);
                }
                Ok(())
            });
        }
        let mut child = command.spawn().with_context(|| {
            format!(
                "cannot start {} ({}): build the workspace first (cargo build --release)",
                spec.name,
                spec.program.display()
            )
        })?;
        let stdout = child.stdout.take().expect("piped stdout");
        let lines = Arc::new(Mutex::new(Lines::default()));
        let reader = std::thread::spawn({
            let lines = lines.clone();
            move || {
                for line in BufReader::new(stdout).lines() {
                    let Ok(line) = line else { break };
                    let _ = writeln!(log, "{line}");
                    let event: Option<AnyEvent> = lifecycle::parse(&line);
                    match event {
                        Some(Event::Ready(up)) => lines.lock().unwrap().ready = Some(up),
                        Some(Event::Stopped(v)) => lines.lock().unwrap().stopped = Some(v),
                        None => {}
                    }
                }
            }
        });
        Ok(Self {
            spec,
            child,
            lines,
            reader: Some(reader),
            restarts: 0,
            restarted_at: Vec::new(),
            killed_on_purpose: false,
            metrics: None,
            log: log_path,
            stop_seconds: None,
            restarting: None,
        })
    }

    /// The metrics address of the ready line, once it has come (and kept as `metrics`).
    pub fn ready_line(&mut self) -> Option<SocketAddr> {
        let addr = self.lines.lock().unwrap().ready.clone()?.metrics;
        self.metrics = Some(addr);
        Some(addr)
    }

    /// Waits for the ready line and returns the metrics address it names.
    pub fn wait_ready(&mut self, timeout: Duration) -> anyhow::Result<SocketAddr> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(addr) = self.ready_line() {
                return Ok(addr);
            }
            if let Some(status) = self.child.try_wait()? {
                bail!(
                    "{} exited with {status} before it was ready: {} (log {})",
                    self.spec.name,
                    self.last_error()
                        .unwrap_or_else(|| "no error logged".into()),
                    self.log.display()
                );
            }
            if Instant::now() >= deadline {
                bail!("{} not ready within {:?}", self.spec.name, timeout);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// The exit status, if the process has ended.
    pub fn exited(&mut self) -> anyhow::Result<Option<ExitStatus>> {
        Ok(self.child.try_wait()?)
    }

    /// The `stopped` line the process printed, if any, as the role's type (`None` also
    /// when it does not read as one).
    pub fn stopped<S: DeserializeOwned>(&self) -> Option<S> {
        let v = self.lines.lock().unwrap().stopped.clone()?;
        serde_json::from_value(v).ok()
    }

    /// The last error the role logged (an `ERROR` line, or the `NAME: error: ...` its
    /// `main` printed on the way out), for the message that ends a run.
    pub fn last_error(&self) -> Option<String> {
        let text = std::fs::read_to_string(&self.log).ok()?;
        let line = text.lines().rev().find(|l| {
            l.contains(": error: ") || l.starts_with("Error:") || l.contains(" ERROR ")
        })?;
        Some(line.trim().to_string())
    }

    /// Starts the same role again (after a crash), keeping the restart count.
    pub fn restart(&mut self, log_dir: &Path) -> anyhow::Result<()> {
        let restarts = self.restarts + 1;
        let mut restarted_at = std::mem::take(&mut self.restarted_at);
        if !self.killed_on_purpose {
            restarted_at.push(Instant::now());
        }
        let fresh = Self::start(self.spec.clone(), log_dir)?;
        let old = std::mem::replace(self, fresh);
        drop(old);
        self.restarts = restarts;
        self.restarted_at = restarted_at;
        Ok(())
    }

    /// Restarts after deaths of its own (not chaos kills) within the last `window`
    /// (`None`: the whole run).
    pub fn restarts_within(&self, window: Option<Duration>) -> u32 {
        match window {
            None => self.restarted_at.len() as u32,
            Some(w) => within(&self.restarted_at, Instant::now(), w),
        }
    }

    /// Whether its death now is one a chaos kill caused (the budget does not count it).
    pub fn killed_on_purpose(&self) -> bool {
        self.killed_on_purpose
    }

    /// SIGKILL, not waited for (chaos: the supervisor's next walk finds it dead and
    /// restarts it); returns its pid.
    pub fn kill_now(&mut self) -> anyhow::Result<u32> {
        let pid = self.child.id();
        if self.child.try_wait()?.is_none() {
            self.child.kill()?;
            self.killed_on_purpose = true;
        }
        Ok(pid)
    }

    /// Sends SIGTERM and waits up to `timeout` for the exit, then kills.
    pub fn stop(&mut self, timeout: Duration) -> anyhow::Result<ExitStatus> {
        if let Some(s) = self.child.try_wait()? {
            return Ok(s);
        }
        // SAFETY: kill(2) with a pid we spawned and still own (not yet reaped).
        unsafe {
            libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM);
        }
        let sent = Instant::now();
        let deadline = sent + timeout;
        loop {
            if let Some(s) = self.child.try_wait()? {
                self.stop_seconds = Some(sent.elapsed().as_secs_f64());
                if let Some(r) = self.reader.take() {
                    let _ = r.join();
                }
                return Ok(s);
            }
            if Instant::now() >= deadline {
                tracing::warn!(role = %self.spec.name, "no exit after SIGTERM; killing");
                self.child.kill()?;
                return Ok(self.child.wait()?);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Supervised {
    /// A launcher that fails never leaves processes behind.
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// How many of `times` lie within `window` before `now`.
fn within(times: &[Instant], now: Instant, window: Duration) -> u32 {
    times
        .iter()
        .filter(|&&t| now.saturating_duration_since(t) <= window)
        .count() as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The niceness a role reports from `/proc/self/stat` (field 19).
    fn started_with_nice(nice: i32) -> i32 {
        let dir = tempfile::tempdir().unwrap();
        let spec = RoleSpec {
            name: "probe".into(),
            program: "/bin/sh".into(),
            args: vec![
                "-c".into(),
                "echo NICE=$(cut -d' ' -f19 /proc/self/stat)".into(),
            ],
            nice,
        };
        let mut p = Supervised::start(spec, dir.path()).unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        while p.exited().unwrap().is_none() {
            assert!(Instant::now() < deadline, "the probe did not exit");
            std::thread::sleep(Duration::from_millis(10));
        }
        p.reader.take().unwrap().join().unwrap();
        let log = std::fs::read_to_string(&p.log).unwrap();
        let line = log
            .lines()
            .find_map(|l| l.strip_prefix("NICE="))
            .expect(&log);
        line.trim().parse().unwrap()
    }

    #[test]
    fn a_role_starts_with_the_niceness_its_spec_names() {
        // The spawning thread's own niceness (Linux keeps it per thread).
        let stat = std::fs::read_to_string("/proc/thread-self/stat").unwrap();
        let own: i32 = stat
            .rsplit(')')
            .next()
            .unwrap()
            .split_whitespace()
            .nth(16)
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(started_with_nice(0), own);
        assert_eq!(started_with_nice(7), (own + 7).min(19));
    }

    #[test]
    fn the_restart_budget_counts_only_the_window() {
        let t0 = Instant::now();
        let s = Duration::from_secs;
        let times = [t0, t0 + s(100), t0 + s(500), t0 + s(650)];
        // At 700 s a 600 s window holds the restarts at 100, 500 and 650 s.
        assert_eq!(within(&times, t0 + s(700), s(600)), 3);
        // Spread out, the same count no longer reaches a budget of 3.
        assert_eq!(within(&times, t0 + s(1200), s(600)), 1);
        assert_eq!(within(&times, t0 + s(2000), s(600)), 0);
        assert_eq!(within(&[], t0, s(600)), 0);
    }
}
