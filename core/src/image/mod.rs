//! The real-image pipeline: detections in dash-cam frames → bird's-eye positions → a clip.
//!
//! A [`Camera`] (homography or pinhole) maps each box's bottom-centre pixel to the road plane; the
//! camera's ground point is the ego, at the origin of an ego-centred road frame (`x` forward, `y`
//! left). See [`pipeline::build_clip`].

pub mod detections;
pub mod homography;
pub mod pinhole;
pub mod pipeline;
pub mod tracking;

use serde::{Deserialize, Serialize};

pub use homography::{Homography, HomographyError};
pub use pinhole::Pinhole;

/// A calibrated camera as stored in `cam.toml` (`model = "homography"` or `model = "pinhole"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "lowercase")]
pub enum Camera {
    /// A road-plane homography fitted to four image points and their ground points (metres).
    Homography {
        /// The four image points (pixels) used for the fit.
        image_points: [[f64; 2]; 4],
        /// The matching ground points (`X` forward, `Y` left, metres).
        ground_points: [[f64; 2]; 4],
        /// Image → ground matrix; recomputed from the points when absent.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        matrix: Option<[[f64; 3]; 3]>,
    },
    /// A pinhole camera with known focal length, mounting height and pitch.
    Pinhole(Pinhole),
}

/// A camera file that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// The TOML text does not describe a camera.
    #[error("camera: {0}")]
    Toml(String),
    /// The points give no homography.
    #[error("camera: {0}")]
    Homography(#[from] HomographyError),
    /// The pinhole numbers are not usable.
    #[error("camera: pinhole needs finite numbers, focal_px > 0, height_m > 0 and |pitch_deg| < 89")]
    Pinhole,
}

impl Camera {
    /// A homography camera fitted to four image/ground point pairs, with its matrix filled in.
    pub fn from_points(image_points: [[f64; 2]; 4], ground_points: [[f64; 2]; 4]) -> Result<Self, CameraError> {
        let h = Homography::from_points(&image_points, &ground_points)?;
        Ok(Self::Homography {
            image_points,
            ground_points,
            matrix: Some(h.matrix),
        })
    }

    /// Parses and checks a camera TOML file.
    pub fn from_toml_str(text: &str) -> Result<Self, CameraError> {
        let camera: Self = toml::from_str(text).map_err(|e| CameraError::Toml(e.to_string()))?;
        camera.projector().map(|_| camera)
    }

    /// The camera as TOML text.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a camera always serialises")
    }

    /// The image → ground mapping of this camera.
    pub fn projector(&self) -> Result<Projector, CameraError> {
        match self {
            Self::Homography {
                image_points,
                ground_points,
                matrix,
            } => {
                let h = match matrix {
                    Some(m) => Homography { matrix: *m },
                    None => Homography::from_points(image_points, ground_points)?,
                };
                let side = h.w(image_points[0]).signum();
                Ok(Projector::Homography(h, side))
            }
            Self::Pinhole(p) if p.is_usable() => Ok(Projector::Pinhole(*p)),
            Self::Pinhole(_) => Err(CameraError::Pinhole),
        }
    }
}

/// A ready-to-use image → ground mapping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projector {
    /// Via a homography; the sign of `w` on the road side of the horizon (from the fit points).
    Homography(Homography, f64),
    /// Via ray casting onto the road plane.
    Pinhole(Pinhole),
}

impl Projector {
    /// The road point (`X` forward, `Y` left, metres) below pixel (`u`, `v`); `None` above the horizon.
    pub fn ground_point(&self, pixel: [f64; 2]) -> Option<[f64; 2]> {
        match self {
            Self::Homography(h, side) if h.w(pixel) * side > 0.0 => h.apply(pixel),
            Self::Homography(..) => None,
            Self::Pinhole(p) => p.ground_point(pixel),
        }
    }
}
