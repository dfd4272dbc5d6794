//! Scene-graph extraction settings: distance thresholds and which pairs get relations.

use serde::{Deserialize, Serialize};

/// Metres per foot, for the `paper-ft` preset.
const METRES_PER_FOOT: f64 = 0.3048;
/// Field of view of the `kinematic` preset (m, centre to centre): a vehicle 50 m away closing at
/// 10 m/s is five seconds from the ego.
const KINEMATIC_VISIBLE_M: f64 = 50.0;

/// Centre-to-centre distance thresholds in metres; the first that holds (`<=`) names the relation.
/// A threshold left out of a TOML table is the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DistanceThresholds {
    /// Upper bound of `near_collision`.
    pub near_collision: f64,
    /// Upper bound of `super_near`.
    pub super_near: f64,
    /// Upper bound of `very_near`.
    pub very_near: f64,
    /// Upper bound of `near`; directional relations exist only within it.
    pub near: f64,
    /// Upper bound of `visible`; objects further from the ego are not in the graph.
    pub visible: f64,
}

impl Default for DistanceThresholds {
    /// The paper's 4/7/10/16/25 as metres.
    fn default() -> Self {
        Self {
            near_collision: 4.0,
            super_near: 7.0,
            very_near: 10.0,
            near: 16.0,
            visible: 25.0,
        }
    }
}

impl DistanceThresholds {
    /// The thresholds in relation order (nearest first).
    pub fn as_array(&self) -> [f64; 5] {
        [
            self.near_collision,
            self.super_near,
            self.very_near,
            self.near,
            self.visible,
        ]
    }
}

/// Which object pairs get distance and directional relations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PairMode {
    /// Only ego <-> other pairs, as in the paper.
    #[default]
    Ego,
    /// Also every pair of non-ego objects within `visible` of each other.
    All,
}

/// Which lanes the three lane nodes (`Left Lane`, `Middle Lane`, `Right Lane`) stand for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LaneMode {
    /// Every lane left of the ego's lane is `Left Lane`, every lane right of it `Right Lane`, as
    /// in the paper (on a road of four lanes, vehicles two lanes apart share a lane node).
    #[default]
    Relative,
    /// Only the lanes next to the ego's lane; vehicles further out get no lane.
    Adjacent,
}

/// The fixed scales that bring the continuous node and edge attributes of the `kinematic` encoding
/// to about unit range (every attribute is its value divided by its scale); stored in the model
/// file with the graph configuration, so a model reads its clips as it was trained.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AttributeScales {
    /// Positions and gaps along the road (m).
    pub distance_m: f64,
    /// Lateral offsets and gaps, as a fraction of this (m); the lane width of a typical road.
    pub lateral_m: f64,
    /// Speeds and closing speeds along the road (m/s).
    pub speed_ms: f64,
    /// Lateral velocities and closing speeds across the road (m/s).
    pub lateral_speed_ms: f64,
    /// Longitudinal accelerations (m/s²).
    pub accel_ms2: f64,
    /// Time-to-collision cap and scale (s); a larger or undefined TTC reads as the cap.
    pub ttc_cap_s: f64,
    /// Time-headway cap and scale (s); a larger or undefined headway reads as the cap.
    pub headway_cap_s: f64,
    /// Vehicle lengths (m).
    pub length_m: f64,
    /// Vehicle widths (m).
    pub width_m: f64,
}

impl Default for AttributeScales {
    fn default() -> Self {
        Self {
            distance_m: 25.0,
            lateral_m: 3.5,
            speed_ms: 10.0,
            lateral_speed_ms: 1.0,
            accel_ms2: 3.0,
            ttc_cap_s: 10.0,
            headway_cap_s: 5.0,
            length_m: 5.0,
            width_m: 2.0,
        }
    }
}

impl AttributeScales {
    /// The scales in declaration order.
    pub fn as_array(&self) -> [f64; 9] {
        [
            self.distance_m,
            self.lateral_m,
            self.speed_ms,
            self.lateral_speed_ms,
            self.accel_ms2,
            self.ttc_cap_s,
            self.headway_cap_s,
            self.length_m,
            self.width_m,
        ]
    }
}

/// All settings of scene-graph extraction; a setting left out of a TOML file is the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphConfig {
    /// Distance thresholds in metres.
    #[serde(default)]
    pub thresholds: DistanceThresholds,
    /// Which pairs are related.
    #[serde(default)]
    pub pairs: PairMode,
    /// Which lanes the lane nodes stand for.
    #[serde(default)]
    pub lanes: LaneMode,
    /// Also add every `is_in` edge reversed (lane → vehicle, road → lane), so that messages reach
    /// a vehicle from its lane; the paper's edges run only vehicle → lane → road.
    #[serde(default)]
    pub is_in_both_ways: bool,
    /// Also relate the ego and every vehicle that shares one of its lanes by `same_lane`, both
    /// ways, so that the ego hears directly which vehicles are in its lanes.
    #[serde(default)]
    pub same_lane_relation: bool,
    /// Continuous attributes on every vehicle node and on every relation between two vehicles
    /// (gaps, closing speeds, time-to-collision, headway: see [`crate::graph::NODE_ATTRIBUTES`]
    /// and [`crate::graph::EDGE_ATTRIBUTES`]), with these scales; none in the paper's graphs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attributes: Option<AttributeScales>,
}

/// A graph configuration that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The TOML text did not parse into a configuration.
    #[error("graph config: {0}")]
    Toml(String),
    /// The thresholds are not finite, positive and strictly increasing.
    #[error("graph config: thresholds must be finite, > 0 and strictly increasing, got {0:?}")]
    Thresholds([f64; 5]),
    /// An attribute scale is not finite and positive.
    #[error("graph config: attribute scales must be finite and > 0, got {0:?}")]
    Scales([f64; 9]),
    /// No preset of that name.
    #[error("unknown graph preset {0:?}; expected `paper`, `paper-ft` or `kinematic`")]
    UnknownPreset(String),
}

impl Default for GraphConfig {
    fn default() -> Self {
        Self::paper()
    }
}

impl GraphConfig {
    /// The paper's thresholds 4/7/10/16/25 read as metres, as its released code applied them.
    pub fn paper() -> Self {
        Self {
            thresholds: DistanceThresholds::default(),
            pairs: PairMode::Ego,
            lanes: LaneMode::Relative,
            is_in_both_ways: false,
            same_lane_relation: false,
            attributes: None,
        }
    }

    /// Beyond the paper: the graphs of [`Self::paper`] over a wider field of view (50 m), with
    /// lane nodes for the adjacent lanes only and the continuous attributes of [`AttributeScales`]
    /// on vehicles and their relations (chosen on validation data against relative lanes, a
    /// `same_lane` relation and a 25 m field of view: see `docs/model-card.md`).
    pub fn kinematic() -> Self {
        Self {
            thresholds: DistanceThresholds {
                visible: KINEMATIC_VISIBLE_M,
                ..DistanceThresholds::default()
            },
            lanes: LaneMode::Adjacent,
            attributes: Some(AttributeScales::default()),
            ..Self::paper()
        }
    }

    /// The paper's thresholds read as feet, as its text states, converted to metres.
    pub fn paper_ft() -> Self {
        let [a, b, c, d, e] = Self::paper().thresholds.as_array().map(|t| t * METRES_PER_FOOT);
        let thresholds = DistanceThresholds {
            near_collision: a,
            super_near: b,
            very_near: c,
            near: d,
            visible: e,
        };
        Self {
            thresholds,
            ..Self::paper()
        }
    }

    /// A preset by name: `paper`, `paper-ft` or `kinematic`.
    pub fn preset(name: &str) -> Result<Self, ConfigError> {
        match name {
            "paper" => Ok(Self::paper()),
            "paper-ft" => Ok(Self::paper_ft()),
            "kinematic" => Ok(Self::kinematic()),
            other => Err(ConfigError::UnknownPreset(other.to_owned())),
        }
    }

    /// Parses and checks a TOML configuration (`pairs = "all"`, `lanes = "adjacent"`,
    /// `is_in_both_ways = true`, `same_lane_relation = true`, `[thresholds]` table).
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let config: Self = toml::from_str(text).map_err(|e| ConfigError::Toml(e.to_string()))?;
        config.checked()
    }

    /// Returns the configuration if its thresholds are usable.
    pub fn checked(self) -> Result<Self, ConfigError> {
        let t = self.thresholds.as_array();
        let increasing = t.windows(2).all(|w| w[0] < w[1]);
        if !(t.iter().all(|v| v.is_finite() && *v > 0.0) && increasing) {
            return Err(ConfigError::Thresholds(t));
        }
        if let Some(scales) = self.attributes {
            let values = scales.as_array();
            if !values.iter().all(|v| v.is_finite() && *v > 0.0) {
                return Err(ConfigError::Scales(values));
            }
        }
        Ok(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_configs_serialise_without_attributes_and_kinematic_round_trips() {
        let paper = serde_json::to_string(&GraphConfig::paper()).unwrap();
        assert!(!paper.contains("attributes"), "{paper}");
        let kinematic = GraphConfig::kinematic();
        let text = serde_json::to_string(&kinematic).unwrap();
        assert_eq!(serde_json::from_str::<GraphConfig>(&text).unwrap(), kinematic);
        let toml = "[attributes]\nspeed_ms = 5.0\n";
        let parsed = GraphConfig::from_toml_str(toml).unwrap();
        assert_eq!(parsed.attributes.unwrap().speed_ms, 5.0);
        assert_eq!(
            parsed.attributes.unwrap().distance_m,
            25.0,
            "left-out scales are the defaults"
        );
        let spelled_out = "lanes = \"adjacent\"\n[thresholds]\nvisible = 50.0\n[attributes]\n";
        assert_eq!(GraphConfig::from_toml_str(spelled_out).unwrap(), kinematic);
        let bad = GraphConfig::from_toml_str("[attributes]\nttc_cap_s = 0.0\n");
        assert!(matches!(bad, Err(ConfigError::Scales(_))), "{bad:?}");
    }

    #[test]
    fn toml_round_trip_and_checks() {
        let text = "pairs = \"all\"\n[thresholds]\nnear_collision = 1.0\nsuper_near = 2.0\nvery_near = 3.0\nnear = 4.0\nvisible = 5.0\n";
        let config = GraphConfig::from_toml_str(text).unwrap();
        assert_eq!(config.pairs, PairMode::All);
        assert_eq!(config.lanes, LaneMode::Relative, "the paper's lanes unless asked");
        assert!(!config.is_in_both_ways && !config.same_lane_relation);
        let options = "lanes = \"adjacent\"\nis_in_both_ways = true\nsame_lane_relation = true\n";
        let adjacent = GraphConfig::from_toml_str(&format!("{options}{text}")).unwrap();
        assert_eq!(adjacent.lanes, LaneMode::Adjacent);
        assert!(adjacent.is_in_both_ways && adjacent.same_lane_relation);
        assert_eq!(config.thresholds.visible, 5.0);
        let bad = text.replace("near = 4.0", "near = 2.5");
        assert!(matches!(
            GraphConfig::from_toml_str(&bad),
            Err(ConfigError::Thresholds(_))
        ));
        let unknown = format!("{text}extra = 1\n");
        let err = GraphConfig::from_toml_str(&unknown).unwrap_err().to_string();
        assert!(err.contains("unknown field `extra`"), "{err}");
    }

    #[test]
    fn left_out_settings_are_the_papers() {
        let lanes_only = GraphConfig::from_toml_str("lanes = \"adjacent\"\n").unwrap();
        assert_eq!(
            lanes_only,
            GraphConfig {
                lanes: LaneMode::Adjacent,
                ..GraphConfig::paper()
            }
        );
        assert_eq!(GraphConfig::from_toml_str("").unwrap(), GraphConfig::paper());
        let near = GraphConfig::from_toml_str("[thresholds]\nnear = 15.0\n").unwrap();
        assert_eq!(near.thresholds.as_array(), [4.0, 7.0, 10.0, 15.0, 25.0]);
        let unordered = GraphConfig::from_toml_str("[thresholds]\nnear = 30.0\n");
        assert!(matches!(unordered, Err(ConfigError::Thresholds(_))), "{unordered:?}");
    }

    #[test]
    fn feet_preset_converts() {
        let ft = GraphConfig::paper_ft();
        assert!((ft.thresholds.visible - 7.62).abs() < 1e-12);
        assert!((ft.thresholds.near_collision - 1.2192).abs() < 1e-12);
        assert_eq!(GraphConfig::preset("paper").unwrap(), GraphConfig::paper());
        assert_eq!(GraphConfig::preset("kinematic").unwrap(), GraphConfig::kinematic());
        assert!(GraphConfig::preset("metric").is_err());
    }
}
