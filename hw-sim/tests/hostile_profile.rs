//! The simulator's commands refuse a profile no distribution can have, naming the field,
//! before they create anything.

use std::path::{Path, PathBuf};
use std::process::Command;

#[test]
fn capture_and_devices_refuse_a_profile_with_a_negative_shape() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("hw-sim-hostile");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let good = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/infants/U05.toml");
    let text = std::fs::read_to_string(good).unwrap();
    let line = text.lines().find(|l| l.starts_with("params = ")).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, text.replacen(line, "params = [-0.66, 2.17]", 1)).unwrap();
    let (capture, devices) = (dir.join("cap.bin"), dir.join("dev"));
    for (args, unwritten) in [
        (
            vec!["capture", "--out", capture.to_str().unwrap()],
            &capture,
        ),
        (
            vec!["devices", "--dir", devices.to_str().unwrap()],
            &devices,
        ),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_hw-sim"))
            .args(&args)
            .arg("--profile")
            .arg(&bad)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(
            stderr.contains("distribution.params[0] = -0.66"),
            "{stderr}"
        );
        assert!(
            !unwritten.exists(),
            "{args:?} wrote {}",
            unwritten.display()
        );
    }
}
