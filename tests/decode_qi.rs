//! `contingency decode qi` on traffic recorded from libqi, clean and damaged.

use std::path::PathBuf;
use std::process::Command;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/qi")
        .join(name)
}

fn decode(file: &std::path::Path) -> (Vec<serde_json::Value>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_contingency"))
        .args(["decode", "qi", "--json"])
        .arg(file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    (lines, String::from_utf8(out.stderr).unwrap())
}

#[test]
fn libqi_traffic_decodes_to_one_line_per_message_with_the_error_text() {
    let (lines, _) = decode(&fixture("libqi_server.bin"));
    let (summary, messages) = lines.split_last().unwrap();
    assert_eq!(
        summary,
        &serde_json::json!({"summary": {"messages": 11, "corrupt": 0, "skipped_bytes": 0}})
    );
    assert_eq!(messages[0]["type"], "reply");
    assert_eq!(
        (
            messages[0]["service"].clone(),
            messages[0]["action"].clone()
        ),
        (0.into(), 8.into())
    );
    let errors: Vec<_> = messages.iter().filter(|m| m["type"] == "error").collect();
    assert_eq!(errors.len(), 1);
    let calls: serde_json::Value =
        serde_json::from_slice(&std::fs::read(fixture("libqi_calls.json")).unwrap()).unwrap();
    assert_eq!(errors[0]["error"], calls["outOfLimits"]["error"]);
    let (lines, _) = decode(&fixture("libqi_client.bin"));
    assert!(lines[..lines.len() - 1].iter().all(|m| m["type"] == "call"));
}

#[test]
fn garbage_is_counted_and_corrupt_candidates_go_to_standard_error() {
    let mut bytes = b"noise".to_vec();
    bytes.extend_from_slice(&[0x42, 0xde, 0xad, 0x42, 0, 0, 0, 0, 0, 0, 0, 0, 9, 9]);
    bytes.extend(std::fs::read(fixture("libqi_client.bin")).unwrap());
    let file = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("damaged-qi.bin");
    std::fs::write(&file, &bytes).unwrap();
    let (lines, stderr) = decode(&file);
    let summary = &lines.last().unwrap()["summary"];
    assert_eq!(summary["messages"], 11);
    assert_eq!(summary["corrupt"], 1);
    assert_eq!(summary["skipped_bytes"], 19);
    assert!(stderr.contains("offset 5: corrupt candidate"), "{stderr}");
}

/// `-` reads standard input as it arrives, through the async codec: a capture piped in slowly
/// in small pieces decodes to what the file does.
#[test]
fn a_stream_on_standard_input_decodes_as_the_file_does() {
    use std::io::Write;
    let file = fixture("libqi_server.bin");
    let (from_file, _) = decode(&file);
    let mut child = Command::new(env!("CARGO_BIN_EXE_contingency"))
        .args(["decode", "qi", "--json", "-"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    for chunk in std::fs::read(&file).unwrap().chunks(97) {
        stdin.write_all(chunk).unwrap();
        stdin.flush().unwrap();
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    drop(stdin);
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let from_stdin: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(from_stdin, from_file);
}
