//! The fixed vocabularies of scene graphs: node types and relations, with stable integer ids.
//!
//! These ids are part of the model file format: never reorder, only append.

use serde::{Deserialize, Serialize};

use crate::clip::ObjectClass;

/// The type of a scene-graph node; `id()` is its column in the one-hot node features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeType {
    /// The ego vehicle.
    Ego,
    /// A car other than the ego.
    Car,
    /// A truck or bus.
    Truck,
    /// A motorcycle.
    Motorcycle,
    /// A bicycle.
    Bicycle,
    /// A pedestrian.
    Pedestrian,
    /// A lane node (`Left Lane`, `Middle Lane`, `Right Lane`).
    Lane,
    /// The road node.
    Road,
}

impl NodeType {
    /// Every node type in one-hot order.
    pub const ALL: [NodeType; 8] = [
        Self::Ego,
        Self::Car,
        Self::Truck,
        Self::Motorcycle,
        Self::Bicycle,
        Self::Pedestrian,
        Self::Lane,
        Self::Road,
    ];

    /// Number of node types (width of the one-hot features).
    pub const COUNT: usize = Self::ALL.len();

    /// Stable integer id (one-hot column).
    pub fn id(self) -> usize {
        self as usize
    }

    /// The snake_case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ego => "ego",
            Self::Car => "car",
            Self::Truck => "truck",
            Self::Motorcycle => "motorcycle",
            Self::Bicycle => "bicycle",
            Self::Pedestrian => "pedestrian",
            Self::Lane => "lane",
            Self::Road => "road",
        }
    }

    /// The node type of a non-ego object of class `class`.
    pub fn of_class(class: ObjectClass) -> Self {
        match class {
            ObjectClass::Car => Self::Car,
            ObjectClass::Truck => Self::Truck,
            ObjectClass::Motorcycle => Self::Motorcycle,
            ObjectClass::Bicycle => Self::Bicycle,
            ObjectClass::Pedestrian => Self::Pedestrian,
        }
    }
}

/// A directed relation "subject REL object"; `id()` is its stable integer id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Relation {
    /// Centre distance <= the `near_collision` threshold (id 0).
    NearCollision,
    /// Centre distance <= `super_near` (id 1).
    SuperNear,
    /// Centre distance <= `very_near` (id 2).
    VeryNear,
    /// Centre distance <= `near` (id 3).
    Near,
    /// Centre distance <= `visible` (id 4).
    Visible,
    /// Subject lies [0°, 45°) counter-clockwise from the object's heading (id 5).
    FrontLeft,
    /// [45°, 90°) (id 6).
    LeftFront,
    /// [90°, 135°) (id 7).
    LeftRear,
    /// [135°, 180°) (id 8).
    RearLeft,
    /// [180°, 225°) (id 9).
    RearRight,
    /// [225°, 270°) (id 10).
    RightRear,
    /// [270°, 315°) (id 11).
    RightFront,
    /// [315°, 360°) (id 12).
    FrontRight,
    /// Vehicle is in a lane, or lane is in the road (id 13).
    IsIn,
    /// Subject shares a lane with the object, between the ego and a vehicle, both ways; only with
    /// the graph option `same_lane_relation` (id 14).
    SameLane,
}

impl Relation {
    /// Every relation in id order.
    pub const ALL: [Relation; 15] = [
        Self::NearCollision,
        Self::SuperNear,
        Self::VeryNear,
        Self::Near,
        Self::Visible,
        Self::FrontLeft,
        Self::LeftFront,
        Self::LeftRear,
        Self::RearLeft,
        Self::RearRight,
        Self::RightRear,
        Self::RightFront,
        Self::FrontRight,
        Self::IsIn,
        Self::SameLane,
    ];

    /// Number of relations.
    pub const COUNT: usize = Self::ALL.len();

    /// The distance relations, nearest first.
    pub const DISTANCE: [Relation; 5] = [
        Self::NearCollision,
        Self::SuperNear,
        Self::VeryNear,
        Self::Near,
        Self::Visible,
    ];

    /// The directional relations, in 45° sectors counter-clockwise from straight ahead.
    pub const DIRECTION: [Relation; 8] = [
        Self::FrontLeft,
        Self::LeftFront,
        Self::LeftRear,
        Self::RearLeft,
        Self::RearRight,
        Self::RightRear,
        Self::RightFront,
        Self::FrontRight,
    ];

    /// Stable integer id.
    pub fn id(self) -> usize {
        self as usize
    }

    /// The snake_case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::NearCollision => "near_collision",
            Self::SuperNear => "super_near",
            Self::VeryNear => "very_near",
            Self::Near => "near",
            Self::Visible => "visible",
            Self::FrontLeft => "front_left",
            Self::LeftFront => "left_front",
            Self::LeftRear => "left_rear",
            Self::RearLeft => "rear_left",
            Self::RearRight => "rear_right",
            Self::RightRear => "right_rear",
            Self::RightFront => "right_front",
            Self::FrontRight => "front_right",
            Self::IsIn => "is_in",
            Self::SameLane => "same_lane",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_follow_the_documented_order() {
        let names: Vec<_> = NodeType::ALL.iter().map(|t| t.name()).collect();
        assert_eq!(
            names,
            [
                "ego",
                "car",
                "truck",
                "motorcycle",
                "bicycle",
                "pedestrian",
                "lane",
                "road"
            ]
        );
        for (i, t) in NodeType::ALL.iter().enumerate() {
            assert_eq!(t.id(), i);
        }
        for (i, r) in Relation::ALL.iter().enumerate() {
            assert_eq!(r.id(), i);
        }
        assert_eq!(Relation::IsIn.id(), 13);
        assert_eq!(Relation::SameLane.id(), 14);
        assert_eq!(Relation::FrontRight.name(), "front_right");
    }
}
