//! Interoperability with Aldebaran's own libqi (PyPI `qi` 3.1.5), in both directions:
//! - our robot driver against a libqi server hosting a fake ALMotion: the server must receive
//!   exactly the names, angles and times we sent;
//! - a libqi client against our fake NAO: `services()`, `getLimits`, a kick that blocks for
//!   its motion time, and an out-of-limit kick that libqi raises as an error;
//! - both over TLS (`tcps://`): libqi's client against the fake NAO's TLS listener, and our
//!   driver against the libqi server behind Debian's socat as its TLS end (libqi's Python
//!   binding cannot give a server a certificate), its certificate pinned on first use and a
//!   changed one refused.
//!
//! The tests install `qi` themselves with pip into `target/tmp/libqi` (once; later runs reuse
//! it), or use the interpreter named by `CONTINGENCY_LIBQI_PYTHON` if that can `import qi`.
//! If neither works they fail with the reason. `CONTINGENCY_SKIP_LIBQI=1` skips them
//! (documented in README.md) for machines without PyPI access; CI runs them.

#[path = "../../tests/support/pip.rs"]
mod pip;

use contingency_drivers::nao::{KickTrajectory, Nao, Security, Timeouts};
use contingency_drivers::tls::fingerprint::Fingerprint;
use hw_sim::nao::{Robot, serve};
use std::io::{BufRead, BufReader, Write};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex, OnceLock};

const QI: &str = "qi==3.1.5";

/// How to run Python with `qi` importable: the interpreter and a PYTHONPATH entry.
#[derive(Debug, Clone)]
struct Libqi {
    python: PathBuf,
    path: Option<PathBuf>,
}

impl Libqi {
    fn command(&self, script: &str) -> Command {
        let mut c = Command::new(&self.python);
        c.arg(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/libqi")
                .join(script),
        );
        if let Some(p) = &self.path {
            c.env("PYTHONPATH", p);
        }
        c.env("PYTHONUNBUFFERED", "1");
        c
    }

    fn imports_qi(&self) -> bool {
        let mut c = Command::new(&self.python);
        c.args([
            "-c",
            "import qi; assert qi.__version__ == '3.1.5', qi.__version__",
        ]);
        if let Some(p) = &self.path {
            c.env("PYTHONPATH", p);
        }
        c.stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    }
}

/// Why libqi cannot be had: what the tests' failure says (kept once for every test).
#[derive(Debug, Clone)]
struct Unavailable(String);

impl std::fmt::Display for Unavailable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// `qi` ready to run, installed on first use; `None` when skipping is asked for.
fn libqi() -> Option<Libqi> {
    static SETUP: OnceLock<Result<Option<Libqi>, Unavailable>> = OnceLock::new();
    SETUP
        .get_or_init(|| {
            if std::env::var_os("CONTINGENCY_SKIP_LIBQI").is_some_and(|v| v == "1") {
                eprintln!("CONTINGENCY_SKIP_LIBQI=1: libqi interoperability tests skipped");
                return Ok(None);
            }
            if let Some(python) = std::env::var_os("CONTINGENCY_LIBQI_PYTHON") {
                let l = Libqi {
                    python: python.into(),
                    path: None,
                };
                return if l.imports_qi() {
                    Ok(Some(l))
                } else {
                    Err(Unavailable(format!(
                        "CONTINGENCY_LIBQI_PYTHON={} cannot import {QI}",
                        l.python.display()
                    )))
                };
            }
            let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("libqi");
            let l = Libqi {
                python: "python3".into(),
                path: Some(dir.clone()),
            };
            if l.imports_qi() {
                return Ok(Some(l));
            }
            pip::install(&dir, "qi", QI)
                .map_err(|e| Unavailable(format!("{e} (into {})", dir.display())))?;
            Ok(Some(l))
        })
        .clone()
        .unwrap_or_else(|e| {
            panic!(
                "libqi is needed for these tests: {e}\n(set CONTINGENCY_SKIP_LIBQI=1 to skip them)"
            )
        })
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A running libqi peer (server or client script), killed when dropped. Its output lines
/// arrive through a thread, so no read can hang a test (libqi's shutdown is not always
/// prompt): a test waits for what it needs, with a deadline.
struct Peer {
    child: Child,
    lines: std::sync::mpsc::Receiver<String>,
}

impl Peer {
    fn spawn(mut command: Command) -> Peer {
        let mut child = command
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("start a libqi peer");
        let stdout = child.stdout.take().expect("piped stdout");
        let (tx, lines) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Peer { child, lines }
    }

    /// The next line, or `None` after 30 s without one.
    fn next_line(&self) -> Option<String> {
        self.lines
            .recv_timeout(std::time::Duration::from_secs(30))
            .ok()
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The libqi ALMotion server on a free port, once it listens; `options` go to the script.
fn almotion_server(libqi: &Libqi, options: &[&str]) -> (Peer, u16) {
    let port = free_port();
    let mut command = libqi.command("almotion_server.py");
    command
        .arg(port.to_string())
        .args(options)
        .stdin(Stdio::piped());
    let server = Peer::spawn(command);
    while server.next_line().expect("the libqi server did not start") != "READY" {}
    (server, port)
}

#[test]
fn a_libqi_almotion_binding_get_limits_with_a_dynamic_parameter_is_resolved_and_called() {
    let Some(libqi) = libqi() else { return };
    let (server, port) = almotion_server(&libqi, &["--dynamic-get-limits"]);
    let nao = Nao::connect(&format!("tcp://127.0.0.1:{port}"), Timeouts::default()).unwrap();
    let ready = nao.prepare(KickTrajectory::default()).unwrap();
    assert_eq!(ready.limits()[0].1.max, 2.120198);
    let line = std::iter::from_fn(|| server.next_line())
        .find(|l| l.starts_with("CALL "))
        .expect("the server reported no call");
    assert_eq!(line, r#"CALL ["getLimits", "RKneePitch"]"#);
}

#[test]
fn our_driver_commands_a_libqi_almotion_exactly() {
    let Some(libqi) = libqi() else { return };
    let (server, port) = almotion_server(&libqi, &[]);

    let nao = Nao::connect(&format!("tcp://127.0.0.1:{port}"), Timeouts::default()).unwrap();
    let kick = KickTrajectory::default();
    let ready = nao.prepare(kick.clone()).unwrap();
    let limits = ready.limits()[0].1;
    assert_eq!(
        (limits.min, limits.max, limits.max_velocity),
        (-0.103083, 2.120198, 6.40239)
    );
    ready.reward_kick().unwrap();
    ready.rest().unwrap();

    let mut received: Vec<serde_json::Value> = Vec::new();
    while received.len() < 5 {
        let line = server
            .next_line()
            .unwrap_or_else(|| panic!("the server reported only {received:?}"));
        if let Some(json) = line.strip_prefix("CALL ") {
            received.push(serde_json::from_str(json).unwrap());
        }
    }
    let names: Vec<&str> = received.iter().map(|c| c[0].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "getLimits",
            "wakeUp",
            "setStiffnesses",
            "angleInterpolation",
            "rest"
        ]
    );
    let sent = &received[3];
    assert_eq!(sent[1], serde_json::json!(["RKneePitch"]));
    // Floats go out as f32: compare what arrived, as f32, with what we sent.
    let as_f32 = |v: &serde_json::Value| -> Vec<Vec<f32>> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|row| {
                row.as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap() as f32)
                    .collect()
            })
            .collect()
    };
    assert_eq!(as_f32(&sent[2]), vec![kick.joints[0].angles.clone()]);
    assert_eq!(as_f32(&sent[3]), vec![kick.joints[0].times.clone()]);
    assert_eq!(sent[4], true);
    assert_eq!(received[2][1], "RLeg");
}

#[test]
fn a_libqi_client_drives_our_fake_nao() {
    let Some(libqi) = libqi() else { return };
    let (endpoint, robot) = fake_nao(false);
    libqi_client_drives(&libqi, &endpoint, &robot);
}

#[test]
fn a_libqi_client_drives_our_fake_nao_over_tls() {
    let Some(libqi) = libqi() else { return };
    let (endpoint, robot) = fake_nao(true);
    libqi_client_drives(&libqi, &endpoint, &robot);
}

/// Our fake NAO on a free port, over TLS (a certificate made now) or plain TCP: its
/// endpoint and its robot.
fn fake_nao(tls: bool) -> (String, Arc<Mutex<Robot>>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let scheme = if tls { "tcps" } else { "tcp" };
    let endpoint = format!("{scheme}://{}", listener.local_addr().unwrap());
    let robot = Arc::new(Mutex::new(Robot::new(&endpoint, 1.0)));
    let served = Arc::clone(&robot);
    if tls {
        let (certificate, key) = hw_sim::nao::self_signed(vec!["127.0.0.1".into()]).unwrap();
        let config = contingency_drivers::tls::server::server_config(certificate, key).unwrap();
        std::thread::spawn(move || hw_sim::nao::serve_tls(listener, served, config));
    } else {
        std::thread::spawn(move || serve(listener, served));
    }
    (endpoint, robot)
}

/// libqi's client at `endpoint`: the services, the limits, a kick that blocks for its
/// motion, an out-of-limit kick raised as an error, all as `robot` saw them.
fn libqi_client_drives(libqi: &Libqi, endpoint: &str, robot: &Arc<Mutex<Robot>>) {
    let mut command = libqi.command("nao_client.py");
    command.arg(endpoint);
    let client = Peer::spawn(command);
    let result: serde_json::Value = loop {
        let line = client.next_line().expect("no result from the libqi client");
        if let Some(json) = line.strip_prefix("RESULT ") {
            break serde_json::from_str(json).unwrap();
        }
    };
    assert_eq!(
        result["services"],
        serde_json::json!(["ALMotion", "ServiceDirectory"])
    );
    let limits: Vec<f32> = result["limits"][0]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect();
    assert_eq!(limits, [-0.103083, 2.120198, 6.40239, 1.0]);
    let kick_s = result["kick_s"].as_f64().unwrap();
    assert!(
        (0.78..3.0).contains(&kick_s),
        "the 0.8 s kick returned after {kick_s} s"
    );
    let error = result["out_of_limit_error"]
        .as_str()
        .expect("libqi raised an error");
    assert!(
        error.contains("RKneePitch angle 2.5 outside [-0.103083, 2.120198]"),
        "{error}"
    );
    assert_eq!(result["knee"], serde_json::json!([0.0]));
    let log = robot.lock().unwrap().log().to_vec();
    assert!(
        log.iter()
            .any(|c| !c.accepted && c.call.contains("[[2.5]]")),
        "{log:?}"
    );
    std::io::stderr().flush().ok();
}

/// A TLS terminator from Debian (`socat`) in front of a libqi server's plain port, with a new
/// self-signed certificate (`openssl`): libqi 3.1.5's Python binding cannot give its server
/// a certificate (it has no `setIdentity`), so the TLS end is socat's, the qi end libqi's.
struct Terminator {
    child: Child,
    port: u16,
    fingerprint: Fingerprint,
}

impl Drop for Terminator {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// On `port`, or a free one when `None`.
fn tls_terminator(plain_port: u16, port: Option<u16>) -> Terminator {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("tls-{plain_port}-{port:?}"));
    std::fs::create_dir_all(&dir).unwrap();
    let (cert, key) = (dir.join("robot.crt"), dir.join("robot.key"));
    let made = Command::new("openssl")
        .args([
            "req",
            "-x509",
            "-newkey",
            "ec",
            "-pkeyopt",
            "ec_paramgen_curve:prime256v1",
        ])
        .args(["-nodes", "-subj", "/CN=127.0.0.1", "-days", "2", "-keyout"])
        .arg(&key)
        .arg("-out")
        .arg(&cert)
        .output()
        .expect("openssl (Debian's openssl, which .ci/run installs)");
    assert!(
        made.status.success(),
        "{}",
        String::from_utf8_lossy(&made.stderr)
    );
    let printed = Command::new("openssl")
        .args(["x509", "-noout", "-fingerprint", "-sha256", "-in"])
        .arg(&cert)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&printed.stdout);
    let fingerprint = text.trim().rsplit('=').next().unwrap().parse().unwrap();
    let port = port.unwrap_or_else(free_port);
    let child = Command::new("socat")
        .arg(format!(
            "OPENSSL-LISTEN:{port},bind=127.0.0.1,reuseaddr,fork,verify=0,cert={},key={}",
            cert.display(),
            key.display()
        ))
        .arg(format!("TCP:127.0.0.1:{plain_port}"))
        .stderr(Stdio::null())
        .spawn()
        .expect("socat (Debian's socat, which .ci/run installs)");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(std::time::Instant::now() < deadline, "socat did not listen");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    Terminator {
        child,
        port,
        fingerprint,
    }
}

#[test]
fn our_driver_kicks_a_libqi_almotion_over_tls_and_pins_its_certificate() {
    let Some(libqi) = libqi() else { return };
    let (server, plain_port) = almotion_server(&libqi, &[]);
    let tls = tls_terminator(plain_port, None);
    let known = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("known-{}", tls.port));
    let _ = std::fs::remove_file(&known);
    let security = Security {
        known_robots: Some(known.clone()),
        ..Security::default()
    };
    let endpoint = format!("tcps://127.0.0.1:{}", tls.port);
    let nao = Nao::connect_secured(&endpoint, Timeouts::default(), &security).unwrap();
    assert_eq!(nao.certificate_sha256(), Some(tls.fingerprint));
    let ready = nao.prepare(KickTrajectory::default()).unwrap();
    ready.reward_kick().unwrap();
    ready.rest().unwrap();
    let calls: Vec<String> = std::iter::from_fn(|| server.next_line())
        .filter_map(|l| l.strip_prefix("CALL ").map(str::to_owned))
        .take(5)
        .collect();
    assert!(
        calls[3].starts_with(r#"["angleInterpolation", ["RKneePitch"]"#),
        "{calls:?}"
    );
    let pinned = std::fs::read_to_string(&known).unwrap();
    assert_eq!(
        pinned,
        format!("127.0.0.1:{} {}\n", tls.port, tls.fingerprint)
    );

    // The same robot, its certificate made anew: refused, naming both and the file.
    let (port, first) = (tls.port, tls.fingerprint);
    drop(tls);
    let other = tls_terminator(plain_port, Some(port));
    let refused = Nao::connect_secured(&endpoint, Timeouts::default(), &security).unwrap_err();
    let text = refused.to_string();
    for part in [
        other.fingerprint.to_string(),
        first.to_string(),
        format!("delete line 1 of {}", known.display()),
    ] {
        assert!(text.contains(&part), "{part} missing from: {text}");
    }
    assert!(refused.is_permanent());
}
