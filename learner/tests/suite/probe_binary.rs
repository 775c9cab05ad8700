//! The learner binary, started like a user would (no LD_LIBRARY_PATH), finds libtorch.

#[test]
fn learner_binary_finds_libtorch_without_library_path() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_deadend-learner"))
        .args(["probe", "--threads", "2"])
        .env_remove("LD_LIBRARY_PATH")
        .output()
        .expect("start deadend-learner");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("libtorch ok") && stdout.contains("threads 2"),
        "{stdout}"
    );
}
