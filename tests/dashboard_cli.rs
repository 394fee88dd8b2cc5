//! `run --dashboard` on a simulated session: its API refuses requests without the token and
//! carries out every control; a real headless Chromium (driven through chromedriver) shows
//! the phase, the segment and rewarded movements, and its pause button pauses the session;
//! without `--dashboard` the session listens on no network socket.
//!
//! Chromium and chromedriver are Debian's `chromium` and `chromium-driver` (`.ci/run`
//! installs them), or the binaries named by `CONTINGENCY_CHROMIUM` and
//! `CONTINGENCY_CHROMEDRIVER`.

mod common;

use base64::Engine;
use common::{contingency, tmp, wait_for};
use serde_json::{Value, json};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// A simulated session with the dashboard; its address with the token.
struct Running {
    child: Child,
    url: String,
    record: PathBuf,
}

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Running {
    fn start(record: &Path, extra: &[&str], speed: &str) -> Running {
        let child = contingency()
            .args([
                "run",
                "--quiet",
                "--baseline-s",
                "4",
                "--demonstration-kicks",
                "1",
            ])
            .args([
                "--segments",
                "20",
                "--segment-s",
                "8",
                "--extinction-s",
                "4",
            ])
            .args(["--speed", speed, "--out"])
            .arg(record)
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        Running::of(child, record)
    }

    /// `child`, once it printed its dashboard's address; its record in `record`.
    fn of(mut child: Child, record: &Path) -> Running {
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let url = line
            .strip_prefix("dashboard: ")
            .expect(&line)
            .trim()
            .to_owned();
        Running {
            child,
            url,
            record: record.to_owned(),
        }
    }

    /// `http://127.0.0.1:PORT`.
    fn base(&self) -> &str {
        self.url.split("/?").next().unwrap()
    }

    fn token(&self) -> &str {
        self.url.split("token=").nth(1).unwrap()
    }

    fn events(&self) -> String {
        std::fs::read_to_string(self.record.join("events.jsonl")).unwrap_or_default()
    }
}

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(20)))
        .build()
        .into()
}

/// GET `url` with `auth` as a Bearer token: status and body.
fn get(url: &str, auth: Option<&str>) -> (u16, String) {
    let mut request = agent().get(url);
    if let Some(token) = auth {
        request = request.header("Authorization", &format!("Bearer {token}"));
    }
    let mut response = request.call().unwrap();
    let status = response.status().as_u16();
    (
        status,
        response.body_mut().read_to_string().unwrap_or_default(),
    )
}

/// POST `body` to the session's control: status and answer.
fn control(run: &Running, token: &str, body: Value) -> (u16, String) {
    let mut response = agent()
        .post(&format!("{}/api/control", run.base()))
        .header("Authorization", &format!("Bearer {token}"))
        .header("Content-Type", "application/json")
        .send(body.to_string())
        .unwrap();
    let status = response.status().as_u16();
    (
        status,
        response.body_mut().read_to_string().unwrap_or_default(),
    )
}

fn state(run: &Running) -> Value {
    let (status, body) = get(&format!("{}/api/state", run.base()), Some(run.token()));
    assert_eq!(status, 200, "{body}");
    serde_json::from_str(&body).unwrap()
}

#[test]
fn the_api_needs_the_token_and_carries_out_every_control() {
    let dir = tmp("dashboard-api");
    let run = Running::start(&dir.join("session"), &["--dashboard"], "4");
    assert!(run.url.starts_with("http://127.0.0.1:"), "{}", run.url);
    for path in ["/", "/api/state", "/api/events"] {
        let (status, _) = get(&format!("{}{path}", run.base()), None);
        assert_eq!(status, 401, "{path} without the token");
        let (status, _) = get(&format!("{}{path}?token=wrong", run.base()), None);
        assert_eq!(status, 401, "{path} with a wrong token");
    }
    let (status, _) = control(&run, "wrong", json!({"command": "pause"}));
    assert_eq!(status, 401);
    let (status, page) = get(&run.url, None);
    assert_eq!(status, 200);
    assert!(page.contains("<canvas id=\"signal\""), "the page");
    wait_for("the contingency phase", || {
        state(&run)["phase"] == "contingency"
    });
    let s = state(&run);
    for key in [
        "segment",
        "level",
        "threshold_mps2",
        "movements",
        "rewards",
        "sensors",
        "robot",
    ] {
        assert!(s.get(key).is_some(), "/api/state has {key}: {s}");
    }
    let token = run.token().to_owned();
    let (status, answer) = control(&run, &token, json!({"command": "resume"}));
    assert_eq!(status, 409, "resume when not paused is refused: {answer}");
    let (status, _) = control(&run, &token, json!({"command": "dance"}));
    assert_eq!(status, 400);
    for (body, event) in [
        (json!({"command": "pause"}), "\"event\":\"pause\""),
        (
            json!({"command": "mark", "text": "infant fussy"}),
            "\"text\":\"infant fussy\"",
        ),
        (json!({"command": "resume"}), "\"event\":\"resume\""),
        (json!({"command": "rest"}), "\"event\":\"robot_rest\""),
        (json!({"command": "end"}), "\"event\":\"end_requested\""),
    ] {
        let (status, answer) = control(&run, &token, body.clone());
        assert_eq!(status, 200, "{body}: {answer}");
        assert!(answer.starts_with("ok: "), "{answer}");
        wait_for(event, || run.events().contains(event));
    }
    let mut run = run;
    let status = run.child.wait().unwrap();
    assert_eq!(
        status.code(),
        Some(4),
        "end ends the session as interrupted"
    );
}

#[test]
fn a_non_loopback_address_is_refused_without_allow_remote() {
    let dir = tmp("dashboard-remote");
    let out = contingency()
        .args(["run", "--quiet", "--dashboard", "0.0.0.0:0", "--out"])
        .arg(dir.join("session"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let text = String::from_utf8_lossy(&out.stderr);
    assert!(text.contains("--dashboard-allow-remote"), "{text}");
}

/// The inodes of the TCP and UDP sockets listening in this network namespace.
fn listening_inodes() -> Vec<String> {
    let mut inodes = Vec::new();
    for table in ["tcp", "tcp6", "udp", "udp6"] {
        let text = std::fs::read_to_string(format!("/proc/net/{table}")).unwrap_or_default();
        for line in text.lines().skip(1) {
            let fields: Vec<&str> = line.split_whitespace().collect();
            // TCP LISTEN is state 0A; an unconnected UDP socket (07) receives from anyone.
            if fields.len() > 9
                && (fields[3] == "0A" || (table.starts_with("udp") && fields[3] == "07"))
            {
                inodes.push(fields[9].to_owned());
            }
        }
    }
    inodes
}

/// The socket inodes process `pid` holds.
fn sockets_of(pid: u32) -> Vec<String> {
    let Ok(fds) = std::fs::read_dir(format!("/proc/{pid}/fd")) else {
        return Vec::new();
    };
    fds.filter_map(|fd| std::fs::read_link(fd.ok()?.path()).ok())
        .filter_map(|link| {
            let link = link.to_string_lossy().into_owned();
            Some(link.strip_prefix("socket:[")?.strip_suffix(']')?.to_owned())
        })
        .collect()
}

#[test]
fn without_dashboard_the_session_listens_on_no_network_socket() {
    let dir = tmp("dashboard-none");
    let record = dir.join("session");
    let mut child = contingency()
        .args([
            "run",
            "--quiet",
            "--baseline-s",
            "3",
            "--demonstration-kicks",
            "0",
        ])
        .args([
            "--segments",
            "1",
            "--segment-s",
            "3",
            "--extinction-s",
            "1",
            "--speed",
            "2",
        ])
        .arg("--out")
        .arg(&record)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let events = || std::fs::read_to_string(record.join("events.jsonl")).unwrap_or_default();
    wait_for("the baseline", || {
        events().contains("\"phase\":\"baseline\"")
    });
    let held = sockets_of(child.id());
    let listening = listening_inodes();
    let open: Vec<&String> = held.iter().filter(|i| listening.contains(i)).collect();
    assert!(open.is_empty(), "the session listens on {open:?}");
    assert!(child.wait().unwrap().success());
}

/// A WebDriver session in headless Chromium, through chromedriver.
struct Browser {
    driver: Child,
    base: String,
    session: String,
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = agent()
            .delete(&format!("{}/session/{}", self.base, self.session))
            .call();
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

fn binary(variable: &str, default: &str) -> PathBuf {
    std::env::var_os(variable).map_or_else(|| default.into(), PathBuf::from)
}

impl Browser {
    fn open(profile: &Path) -> Browser {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let driver = Command::new(binary("CONTINGENCY_CHROMEDRIVER", "chromedriver"))
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("chromedriver runs (apt-get install chromium-driver)");
        let base = format!("http://127.0.0.1:{port}");
        wait_for("chromedriver", || {
            agent().get(&format!("{base}/status")).call().is_ok()
        });
        let chromium = binary("CONTINGENCY_CHROMIUM", "/usr/bin/chromium");
        let args = [
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--window-size=1400,900",
        ];
        let mut args: Vec<String> = args.iter().map(|a| (*a).to_owned()).collect();
        args.push(format!("--user-data-dir={}", profile.display()));
        let caps = json!({"capabilities": {"alwaysMatch": {"browserName": "chrome",
            "goog:chromeOptions": {"binary": chromium, "args": args}}}});
        let mut browser = Browser {
            driver,
            base,
            session: String::new(),
        };
        let opened = browser.call("POST", "/session", Some(caps));
        browser.session = opened["sessionId"]
            .as_str()
            .expect("a WebDriver session")
            .to_owned();
        browser
    }

    /// A WebDriver command; its `value`.
    fn call(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        let url = if self.session.is_empty() {
            format!("{}{path}", self.base)
        } else {
            format!("{}/session/{}{path}", self.base, self.session)
        };
        let mut response = match method {
            "GET" => agent().get(&url).call().unwrap(),
            _ => agent()
                .post(&url)
                .header("Content-Type", "application/json")
                .send(body.unwrap_or(json!({})).to_string())
                .unwrap(),
        };
        let text = response.body_mut().read_to_string().unwrap();
        let value: Value = serde_json::from_str(&text).unwrap();
        value["value"].clone()
    }

    fn element(&self, css: &str) -> String {
        let found = self.call(
            "POST",
            "/element",
            Some(json!({"using": "css selector", "value": css})),
        );
        found
            .as_object()
            .and_then(|o| o.values().next())
            .and_then(Value::as_str)
            .expect(css)
            .to_owned()
    }

    fn text(&self, css: &str) -> String {
        let id = self.element(css);
        self.call("GET", &format!("/element/{id}/text"), None)
            .as_str()
            .unwrap_or("")
            .to_owned()
    }
}

#[test]
fn chromium_shows_the_live_session_and_pauses_it() {
    let dir = tmp("dashboard-browser");
    let run = Running::start(&dir.join("session"), &["--dashboard"], "3");
    let browser = Browser::open(&dir.join("chromium"));
    browser.call("POST", "/url", Some(json!({"url": run.url})));
    wait_for("the contingency phase on the page", || {
        browser.text("#phase") == "contingency"
    });
    wait_for("a rewarded movement on the page", || {
        browser
            .text("#rewarded")
            .parse::<u64>()
            .is_ok_and(|n| n > 0)
    });
    let segment = browser.text("#segment");
    assert!(
        segment.parse::<u32>().is_ok(),
        "the segment shows: {segment:?}"
    );
    let robot = browser.text("#robot");
    assert!(
        ["ready", "kicking"].contains(&robot.as_str()),
        "the robot's state shows: {robot:?}"
    );
    let shot = browser.call("GET", "/screenshot", None);
    let png = base64::engine::general_purpose::STANDARD
        .decode(shot.as_str().unwrap())
        .unwrap();
    let target = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("dashboard.png");
    std::fs::write(&target, png).unwrap();
    let pause = browser.element("#pause");
    browser.call("POST", &format!("/element/{pause}/click"), Some(json!({})));
    wait_for("pause in events.jsonl", || {
        run.events().contains("\"event\":\"pause\"")
    });
    wait_for("the page shows the pause", || {
        browser.text("#paused") == "PAUSED"
    });
}

#[test]
fn a_recorded_session_replays_on_the_dashboard_which_takes_no_commands() {
    let dir = tmp("dashboard-replay");
    let record = dir.join("session");
    let out = contingency()
        .args([
            "run",
            "--quiet",
            "--baseline-s",
            "2",
            "--demonstration-kicks",
            "0",
        ])
        .args([
            "--segments",
            "2",
            "--segment-s",
            "4",
            "--extinction-s",
            "2",
            "--speed",
            "20",
        ])
        .arg("--out")
        .arg(&record)
        .output()
        .unwrap();
    assert!(out.status.success());
    let child = contingency()
        .arg("replay")
        .arg(&record)
        .args(["--dashboard", "--speed", "2", "--out"])
        .arg(dir.join("replay"))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let run = Running::of(child, &dir.join("replay"));
    wait_for("the replay's contingency phase", || {
        state(&run)["phase"] == "contingency"
    });
    let token = run.token().to_owned();
    let (status, answer) = control(&run, &token, json!({"command": "pause"}));
    assert_eq!(status, 409, "{answer}");
    assert!(answer.contains("a replay takes no commands"), "{answer}");
}
