//! `scenerisk calibrate`: write a camera TOML from four image/ground point pairs or a pinhole.

use crate::output::outln;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{anyhow, bail};
use scenerisk_core::image::{Camera, Pinhole};

use crate::input::message_only;
use crate::output::write_atomic;

/// Arguments of `scenerisk calibrate`.
#[derive(clap::Args)]
pub struct Args {
    /// Four image points `u1,v1,u2,v2,u3,v3,u4,v4` (pixels).
    #[arg(long, allow_hyphen_values = true, required_unless_present = "pinhole")]
    image_points: Option<String>,
    /// The four matching ground points `X1,Y1,...` (metres; X forward, Y left of the camera).
    #[arg(long, allow_hyphen_values = true, required_unless_present = "pinhole")]
    ground_points: Option<String>,
    /// Describe a pinhole camera instead of fitting a homography.
    #[arg(long, requires_all = ["focal_px", "height_m", "cx", "cy"])]
    pinhole: bool,
    /// Focal length in pixels.
    #[arg(long)]
    focal_px: Option<f64>,
    /// Camera height above the road in metres.
    #[arg(long)]
    height_m: Option<f64>,
    /// Downward pitch in degrees.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pitch_deg: f64,
    /// Principal point, horizontal (pixels; usually half the image width).
    #[arg(long)]
    cx: Option<f64>,
    /// Principal point, vertical (pixels; usually half the image height).
    #[arg(long)]
    cy: Option<f64>,
    /// Output camera file.
    #[arg(long)]
    out: PathBuf,
}

/// Parses eight comma-separated numbers into four points.
fn points(flag: &str, text: &str) -> anyhow::Result<[[f64; 2]; 4]> {
    let values: Vec<f64> = text
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .map_err(|_| anyhow!("--{flag}: not a number: {s:?}"))
        })
        .collect::<Result<_, _>>()?;
    if values.len() != 8 {
        bail!("--{flag}: expected 8 numbers (four x,y pairs), got {}", values.len());
    }
    Ok(std::array::from_fn(|i| [values[2 * i], values[2 * i + 1]]))
}

/// Writes the camera file.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let camera = if args.pinhole {
        let pinhole = Pinhole {
            focal_px: args.focal_px.unwrap_or_default(),
            cx: args.cx.unwrap_or_default(),
            cy: args.cy.unwrap_or_default(),
            height_m: args.height_m.unwrap_or_default(),
            pitch_deg: args.pitch_deg,
        };
        let camera = Camera::Pinhole(pinhole);
        camera.projector().map_err(message_only)?;
        camera
    } else {
        let image = points("image-points", args.image_points.as_deref().unwrap_or_default())?;
        let ground = points("ground-points", args.ground_points.as_deref().unwrap_or_default())?;
        Camera::from_points(image, ground).map_err(message_only)?
    };
    write_atomic(&args.out, &camera.to_toml_string())?;
    outln!("wrote {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}
