//! CARLA raw clip folders → clips: axes, units, lanes, label, and bad frames.

use scenerisk_core::import::carla::{CarlaConfig, CarlaFolder, class_of_name, import_folder};
use scenerisk_core::import::{OnError, Rows};
use scenerisk_core::validate::validate_clip;
use scenerisk_core::{GraphConfig, ObjectClass, SceneGraph};

const LEFT: &str = include_str!("fixtures/carla/left_change/scene_raw/100-103.json");
const BAD: &str = include_str!("fixtures/carla/bad_frame/scene_raw/100-103.json");

fn folder<'a>(name: &'a str, json: &'a str, label: &'a str, ignore: &'a str) -> CarlaFolder<'a> {
    CarlaFolder {
        name,
        scene_raw: vec![(format!("{name}/scene_raw/100-103.json"), json)],
        label: Some((format!("{name}/label.txt"), label)),
        ignore: Some(ignore),
    }
}

#[test]
fn left_change_converts_axes_units_lanes_and_label() {
    let f = folder("left_change", LEFT, "0.75, 4\n", "0\n");
    let out = import_folder(&f, &CarlaConfig::default(), &mut Rows::new(OnError::Stop)).unwrap();
    let clip = out.clip;
    assert!(!out.ignored);
    assert_eq!(validate_clip(&clip), vec![]);
    assert_eq!(
        (clip.label, clip.risk_score, clip.ratings.clone()),
        (Some(1), Some(0.75), None)
    );
    assert_eq!(clip.metrics.as_ref().unwrap()["n_ratings"], 4);
    assert_eq!(clip.frames.len(), 4);
    assert!((clip.frames[3].t - 0.3).abs() < 1e-12);
    // CARLA y = 10.5 (smaller y = to the left of a driver heading +x) becomes y = +3.5.
    let lanes: Vec<(i64, f64)> = clip.lanes.iter().map(|l| (l.id, l.y_center_m)).collect();
    assert_eq!(lanes, vec![(-3, -3.5), (-2, 0.0), (-1, 3.5)]);
    assert_eq!(clip.lane_width_m, 3.5);
    let ego = clip.ego_in(1).unwrap();
    assert!((ego.x - 2.0).abs() < 1e-12 && (ego.y - 0.4).abs() < 1e-12);
    assert!(
        (ego.heading - 5f64.to_radians()).abs() < 1e-12,
        "yaw -5° is a left turn"
    );
    assert!((ego.speed - 404f64.sqrt()).abs() < 1e-12);
    let lead = clip.frames[0].object("231").unwrap();
    assert_eq!(
        (lead.x, lead.y, lead.lane_id, lead.class),
        (15.0, 3.5, Some(-1), ObjectClass::Car)
    );
    assert_eq!(clip.frames[0].object("232").unwrap().class, ObjectClass::Truck);
    // In the last frame the lead car is 15.7 m away: `near`, the ego (y = 1.6) straddles its lane and the lead's.
    let graph = SceneGraph::of_frame(&clip, 3, &GraphConfig::paper()).unwrap();
    let triples = graph.triples();
    assert!(triples.contains(&("231".into(), "near", "ego".into())), "{triples:?}");
    assert!(
        triples.contains(&("231".into(), "is_in", "Left Lane".into())),
        "{triples:?}"
    );
    assert!(
        triples.contains(&("ego".into(), "is_in", "Left Lane".into())),
        "straddling: {triples:?}"
    );
    assert!(
        triples.contains(&("ego".into(), "is_in", "Middle Lane".into())),
        "straddling: {triples:?}"
    );
}

#[test]
fn a_road_along_carla_minus_y_is_turned_to_plus_x() {
    // Heading "north" on screen: CARLA yaw -90°, moving towards -y; an actor 10 m ahead and
    // 3.5 m to the driver's left (CARLA -x).
    let json = r#"{"7": {"ego": {"location": {"x": 0, "y": 0, "z": 0}, "rotation": {"yaw": -90, "roll": 0, "pitch": 0}, "velocity": {"x": 0, "y": -10, "z": 0}},
        "actors": {"5": {"location": {"x": -3.5, "y": -10, "z": 0}, "rotation": {"yaw": -90, "roll": 0, "pitch": 0}, "velocity_abs": 36, "name": "Kawasaki Ninja"}}}}"#;
    let f = CarlaFolder {
        name: "north",
        scene_raw: vec![("n.json".into(), json)],
        label: None,
        ignore: None,
    };
    let clip = import_folder(&f, &CarlaConfig::default(), &mut Rows::default())
        .unwrap()
        .clip;
    let o = clip.frames[0].object("5").unwrap();
    assert!((o.x - 10.0).abs() < 1e-9 && (o.y - 3.5).abs() < 1e-9, "{o:?}");
    assert!(o.heading.abs() < 1e-9 && (o.speed - 10.0).abs() < 1e-12);
    assert_eq!(o.class, ObjectClass::Motorcycle);
    assert_eq!(clip.lanes.len(), 5, "no lane info: five default lanes");
    assert_eq!(clip.label, None);
}

#[test]
fn a_bad_frame_stops_with_file_and_line_or_is_skipped() {
    let f = folder("bad_frame", BAD, "-0.5, 3", "1");
    let err = import_folder(&f, &CarlaConfig::default(), &mut Rows::new(OnError::Stop)).unwrap_err();
    // serde reports a missing field where its object closes: actor 231's closing brace.
    assert_eq!(
        err.to_string(),
        "bad_frame/scene_raw/100-103.json:477: frame 102: actors.231: missing field `location`"
    );
    let mut rows = Rows::new(OnError::Skip);
    let out = import_folder(&f, &CarlaConfig::default(), &mut rows).unwrap();
    assert_eq!(rows.skipped, vec![err]);
    assert_eq!(out.clip.frames.len(), 3);
    assert!(out.ignored);
    assert_eq!((out.clip.label, out.clip.risk_score), (Some(0), Some(-0.5)));
}

#[test]
fn bad_label_and_bad_json_name_their_line() {
    let f = folder("left_change", LEFT, "risky", "0");
    let err = import_folder(&f, &CarlaConfig::default(), &mut Rows::default()).unwrap_err();
    assert_eq!(
        err.to_string(),
        "left_change/label.txt:1: expected \"<mean>, <n>\", got \"risky\""
    );
    let broken = LEFT.replacen("\"name\": \"Audi A2\",", "\"name\": \"Audi A2\"", 1);
    let f = folder("broken", &broken, "0, 1", "0");
    let err = import_folder(&f, &CarlaConfig::default(), &mut Rows::new(OnError::Skip)).unwrap_err();
    assert!(err.to_string().starts_with("broken/scene_raw/100-103.json:"), "{err}");
    assert!(err.message.starts_with("invalid JSON: expected `,` or `}`"), "{err}");
}

#[test]
fn display_names_map_to_classes() {
    assert_eq!(class_of_name("Tesla Model3"), ObjectClass::Car);
    assert_eq!(class_of_name("Mercedes-Benz Sprinter"), ObjectClass::Truck);
    assert_eq!(class_of_name("Harley-Davidson Low Rider"), ObjectClass::Motorcycle);
    assert_eq!(class_of_name("Bh Crossbike"), ObjectClass::Bicycle);
}
