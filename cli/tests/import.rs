//! `scenerisk import`, `calibrate` and `image-clip` end to end on the core fixtures.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const FIXTURES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../core/tests/fixtures");

fn scenerisk(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_scenerisk"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// A fresh scratch folder under the target dir.
fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn lines(path: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn import_carla_writes_valid_clips_and_leaves_ignored_folders_out() {
    let out = scratch("carla").join("nested/clips.jsonl");
    let (good, bad) = (
        format!("{FIXTURES}/carla/left_change"),
        format!("{FIXTURES}/carla/bad_frame"),
    );
    let run = scenerisk(&[
        "import",
        "carla",
        &good,
        &bad,
        "--on-error",
        "skip",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let stderr = text(&run.stderr);
    assert!(
        stderr.contains("bad_frame/scene_raw/100-103.json:477: frame 102: actors.231: missing field `location`"),
        "{stderr}"
    );
    assert!(stderr.contains("bad_frame: ignore.txt says 1: left out"), "{stderr}");
    let clips = lines(&out);
    assert_eq!(clips.len(), 1);
    assert_eq!(
        (clips[0]["clip_id"].as_str(), clips[0]["label"].as_u64()),
        (Some("left_change"), Some(1))
    );
    let validate = scenerisk(&["validate", out.to_str().unwrap()]);
    assert_eq!(text(&validate.stdout), "1 clips checked: 1 valid, 0 invalid\n");
    // The default is to stop at the first bad row, writing nothing.
    let stop_out = out.with_file_name("stop.jsonl");
    let stop = scenerisk(&["import", "carla", &bad, "--out", stop_out.to_str().unwrap()]);
    assert!(!stop.status.success());
    assert!(text(&stop.stderr).starts_with("error: "), "{}", text(&stop.stderr));
    assert!(!stop_out.exists());
}

#[test]
fn import_highd_cuts_one_clip_per_lane_change() {
    let out = scratch("highd").join("clips.jsonl");
    let dir = format!("{FIXTURES}/highd");
    let run = scenerisk(&[
        "import",
        "highd",
        "--tracks",
        &format!("{dir}/tracks.csv"),
        "--meta",
        &format!("{dir}/tracksMeta.csv"),
        "--recording-meta",
        &format!("{dir}/recordingMeta.csv"),
        "--frames",
        "20",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let clips = lines(&out);
    let ids: Vec<&str> = clips.iter().map(|c| c["clip_id"].as_str().unwrap()).collect();
    assert_eq!(ids, ["highd-1-1-60", "highd-1-3-61"]);
    assert_eq!(clips[0]["frames"].as_array().unwrap().len(), 20);
    let graph = scenerisk(&[
        "graph",
        out.to_str().unwrap(),
        "--clip",
        "highd-1-1-60",
        "--frame",
        "10",
    ]);
    assert!(graph.status.success(), "{}", text(&graph.stderr));
    assert!(text(&graph.stdout).contains("\"relation\":\"is_in\""));
}

#[test]
fn calibrate_then_image_clip_from_coco_and_yolo() {
    let dir = scratch("image");
    let cam = dir.join("cam.toml");
    // Four road points of the synthetic 1280×720 camera (f 1000, h 1.4 m, pitch 2°).
    let run = scenerisk(&[
        "calibrate",
        "--pinhole",
        "--focal-px",
        "1000",
        "--height-m",
        "1.4",
        "--pitch-deg",
        "2",
        "--cx",
        "640",
        "--cy",
        "360",
        "--out",
        cam.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    assert!(std::fs::read_to_string(&cam).unwrap().contains("model = \"pinhole\""));
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    for i in 0..3 {
        std::fs::write(frames.join(format!("{i:06}.png")), png_header(1280, 720)).unwrap();
    }
    // A car 20 m ahead in the ego's lane: its near end at 17.75 m is pixel row 403.8.
    let coco = dir.join("dets.json");
    std::fs::write(
        &coco,
        r#"[{"image_id": 0, "category": "car", "bbox": [590, 330, 100, 74], "score": 0.9},
        {"image_id": 1, "category": "car", "bbox": [590, 330, 100, 74], "score": 0.9},
        {"image_id": 2, "category": "car", "bbox": [590, 330, 100, 74], "score": 0.3},
        {"file_name": "000002.png", "category": "dog", "bbox": [0, 0, 10, 10], "score": 0.9}]"#,
    )
    .unwrap();
    let out = dir.join("clip.jsonl");
    let args = |det: &Path, format: &str| {
        vec![
            "image-clip".to_owned(),
            "--frames".into(),
            frames.display().to_string(),
            "--detections".into(),
            det.display().to_string(),
            "--format".into(),
            format.into(),
            "--camera".into(),
            cam.display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let run = Command::new(env!("CARGO_BIN_EXE_scenerisk"))
        .args(args(&coco, "coco"))
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", text(&run.stderr));
    assert!(
        text(&run.stdout).contains("3 frames, 4 detections: 2 kept in 1 tracks; dropped 1 low score, 1 unmapped class"),
        "{}",
        text(&run.stdout)
    );
    let clip = &lines(&out)[0];
    let car = &clip["frames"][0]["objects"][1];
    assert!(
        (car["x"].as_f64().unwrap() - 20.0).abs() < 0.1 && car["y"].as_f64().unwrap().abs() < 0.1,
        "{car}"
    );
    assert!(clip["frames"][0].get("image").is_none(), "no images unless asked");
    // With --image-url-prefix every frame carries its image and the kept detector boxes.
    let mut with_images = args(&coco, "coco");
    with_images.extend(["--image-url-prefix", "/media/drive/"].map(String::from));
    let run = Command::new(env!("CARGO_BIN_EXE_scenerisk"))
        .args(with_images)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", text(&run.stderr));
    let frames_out = lines(&out)[0]["frames"].clone();
    let id = frames_out[0]["objects"][1]["id"].as_str().unwrap().to_owned();
    assert_eq!(
        frames_out[0]["image"],
        serde_json::json!({"url": "/media/drive/000000.png", "boxes": {id: [590.0, 330.0, 100.0, 74.0]}})
    );
    assert_eq!(
        frames_out[2]["image"],
        serde_json::json!({"url": "/media/drive/000002.png"}),
        "the low-score box is not drawn"
    );
    // The same box as a YOLO line (normalised centre and size), one bad line skipped.
    let yolo = dir.join("labels");
    std::fs::create_dir_all(&yolo).unwrap();
    std::fs::write(
        yolo.join("000000.txt"),
        "2 0.5 0.509722 0.078125 0.102778 0.9\n2 0.5 oops 0.1 0.1\n",
    )
    .unwrap();
    let mut yolo_args = args(&yolo, "yolo");
    yolo_args.extend(["--class-map", "yolo-ids", "--on-error", "skip"].map(String::from));
    let run = Command::new(env!("CARGO_BIN_EXE_scenerisk"))
        .args(yolo_args)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", text(&run.stderr));
    assert!(
        text(&run.stderr).contains("labels/000000.txt:2: cy: not a number: \"oops\""),
        "{}",
        text(&run.stderr)
    );
    let yolo_car = lines(&out)[0]["frames"][0]["objects"][1].clone();
    assert!(
        (yolo_car["x"].as_f64().unwrap() - car["x"].as_f64().unwrap()).abs() < 0.05,
        "{yolo_car} vs {car}"
    );
}

/// The first bytes of a PNG of the given size: enough for `imagesize`.
fn png_header(width: u32, height: u32) -> Vec<u8> {
    let mut bytes = vec![0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a, 0, 0, 0, 13];
    bytes.extend(b"IHDR");
    bytes.extend(width.to_be_bytes());
    bytes.extend(height.to_be_bytes());
    bytes.extend([8, 6, 0, 0, 0, 0, 0, 0, 0]);
    bytes
}
