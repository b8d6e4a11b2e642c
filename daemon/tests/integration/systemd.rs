//! The systemd integration: `systemd/fdid.service` passes `systemd-analyze verify` and scores at
//! most 2.0 in `systemd-analyze security --offline`; the notify protocol
//! (`fdid::service`) against a fake notification socket; log destination
//! (`fdid::logging`) with and without systemd's journal stream.
//!
//! The unit tests need `systemd-analyze` (Debian package `systemd`, which `.ci/run` installs):
//! they fail, not skip, without it. The notify and logging tests change the environment of a
//! process, which is process-global, so each runs in a child: this test binary re-executed on
//! one of the `child_*` tests below, which do nothing unless `FDID_SYSTEMD_TEST_CHILD` is set.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::os::unix::fs::MetadataExt as _;
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

/// Set (to the child's mode) only in the re-executed child process.
const CHILD: &str = "FDID_SYSTEMD_TEST_CHILD";

/// The unit as shipped.
fn unit_source() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../systemd/fdid.service")
}

/// A copy of the unit in a temporary directory whose ExecStart names the `fdid` binary Cargo
/// just built instead of `/usr/bin/fdid`: `systemd-analyze verify` checks that the ExecStart
/// binary exists and is executable, and `/usr/bin/fdid` is not installed on a build machine.
/// Everything else is the shipped file, byte for byte.
fn unit_copy(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(unit_source()).unwrap();
    let exec_lines = text
        .lines()
        .filter(|line| line.starts_with("ExecStart="))
        .count();
    assert_eq!(
        exec_lines, 1,
        "fdid.service must have exactly one ExecStart="
    );
    let shipped = "ExecStart=/usr/bin/fdid ";
    assert!(
        text.contains(shipped),
        "fdid.service: ExecStart must run /usr/bin/fdid"
    );
    let built = format!("ExecStart={} ", env!("CARGO_BIN_EXE_fdid"));
    let path = dir.join("fdid.service");
    std::fs::write(&path, text.replacen(shipped, &built, 1)).unwrap();
    path
}

/// Runs `systemd-analyze` with `args`, failing with an install hint when it is missing.
fn systemd_analyze(args: &[&std::ffi::OsStr]) -> Output {
    match Command::new("systemd-analyze").args(args).output() {
        Ok(output) => output,
        Err(error) if error.kind() == std::io::ErrorKind::NotFound => panic!(
            "systemd-analyze is not installed; install the Debian package `systemd` \
             (`apt-get install systemd`; .ci/run does)"
        ),
        Err(error) => panic!("cannot run systemd-analyze: {error}"),
    }
}

#[test]
fn unit_verifies_clean() {
    let dir = tempfile::tempdir().unwrap();
    let unit = unit_copy(dir.path());
    let output = systemd_analyze(&["verify".as_ref(), unit.as_os_str()]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    println!("systemd-analyze verify fdid.service: {}", output.status);
    print!("{stdout}{stderr}");
    assert!(
        output.status.success(),
        "systemd-analyze verify failed ({}):\n{stdout}{stderr}",
        output.status
    );
    // Clean: nothing at all said about our unit (systemd-analyze also loads the machine's
    // own units; a complaint about one of those is not ours to fail on, but is printed above).
    let ours: Vec<&str> = stdout
        .lines()
        .chain(stderr.lines())
        .filter(|line| line.contains("fdid"))
        .collect();
    assert!(
        ours.is_empty(),
        "systemd-analyze verify complains about fdid.service:\n{}",
        ours.join("\n")
    );
}

#[test]
fn unit_exposure_is_at_most_2() {
    let dir = tempfile::tempdir().unwrap();
    let unit = unit_copy(dir.path());
    let output = systemd_analyze(&[
        "security".as_ref(),
        "--offline=true".as_ref(),
        "--no-pager".as_ref(),
        unit.as_os_str(),
    ]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    // The last line: "→ Overall exposure level for fdid.service: 0.9 SAFE 😀".
    let marker = "Overall exposure level for fdid.service:";
    let Some(rest) = stdout
        .lines()
        .find_map(|line| line.split_once(marker).map(|(_, rest)| rest))
    else {
        panic!(
            "no exposure figure in the output of systemd-analyze security ({}):\n{stdout}{stderr}",
            output.status
        );
    };
    let mut words = rest.split_whitespace();
    let exposure: f64 = words
        .next()
        .and_then(|word| word.parse().ok())
        .unwrap_or_else(|| panic!("cannot read the exposure figure in {rest:?}"));
    let rating = words.next().unwrap_or("");
    let summary =
        format!("systemd-analyze security --offline=true fdid.service: {exposure} {rating}");
    println!("{summary}");
    // Also kept beside the build, for the record (run with --nocapture to see the table).
    std::fs::write(
        Path::new(env!("CARGO_TARGET_TMPDIR")).join("fdid-service-exposure.txt"),
        format!("{summary}\n\n{stdout}"),
    )
    .unwrap();
    print!("{stdout}");
    assert!(
        exposure <= 2.0,
        "fdid.service exposure {exposure} is above 2.0:\n{stdout}"
    );
}

/// The name libtest knows this module's test `name` by (its path without the crate's name: the
/// tests are modules of one binary).
fn libtest_name(name: &str) -> String {
    match module_path!().split_once("::") {
        Some((_, module)) => format!("{module}::{name}"),
        None => name.to_owned(),
    }
}

/// Runs the `child_*` test `test` of this binary in a child process with `env` set (and the
/// notify and journal variables of this process removed), with `WATCHDOG_PID` set to the
/// child's own PID when `own_watchdog_pid` (a shell that `exec`s keeps its PID) and stderr
/// going to the file `stderr`.
fn run_child(
    test: &str,
    env: &[(&str, &str)],
    own_watchdog_pid: bool,
    stderr: &std::fs::File,
) -> Output {
    let exe = std::env::current_exe().unwrap();
    let mut command = if own_watchdog_pid {
        let mut command = Command::new("sh");
        command
            .arg("-c")
            .arg("WATCHDOG_PID=$$; export WATCHDOG_PID; exec \"$0\" \"$@\"")
            .arg(&exe);
        command
    } else {
        Command::new(&exe)
    };
    command
        .args([
            &libtest_name(test),
            "--exact",
            "--nocapture",
            "--test-threads=1",
        ])
        .env_remove("NOTIFY_SOCKET")
        .env_remove("WATCHDOG_USEC")
        .env_remove("WATCHDOG_PID")
        .env_remove("JOURNAL_STREAM")
        .env_remove("RUST_LOG")
        .env(CHILD, test)
        .envs(env.iter().copied())
        .stdin(Stdio::null())
        .stderr(stderr.try_clone().unwrap());
    let output = command.output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "child {test} failed ({}):\n{stdout}",
        output.status
    );
    assert!(
        stdout.contains("1 passed"),
        "child {test} did not run:\n{stdout}"
    );
    output
}

/// The value a child printed as `key=value` (a word of its output: libtest puts the first
/// one on the line of the test's name).
fn child_value(output: &Output, key: &str) -> String {
    let stdout = String::from_utf8_lossy(&output.stdout);
    let prefix = format!("{key}=");
    stdout
        .split_whitespace()
        .find_map(|word| word.strip_prefix(&prefix).map(str::to_owned))
        .unwrap_or_else(|| panic!("child printed no {key}=:\n{stdout}"))
}

/// Every datagram waiting on `socket`, each as text without its trailing newline.
fn received(socket: &UnixDatagram) -> Vec<String> {
    socket.set_nonblocking(true).unwrap();
    let mut messages = Vec::new();
    let mut buffer = [0_u8; 4096];
    loop {
        match socket.recv(&mut buffer) {
            Ok(len) => messages.push(
                String::from_utf8_lossy(&buffer[..len])
                    .trim_end_matches('\n')
                    .to_owned(),
            ),
            Err(error) if error.kind() == std::io::ErrorKind::WouldBlock => return messages,
            Err(error) => panic!("receiving from the fake notify socket: {error}"),
        }
    }
}

/// What the child for the notify tests does: every notification once, then the rate-limited
/// watchdog twice in a row (the second is not due yet), printing what it saw.
fn notify_sequence() {
    let mut service = fdid::service::Service::from_env();
    println!("under_service_manager={}", service.under_service_manager());
    let interval = service
        .watchdog_interval()
        .map(|interval| interval.as_micros());
    println!("watchdog_interval_us={interval:?}");
    service.ready().unwrap();
    service.status("running: 3 frames\nlate").unwrap();
    service.watchdog().unwrap();
    let now = std::time::Instant::now();
    let first = service.watchdog_if_due(now).unwrap();
    let second = service
        .watchdog_if_due(now + Duration::from_millis(1))
        .unwrap();
    println!("watchdog_if_due={first},{second}");
    service.stopping().unwrap();
}

#[test]
fn child_notify() {
    if std::env::var_os(CHILD).is_some() {
        notify_sequence();
    }
}

#[test]
fn notify_protocol_reaches_the_socket_and_watchdog_is_half_of_watchdog_usec() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notify.sock");
    let socket = UnixDatagram::bind(&path).unwrap();
    let stderr = std::fs::File::create(dir.path().join("stderr")).unwrap();
    let socket_path = path.to_str().unwrap();

    // WATCHDOG_PID is the child's own PID: the watchdog applies, at half of WATCHDOG_USEC.
    let output = run_child(
        "child_notify",
        &[("NOTIFY_SOCKET", socket_path), ("WATCHDOG_USEC", "3000000")],
        true,
        &stderr,
    );
    assert_eq!(child_value(&output, "under_service_manager"), "true");
    assert_eq!(
        child_value(&output, "watchdog_interval_us"),
        "Some(1500000)"
    );
    assert_eq!(child_value(&output, "watchdog_if_due"), "true,false");
    assert_eq!(
        received(&socket),
        [
            "READY=1",
            // The newline inside the status became a space: one field, not two.
            "STATUS=running: 3 frames late",
            "WATCHDOG=1",
            "WATCHDOG=1",
            "STOPPING=1",
        ]
    );

    // No WATCHDOG_PID: the watchdog applies to whoever reads the variable.
    let output = run_child(
        "child_notify",
        &[("NOTIFY_SOCKET", socket_path), ("WATCHDOG_USEC", "2000000")],
        false,
        &stderr,
    );
    assert_eq!(
        child_value(&output, "watchdog_interval_us"),
        "Some(1000000)"
    );
    assert_eq!(received(&socket).len(), 5);

    // WATCHDOG_PID names another process (PID 1): no watchdog for us, so the rate-limited
    // ping sends nothing; the explicit WATCHDOG=1 still goes out.
    let output = run_child(
        "child_notify",
        &[
            ("NOTIFY_SOCKET", socket_path),
            ("WATCHDOG_USEC", "2000000"),
            ("WATCHDOG_PID", "1"),
        ],
        false,
        &stderr,
    );
    assert_eq!(child_value(&output, "watchdog_interval_us"), "None");
    assert_eq!(child_value(&output, "watchdog_if_due"), "false,false");
    assert_eq!(
        received(&socket),
        [
            "READY=1",
            "STATUS=running: 3 frames late",
            "WATCHDOG=1",
            "STOPPING=1"
        ]
    );
}

#[test]
fn notify_protocol_is_a_no_op_without_notify_socket() {
    let dir = tempfile::tempdir().unwrap();
    let stderr = std::fs::File::create(dir.path().join("stderr")).unwrap();
    // The child's calls all return Ok (it unwraps them) and nothing is sent anywhere.
    let output = run_child(
        "child_notify",
        &[("WATCHDOG_USEC", "2000000")],
        true,
        &stderr,
    );
    assert_eq!(child_value(&output, "under_service_manager"), "false");
    assert_eq!(
        child_value(&output, "watchdog_interval_us"),
        "Some(1000000)"
    );
}

#[test]
fn child_logging() {
    if std::env::var_os(CHILD).is_some() {
        let destination = fdid::logging::init(tracing::level_filters::LevelFilter::INFO).unwrap();
        println!("destination={destination:?}");
        tracing::info!("child logging event");
        tracing::debug!("hidden debug event");
    }
}

#[test]
fn logs_go_to_the_terminal_outside_systemd() {
    let dir = tempfile::tempdir().unwrap();
    let stderr_path = dir.path().join("stderr");
    let stderr = std::fs::File::create(&stderr_path).unwrap();
    let output = run_child("child_logging", &[], false, &stderr);
    assert_eq!(child_value(&output, "destination"), "Terminal");
    let logged = std::fs::read_to_string(&stderr_path).unwrap();
    assert!(logged.contains("INFO"), "{logged}");
    assert!(logged.contains("child logging event"), "{logged}");
    assert!(!logged.contains("hidden debug event"), "{logged}");
    // stderr is a file, not a terminal: no colour codes.
    assert!(!logged.contains('\u{1b}'), "{logged:?}");

    // RUST_LOG overrides the level given by the caller.
    let stderr = std::fs::File::create(&stderr_path).unwrap();
    run_child("child_logging", &[("RUST_LOG", "debug")], false, &stderr);
    let logged = std::fs::read_to_string(&stderr_path).unwrap();
    assert!(logged.contains("hidden debug event"), "{logged}");

    // A JOURNAL_STREAM that is not stderr (the user redirected it): still the terminal.
    let stderr = std::fs::File::create(&stderr_path).unwrap();
    let output = run_child(
        "child_logging",
        &[("JOURNAL_STREAM", "1:1")],
        false,
        &stderr,
    );
    assert_eq!(child_value(&output, "destination"), "Terminal");
}

#[test]
fn logs_go_to_the_journal_when_stderr_is_the_journal_stream() {
    let dir = tempfile::tempdir().unwrap();
    let stderr_path = dir.path().join("stderr");
    let stderr = std::fs::File::create(&stderr_path).unwrap();
    // As systemd does: JOURNAL_STREAM names the device and inode of the child's stderr.
    let metadata = stderr.metadata().unwrap();
    let stream = format!("{}:{}", metadata.dev(), metadata.ino());
    let output = run_child(
        "child_logging",
        &[("JOURNAL_STREAM", &stream)],
        false,
        &stderr,
    );
    let destination = child_value(&output, "destination");
    let logged = std::fs::read_to_string(&stderr_path).unwrap();
    let journal = Path::new("/run/systemd/journal/socket");
    if journal.exists() {
        // A journal runs here: the events went to it, not to stderr — unless its socket
        // refused us, which the daemon then says on stderr.
        assert!(
            destination == "Journald" || logged.contains("cannot open the systemd journal socket"),
            "{destination}: {logged}"
        );
    } else {
        // No journal on this machine (a container): the fallback to stderr, with a warning.
        assert_eq!(destination, "Terminal");
        assert!(
            logged.contains("cannot open the systemd journal socket; logging to stderr"),
            "{logged}"
        );
        assert!(logged.contains("child logging event"), "{logged}");
    }
    println!(
        "journal socket present: {}; destination {destination}",
        journal.exists()
    );
}
