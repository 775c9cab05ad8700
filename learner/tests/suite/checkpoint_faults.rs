//! Learner checkpoints under bad input and faults (issue 15): damaged files are refused
//! with the file named and never crash the reader (libtorch sees only files whose
//! safetensors header was checked against their size), a damaged newest checkpoint is
//! skipped for the one before it, and a full disk or a read-only folder fails a
//! checkpoint cleanly: an error naming the file, no half-written folder, the earlier
//! checkpoints untouched.

use deadend_learner::checkpoint;
use deadend_learner::sac::{DeviceChoice, Sac, SacConfig};
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn small() -> Sac {
    Sac::new(
        SacConfig {
            hidden: vec![16, 16],
            batch_size: 8,
            device: DeviceChoice::Cpu,
            seed: 2,
            ..Default::default()
        },
        5,
        2,
    )
}

fn saved(dir: &Path, updates: u64) -> PathBuf {
    let mut sac = small();
    sac.updates = updates;
    checkpoint::save(&sac, dir, updates, None, BTreeMap::new()).unwrap()
}

#[test]
fn mutated_checkpoint_files_are_refused_or_loaded_never_crash() {
    let dir = tempfile::tempdir().unwrap();
    let ck = saved(dir.path(), 1);
    let model = std::fs::read(ck.join("model.safetensors")).unwrap();
    let meta = std::fs::read(ck.join("meta.json")).unwrap();
    let header_len = u64::from_le_bytes(model[..8].try_into().unwrap()) as usize;
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(15);
    let (mut refused, mut loaded) = (0, 0);
    for case in 0..300 {
        let (file, valid) = if case % 3 == 2 {
            ("meta.json", &meta)
        } else {
            ("model.safetensors", &model)
        };
        let mut bytes = valid.clone();
        match rng.random_range(0..4) {
            // Bytes flipped, mostly in the header where the lengths are.
            0 | 1 => {
                let span = if file == "meta.json" {
                    bytes.len()
                } else {
                    8 + header_len
                };
                for _ in 0..rng.random_range(1..6) {
                    let i = rng.random_range(0..span);
                    bytes[i] ^= rng.random_range(1..=255u8);
                }
            }
            2 => bytes.truncate(rng.random_range(0..bytes.len())),
            _ => bytes.extend((0..rng.random_range(1..64)).map(|_| rng.random::<u8>())),
        }
        std::fs::write(ck.join(file), &bytes).unwrap();
        match checkpoint::load(&ck, DeviceChoice::Cpu) {
            Ok(_) => loaded += 1,
            Err(e) => {
                refused += 1;
                assert!(e.to_string().contains(file), "case {case}: {e}");
            }
        }
        std::fs::write(ck.join(file), valid).unwrap();
    }
    eprintln!("300 mutated checkpoints: {refused} refused, {loaded} loaded");
    assert!(refused > 200, "{refused} of 300 refused");
    checkpoint::load(&ck, DeviceChoice::Cpu).expect("the restored files load again");
}

#[test]
fn length_fields_are_checked_before_anything_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let ck = saved(dir.path(), 1);
    let path = ck.join("model.safetensors");
    let valid = std::fs::read(&path).unwrap();
    // A header length far past the file's end.
    let mut huge = valid.clone();
    huge[..8].copy_from_slice(&(u64::MAX / 2).to_le_bytes());
    std::fs::write(&path, &huge).unwrap();
    let e = checkpoint::check_safetensors(&path).unwrap_err();
    assert!(e.to_string().contains("header claims"), "{e}");
    // A shape whose element count overflows, and one that does not fit its bytes.
    let text = String::from_utf8_lossy(&valid[8..]).into_owned();
    for (from, to) in [
        ("\"shape\":[16,5]", "\"shape\":[4294967296,4294967296,16]"),
        ("\"shape\":[16,5]", "\"shape\":[16,6]"),
    ] {
        assert!(text.contains(from), "the header spells shapes as {from}");
        let n = u64::from_le_bytes(valid[..8].try_into().unwrap()) as usize;
        let header = text[..n].replacen(from, to, 1);
        let mut bytes = (header.len() as u64).to_le_bytes().to_vec();
        bytes.extend_from_slice(header.as_bytes());
        bytes.extend_from_slice(&valid[8 + n..]);
        std::fs::write(&path, &bytes).unwrap();
        let e = checkpoint::load(&ck, DeviceChoice::Cpu)
            .err()
            .expect("refused");
        assert!(e.to_string().contains("model.safetensors"), "{e}");
    }
    // NaN weights are refused too: a learner resumed on them would train on NaN.
    let mut nan = valid.clone();
    let end = nan.len();
    nan[end - 4..].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(&path, &nan).unwrap();
    let e = checkpoint::load(&ck, DeviceChoice::Cpu)
        .err()
        .expect("refused");
    assert!(e.to_string().contains("NaN"), "{e}");
}

#[test]
fn a_damaged_newest_checkpoint_is_skipped_for_the_one_before() {
    let dir = tempfile::tempdir().unwrap();
    saved(dir.path(), 100);
    let newest = saved(dir.path(), 200);
    let model = newest.join("model.safetensors");
    let len = std::fs::metadata(&model).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&model)
        .unwrap()
        .set_len(len / 2)
        .unwrap();
    let (p, sac, meta) = checkpoint::load_newest(dir.path(), DeviceChoice::Cpu)
        .unwrap()
        .expect("one loads");
    assert!(p.ends_with("step-000000100"), "{}", p.display());
    assert_eq!((sac.updates, meta.updates), (100, 100));
    // Nothing loads: the error names the newest file.
    std::fs::write(p.join("meta.json"), "{").unwrap();
    let e = checkpoint::load_newest(dir.path(), DeviceChoice::Cpu)
        .err()
        .expect("none loads");
    assert!(e.to_string().contains("step-000000200"), "{e}");
    let empty = tempfile::tempdir().unwrap();
    assert!(
        checkpoint::load_newest(empty.path(), DeviceChoice::Cpu)
            .unwrap()
            .is_none()
    );
}

#[test]
fn a_full_disk_fails_the_checkpoint_cleanly_and_keeps_the_earlier_one() {
    let measure = tempfile::tempdir().unwrap();
    let size = std::fs::read_dir(saved(measure.path(), 1))
        .unwrap()
        .flatten()
        .map(|e| e.metadata().unwrap().len())
        .sum::<u64>();
    let root = tempfile::tempdir().unwrap();
    let mnt = root.path().join("disk");
    std::fs::create_dir(&mnt).unwrap();
    // Room for one checkpoint and a half: the second one runs out of space.
    let kib = (size * 3 / 2).div_ceil(4096) * 4;
    let Some(_disk) = deadend_common::testkit::SmallDisk::mount(&mnt, kib) else {
        return;
    };
    let dir = mnt.join("learner");
    let first = saved(&dir, 1);
    let mut sac = small();
    sac.updates = 2;
    let e = checkpoint::save(&sac, &dir, 2, None, BTreeMap::new())
        .expect_err("the second checkpoint does not fit");
    let text = e.to_string();
    assert!(
        text.contains(&*dir.to_string_lossy()) && text.contains("space"),
        "{text}"
    );
    let left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["step-000000001"], "no half-written folder is left");
    let (p, loaded, _) = checkpoint::load_newest(&dir, DeviceChoice::Cpu)
        .unwrap()
        .unwrap();
    assert_eq!((p, loaded.updates), (first.clone(), 1));
    // The same disk made read-only: an unwritable folder fails the same way.
    let remount = std::process::Command::new("mount")
        .args(["-o", "remount,ro"])
        .arg(&mnt)
        .status()
        .unwrap();
    assert!(remount.success(), "remount read-only refused");
    let e = checkpoint::save(&sac, &dir, 2, None, BTreeMap::new())
        .expect_err("a read-only folder takes no checkpoint");
    let text = e.to_string();
    assert!(
        text.contains(&*dir.to_string_lossy()) && text.contains("Read-only"),
        "{text}"
    );
    let (p, _, _) = checkpoint::load_newest(&dir, DeviceChoice::Cpu)
        .unwrap()
        .unwrap();
    assert_eq!(p, first);
}
