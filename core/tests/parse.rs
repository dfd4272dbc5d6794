//! Malformed input: every listed error gets a message naming file, line, clip and field.

mod common;

use common::SAMPLE;
use scenerisk_core::{ClipReader, ReadError, parse_clip_line};
use serde_json::{Value, json};

/// The sample clip as a JSON value, to mutate.
fn sample() -> Value {
    serde_json::from_str(SAMPLE.trim()).unwrap()
}

/// The error lines reported for `line` read as line 17 of `clips.jsonl`.
fn errors_of(line: &str) -> Vec<String> {
    let err = parse_clip_line("clips.jsonl", 17, line).expect_err("the line must be rejected");
    err.to_string().lines().map(str::to_owned).collect()
}

/// Like [`errors_of`] for a mutated sample.
fn errors(mutate: impl FnOnce(&mut Value)) -> Vec<String> {
    let mut clip = sample();
    mutate(&mut clip);
    errors_of(&clip.to_string())
}

const AT: &str = "clips.jsonl:17 (clip sample-0001)";

#[test]
fn sample_is_valid() {
    let clip = parse_clip_line("sample.jsonl", 1, SAMPLE.trim()).unwrap();
    assert_eq!(clip.frames.len(), 12);
    assert_eq!(clip.ratings.as_deref(), Some(&[1, 1, 0, 2, -1][..]));
}

#[test]
fn non_finite_numbers_are_named_by_field_path() {
    for literal in ["NaN", "Infinity", "-Infinity", "1e999", "-1e400"] {
        let mut clip = sample();
        clip["frames"][3]["objects"][2]["x"] = json!("@");
        let line = clip.to_string().replace("\"@\"", literal);
        assert_eq!(
            errors_of(&line),
            [format!("{AT}: frames[3].objects[2].x: not a finite number")],
            "{literal}"
        );
    }
    let line = sample().to_string().replace("\"fps\":10", "\"fps\":NaN");
    assert_eq!(errors_of(&line), [format!("{AT}: fps: not a finite number")]);
}

#[test]
fn non_finite_numbers_in_text_and_free_form_fields_are_named_by_field_path() {
    let mut clip = sample();
    clip["source"] = json!("@source");
    clip["metrics"] = json!({"min_ttc_s": "@ttc"});
    let line = clip
        .to_string()
        .replace("\"@source\"", "NaN")
        .replace("\"@ttc\"", "-Infinity");
    assert_eq!(
        errors_of(&line),
        [
            format!("{AT}: metrics.min_ttc_s: not a finite number"),
            format!("{AT}: source: expected a string, found a non-finite number"),
        ]
    );
}

#[test]
fn non_finite_numbers_in_free_form_fields_are_capped_like_other_problems() {
    let mut clip = sample();
    let metrics: serde_json::Map<String, serde_json::Value> =
        (0..30).map(|i| (format!("m{i:02}"), json!("@"))).collect();
    clip["metrics"] = serde_json::Value::Object(metrics);
    let line = clip.to_string().replace("\"@\"", "NaN");
    let errors = errors_of(&line);
    assert_eq!(errors.len(), 21, "{errors:?}");
    assert_eq!(errors[0], format!("{AT}: metrics.m00: not a finite number"));
    assert!(
        errors[20].ends_with("... and 10 more problems in this clip"),
        "{}",
        errors[20]
    );
}

#[test]
fn non_finite_inside_strings_is_left_alone() {
    let mut clip = sample();
    clip["source"] = json!("NaN Infinity 1e999 \"quoted\"");
    let clip = parse_clip_line("clips.jsonl", 1, &clip.to_string()).unwrap();
    assert_eq!(clip.source, "NaN Infinity 1e999 \"quoted\"");
}

#[test]
fn fps_must_be_positive() {
    let got = errors(|c| c["fps"] = json!(0.0));
    assert_eq!(got, [format!("{AT}: fps: must be > 0, got 0")]);
    let got = errors(|c| c["fps"] = json!(-5));
    assert_eq!(got, [format!("{AT}: fps: must be > 0, got -5")]);
}

#[test]
fn ego_missing_from_a_frame() {
    let got = errors(|c| {
        c["frames"][4]["objects"].as_array_mut().unwrap().remove(0);
    });
    assert_eq!(
        got,
        [format!(
            "{AT}: frames[4].objects: ego \"ego\" is missing from this frame"
        )]
    );
}

#[test]
fn duplicate_object_ids() {
    let got = errors(|c| c["frames"][2]["objects"][3]["id"] = json!("car-1"));
    assert_eq!(
        got,
        [format!(
            "{AT}: frames[2].objects[3].id: duplicate object id \"car-1\" in this frame"
        )]
    );
}

#[test]
fn unknown_class() {
    let got = errors(|c| c["frames"][0]["objects"][1]["class"] = json!("bus"));
    assert_eq!(got.len(), 1);
    assert!(
        got[0].starts_with(&format!(
            "{AT}: frames[0].objects[1].class: unknown variant `bus`, expected one of `car`"
        )),
        "{got:?}"
    );
}

#[test]
fn time_must_increase() {
    let got = errors(|c| c["frames"][5]["t"] = json!(0.4));
    assert_eq!(
        got,
        [format!(
            "{AT}: frames[5].t: must be greater than the previous frame's t (0.4), got 0.4"
        )]
    );
}

#[test]
fn empty_frames() {
    let got = errors(|c| c["frames"] = json!([]));
    assert_eq!(got, [format!("{AT}: frames: must hold at least one frame")]);
}

#[test]
fn lane_ids_must_exist() {
    let got = errors(|c| c["frames"][1]["objects"][2]["lane_id"] = json!(9));
    assert_eq!(
        got,
        [format!(
            "{AT}: frames[1].objects[2].lane_id: lane 9 is not in `lanes` (known: [1, 2, 3])"
        )]
    );
}

#[test]
fn ratings_must_be_on_the_scale() {
    let got = errors(|c| c["ratings"] = json!([1, 3, -2, -3]));
    assert_eq!(
        got,
        [
            format!("{AT}: ratings[1]: must be an integer in -2..=2, got 3"),
            format!("{AT}: ratings[3]: must be an integer in -2..=2, got -3")
        ]
    );
    let got = errors(|c| c["ratings"] = json!([0.5]));
    assert_eq!(
        got,
        [format!(
            "{AT}: ratings[0]: invalid type: floating point `0.5`, expected i8"
        )]
    );
}

#[test]
fn several_problems_are_reported_together() {
    let got = errors(|c| {
        c["fps"] = json!(0);
        c["frames"][0]["objects"][1]["width"] = json!(-1.0);
        c["label"] = json!(2);
    });
    assert_eq!(
        got,
        [
            format!("{AT}: fps: must be > 0, got 0"),
            format!("{AT}: frames[0].objects[1].width: must be > 0, got -1"),
            format!("{AT}: label: must be 0 (safe) or 1 (risky), got 2"),
        ]
    );
}

#[test]
fn missing_fields_wrong_types_and_bad_json() {
    let got = errors(|c| {
        c.as_object_mut().unwrap().remove("ego_id");
    });
    assert_eq!(got, [format!("{AT}: missing field `ego_id`")]);
    let got = errors(|c| c["frames"][0]["objects"][0]["y"] = json!("left"));
    assert_eq!(
        got,
        [format!(
            "{AT}: frames[0].objects[0].y: invalid type: string \"left\", expected f64"
        )]
    );
    let got = errors_of("{\"clip_id\": \"x\", ");
    assert_eq!(got.len(), 1);
    assert!(
        got[0].starts_with("clips.jsonl:17: invalid JSON: EOF while parsing"),
        "{got:?}"
    );
}

#[test]
fn optional_fields_may_be_null_or_absent_and_extra_keys_are_ignored() {
    let mut clip = sample();
    let obj = clip.as_object_mut().unwrap();
    for key in ["label", "risk_score", "ratings", "metrics"] {
        obj.remove(key);
    }
    obj.insert("future_field".into(), json!({"anything": [1, 2]}));
    clip["frames"][0]["objects"][1]["lane_id"] = Value::Null;
    let parsed = parse_clip_line("clips.jsonl", 1, &clip.to_string()).unwrap();
    assert_eq!(parsed.label, None);
    assert_eq!(parsed.frames[0].objects[1].lane_id, None);
}

#[test]
fn every_prefix_of_a_clip_is_an_error_not_a_panic() {
    let line = SAMPLE.trim();
    for end in (0..line.len()).step_by(7) {
        assert!(
            parse_clip_line("clips.jsonl", 1, &line[..end]).is_err(),
            "prefix of length {end} parsed"
        );
    }
}

#[test]
fn the_reader_reports_every_bad_line_and_keeps_going() {
    let good = SAMPLE.trim();
    let bad = good.replace("\"fps\":10", "\"fps\":-1");
    let text = format!("{good}\n\n{bad}\nnot json\n{good}\n");
    let results: Vec<_> = ClipReader::new("mix.jsonl", text.as_bytes()).collect();
    assert_eq!(results.len(), 4, "blank lines are skipped");
    assert!(results[0].is_ok() && results[3].is_ok());
    let message = |r: &Result<_, ReadError>| r.as_ref().err().map(ToString::to_string).unwrap_or_default();
    assert_eq!(
        message(&results[1]),
        "mix.jsonl:3 (clip sample-0001): fps: must be > 0, got -1"
    );
    assert!(
        message(&results[2]).starts_with("mix.jsonl:4: invalid JSON: expected ident"),
        "{}",
        message(&results[2])
    );
}

#[test]
fn frame_images_round_trip_and_bad_ones_are_named() {
    let mut clip = sample();
    clip["frames"][2]["image"] = json!({"url": "frames/000003.jpg", "boxes": {"car-1": [10.0, 20.0, 30.5, 18.0]}});
    let parsed = parse_clip_line("clips.jsonl", 1, &clip.to_string()).unwrap();
    let image = parsed.frames[2].image.as_ref().unwrap();
    assert_eq!(
        (image.url.as_str(), image.boxes["car-1"]),
        ("frames/000003.jpg", [10.0, 20.0, 30.5, 18.0])
    );
    assert_eq!(parsed.frames[0].image, None, "optional");
    let again = parse_clip_line("clips.jsonl", 1, &parsed.to_json_line()).unwrap();
    assert_eq!(again, parsed, "written back unchanged");
    assert!(
        !parse_clip_line("c", 1, SAMPLE.trim())
            .unwrap()
            .to_json_line()
            .contains("image")
    );
    let found = errors(|c| {
        c["frames"][2]["image"] = json!({"url": " ", "boxes": {
            "car-1": [0.0, 0.0, 0.0, 5.0], "ghost": [0.0, 0.0, 1.0, 1.0]}});
    });
    assert_eq!(
        found,
        [
            format!("{AT}: frames[2].image.url: must not be empty"),
            format!("{AT}: frames[2].image.boxes.car-1: box width and height must be > 0, got 0 × 5"),
            format!("{AT}: frames[2].image.boxes.ghost: no object \"ghost\" in this frame"),
        ]
    );
    let found = errors(|c| c["frames"][1]["image"] = json!({"boxes": {}}));
    assert_eq!(found, [format!("{AT}: frames[1].image: missing field `url`")]);
}
