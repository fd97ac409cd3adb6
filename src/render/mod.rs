//! True-to-scale rendering of scans: an orthographic camera in the vessel frame (or the scan's
//! own frame), a fixed-point tile rasterizer, the documentation styles of the seed paper's
//! Fig. 2, line layers, ambient occlusion, hatching and stippling, and the image files.
//!
//! The flow: [`camera::Camera`] projects the mesh into pixels → [`raster::rasterize`] gives a
//! [`raster::GBuffer`] (nearest triangle and depth per pixel) → [`shade`] turns it into a tone
//! image per style → [`lines`] draws silhouettes (inside the object's true extent) and creases
//! → [`output`] writes PNG (with pHYs) or SVG. [`hatch`] makes the vector styles (stipples,
//! hatching) from a tone image; [`occlusion`] casts rays against a [`bvh::Bvh`].

pub mod bvh;
pub mod camera;
pub mod figure;
pub mod hatch;
pub mod lines;
pub mod occlusion;
pub mod outline;
pub mod output;
pub mod raster;
pub mod scene;
pub mod shade;
pub mod unroll;

use glam::DVec3;

/// A grey tone image, row-major from the top-left pixel: 0 = black, 1 = white; `None` where
/// no object is (background).
#[derive(Debug, Clone, PartialEq)]
pub struct ToneImage {
    pub width: u32,
    pub height: u32,
    /// `width × height` tones in [0, 1]; background pixels hold `f32::NAN`.
    pub tone: Vec<f32>,
}

impl ToneImage {
    /// An all-background image.
    pub fn empty(width: u32, height: u32) -> ToneImage {
        ToneImage {
            width,
            height,
            tone: vec![f32::NAN; width as usize * height as usize],
        }
    }

    /// True where the object is.
    pub fn covered(&self, x: u32, y: u32) -> bool {
        !self.tone[(y * self.width + x) as usize].is_nan()
    }
}

/// The direction light comes from, in the image: azimuth in degrees counter-clockwise from
/// the image's up (45° = upper left), elevation in degrees from the image plane towards the
/// viewer (90° = a headlight).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Light {
    pub azimuth_deg: f64,
    pub elevation_deg: f64,
}

impl Default for Light {
    /// The archaeological convention: from the upper left, 45° high.
    fn default() -> Light {
        Light {
            azimuth_deg: 45.0,
            elevation_deg: 45.0,
        }
    }
}

impl Light {
    /// Unit vector towards the light in view coordinates (x right, y up, z towards the viewer).
    pub fn view_vector(&self) -> DVec3 {
        let (az, el) = (
            self.azimuth_deg.to_radians(),
            self.elevation_deg.to_radians(),
        );
        DVec3::new(-az.sin() * el.cos(), az.cos() * el.cos(), el.sin())
    }
}
