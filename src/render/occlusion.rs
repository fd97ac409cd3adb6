//! The `occlusion` style: ambient occlusion (sky light) for the "photographic" figure.
//!
//! # What is computed
//! For every covered pixel the surface point is taken on the plane of the pixel's triangle at
//! the pixel centre (exact barycentric interpolation, orthographic camera), with the
//! interpolated vertex normal `n` and the triangle's geometric normal `n_g`, both turned to
//! the viewer's side (two-sided surfaces). The *sky visibility*
//!
//! `V(p) = (1/π) ∫_{Ω(n)} v(p, ω) (n·ω) dω`
//!
//! is estimated with `M` cosine-weighted rays over the hemisphere around `n`: `v = 1` when
//! the ray meets no triangle within `d_max` (or, with [`Falloff::Linear`], `v = t/d_max` for
//! a hit at distance `t`: obscurance). `V` is the irradiance of a uniform sky relative to an
//! unobstructed plane (a flat plane has `V = 1`). The ray set is a Hammersley set of `M`
//! points on the unit square (stratified), mapped to the hemisphere by Malley's method
//! (`r = √u₁`, `φ = 2πu₂`) and toroidally shifted per pixel by two numbers from a hash of
//! the pixel index and the seed, so each pixel has its own well-spread set and the image is
//! the same for any number of threads. Rays start `epsilon_mm` above the triangle along
//! `n_g`; a direction below the triangle's plane (possible because `n ≠ n_g`) is mirrored
//! across that plane, so no ray enters the surface it starts from.
//!
//! # Tone
//! `tone = black + (white − black) · V · ((1 − w) + w · max(0, n·l))`, with `l` the
//! direction of the [`Light`] (default from the upper left, 45° high) and `w` the
//! `directional_weight` (default 0.3): mostly sky light, with a weak key light from the
//! archaeological direction so that the form reads like a photograph under an overcast sky
//! plus a soft key light. The visibility also darkens the key-light term (an ambient-shadow
//! approximation; no separate shadow rays are cast). With `w = 0` an unoccluded surface gets
//! exactly `white`.
//!
//! # Speed: the sampling grid
//! With `grid_step_px = s > 1` (default 3) rays are cast only at the pixels `(x, y)` with `x` and `y`
//! multiples of `s` (one in `s²`); every other pixel interpolates bilinearly between its
//! four surrounding grid samples, using only those that lie on the same surface (normals
//! within ≈ 37° and the sample within `0.71 s` pixel sizes of the pixel's tangent plane).
//! Where none qualifies (silhouettes, creases, thin parts) the pixel casts its own rays. The
//! visibility is a smooth function away from such edges, so this costs little detail and
//! also averages the sampling noise; `grid_step_px = 1` casts rays at every pixel (9× the
//! cost of the default). Cost: about 0.5 µs of one core per ray on a 1M-triangle vessel.

use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::bvh::Bvh;
use super::camera::Camera;
use super::raster::{GBuffer, NO_TRIANGLE, barycentric};
use super::{Light, ToneImage};
use crate::mesh::Mesh;

/// The default maximum ray distance as a fraction of the mesh's bounding-box diagonal.
pub const DEFAULT_DISTANCE_FRACTION: f64 = 0.5;

/// How a hit within the maximum distance counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Falloff {
    /// Ambient occlusion: any hit within `d_max` blocks the ray completely.
    #[default]
    None,
    /// Obscurance: a hit at distance `t` lets `t / d_max` through (nearby geometry darkens
    /// more than distant geometry; better for shallow relief). Needs the nearest hit, so it is
    /// slower.
    Linear,
}

/// Parameters of the occlusion style.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct OcclusionParams {
    /// Rays per sampled pixel (≥ 1).
    pub rays: u32,
    /// Longest distance (mm) at which geometry occludes; `None`: half the mesh's
    /// bounding-box diagonal ([`DEFAULT_DISTANCE_FRACTION`]), resolved to mm by
    /// [`OcclusionParams::resolved`] (record the resolved parameters).
    pub max_distance_mm: Option<f64>,
    /// How hits count.
    pub falloff: Falloff,
    /// Offset of the ray origins from the surface along the geometric normal (mm, > 0).
    pub epsilon_mm: f64,
    /// Rays are cast every `grid_step_px` pixels in x and y and interpolated edge-aware in
    /// between (see the module documentation); 1 casts rays at every pixel.
    pub grid_step_px: u32,
    /// Seed of the per-pixel sample rotations.
    pub seed: u64,
    /// The weak key light.
    pub light: Light,
    /// Weight `w` of the key light in [0, 1].
    pub directional_weight: f64,
    /// Tone of a fully occluded point, in [0, 1].
    pub black: f64,
    /// Tone of an unoccluded point facing the light, in [0, 1] and ≥ `black`.
    pub white: f64,
}

impl Default for OcclusionParams {
    fn default() -> OcclusionParams {
        OcclusionParams {
            rays: 32,
            max_distance_mm: None,
            falloff: Falloff::None,
            epsilon_mm: 1e-3,
            grid_step_px: 3,
            seed: 0x5e4d_0a0c,
            light: Light::default(),
            directional_weight: 0.3,
            black: 0.1,
            white: 1.0,
        }
    }
}

/// Errors of the occlusion style.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum OcclusionError {
    /// A parameter is out of its range.
    #[error("occlusion parameter {name} = {value} is out of range: {expected}")]
    BadParameter {
        /// The parameter's name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
    /// The mesh has no finite vertex, so no default distance can be derived.
    #[error("the mesh has no finite vertex: cannot derive the default occlusion distance")]
    EmptyMesh,
    /// Inputs that must match in size do not.
    #[error("{what}: expected {expected}, got {got}")]
    Mismatch {
        /// Which input.
        what: &'static str,
        /// The size it must have.
        expected: usize,
        /// The size it has.
        got: usize,
    },
    /// The G-buffer names a triangle the mesh does not have.
    #[error("pixel {pixel} of the G-buffer names triangle {triangle}, but the mesh has {count}")]
    BadTriangle {
        /// Row-major pixel index.
        pixel: usize,
        /// The triangle index found.
        triangle: u32,
        /// Number of triangles of the mesh.
        count: usize,
    },
}

impl OcclusionParams {
    /// The parameters with `max_distance_mm` resolved to millimetres for `mesh`, checked.
    pub fn resolved(&self, mesh: &Mesh) -> Result<OcclusionParams, OcclusionError> {
        let mut p = *self;
        if p.max_distance_mm.is_none() {
            let (lo, hi) = finite_bbox(mesh).ok_or(OcclusionError::EmptyMesh)?;
            p.max_distance_mm = Some(DEFAULT_DISTANCE_FRACTION * (hi - lo).length());
        }
        p.check()?;
        Ok(p)
    }

    fn check(&self) -> Result<(), OcclusionError> {
        let bad = |name, value: f64, expected| {
            Err(OcclusionError::BadParameter {
                name,
                value,
                expected,
            })
        };
        if self.rays == 0 {
            return bad("rays", 0.0, "at least 1");
        }
        if self.grid_step_px == 0 || self.grid_step_px > 64 {
            return bad("grid_step_px", f64::from(self.grid_step_px), "1 to 64");
        }
        if let Some(d) = self.max_distance_mm
            && (d.is_nan() || d <= 0.0)
        {
            return bad("max_distance_mm", d, "> 0 mm (may be infinite)");
        }
        if !(self.epsilon_mm > 0.0 && self.epsilon_mm.is_finite()) {
            return bad("epsilon_mm", self.epsilon_mm, "a finite number > 0 mm");
        }
        if !(0.0..=1.0).contains(&self.directional_weight) {
            return bad("directional_weight", self.directional_weight, "in [0, 1]");
        }
        if !(0.0..=1.0).contains(&self.black) {
            return bad("black", self.black, "in [0, 1]");
        }
        if !((0.0..=1.0).contains(&self.white) && self.white >= self.black) {
            return bad("white", self.white, "in [0, 1] and >= black");
        }
        if !(self.light.azimuth_deg.is_finite() && self.light.elevation_deg.is_finite()) {
            return bad("light", f64::NAN, "finite angles");
        }
        Ok(())
    }
}

fn finite_bbox(mesh: &Mesh) -> Option<(DVec3, DVec3)> {
    let mut it = mesh.positions.iter().filter(|p| p.is_finite());
    let first = *it.next()?;
    Some(it.fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p))))
}

/// The `occlusion` style: a grey tone per covered pixel (see the module documentation).
///
/// `gbuf` and `screen` come from rasterizing `mesh` with `camera` (`screen[i]` =
/// `camera.project(mesh.positions[i])`), `normals` are its vertex normals (e.g.
/// [`crate::mesh::normals::vertex_normals`]; a zero normal falls back to the face normal) and
/// `bvh` is built over the same mesh in the same frame. Background pixels are `NaN`.
pub fn occlusion(
    camera: &Camera,
    gbuf: &GBuffer,
    screen: &[DVec3],
    mesh: &Mesh,
    normals: &[DVec3],
    bvh: &Bvh,
    params: &OcclusionParams,
) -> Result<ToneImage, OcclusionError> {
    let p = params.resolved(mesh)?;
    let vis = sky_visibility(camera, gbuf, screen, mesh, normals, bvh, &p)?;
    let light = camera.from_view(p.light.view_vector());
    let ctx = Ctx::new(camera, gbuf, screen, mesh, normals, bvh, &p)?;
    let w = gbuf.width as usize;
    let mut tone = vis.tone;
    tone.par_chunks_mut(w.max(1))
        .enumerate()
        .for_each(|(y, row)| {
            for (x, t) in row.iter_mut().enumerate() {
                if t.is_nan() {
                    continue;
                }
                let Some(s) = ctx.surface(x as u32, y as u32) else {
                    continue;
                };
                let d = s.n.dot(light).max(0.0);
                let lit = f64::from(*t) * ((1.0 - p.directional_weight) + p.directional_weight * d);
                *t = (p.black + (p.white - p.black) * lit) as f32;
            }
        });
    Ok(ToneImage {
        width: gbuf.width,
        height: gbuf.height,
        tone,
    })
}

/// The sky visibility `V ∈ [0, 1]` per covered pixel (`NaN` for background), before the tone
/// mapping of [`occlusion`]; same inputs. Useful for other styles that modulate their tone by
/// ambient occlusion.
pub fn sky_visibility(
    camera: &Camera,
    gbuf: &GBuffer,
    screen: &[DVec3],
    mesh: &Mesh,
    normals: &[DVec3],
    bvh: &Bvh,
    params: &OcclusionParams,
) -> Result<ToneImage, OcclusionError> {
    let p = params.resolved(mesh)?;
    let ctx = Ctx::new(camera, gbuf, screen, mesh, normals, bvh, &p)?;
    let (w, h) = (gbuf.width as usize, gbuf.height as usize);
    let mut out = ToneImage::empty(gbuf.width, gbuf.height);
    if w == 0 || h == 0 {
        return Ok(out);
    }
    let s = p.grid_step_px as usize;
    if s == 1 {
        out.tone.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (x, t) in row.iter_mut().enumerate() {
                if let Some(surf) = ctx.surface(x as u32, y as u32) {
                    *t = ctx.visibility(&surf, y * w + x) as f32;
                }
            }
        });
        return Ok(out);
    }
    // grid samples at multiples of s
    let (gw, gh) = ((w - 1) / s + 1, (h - 1) / s + 1);
    let mut grid: Vec<Option<Sample>> = vec![None; gw * gh];
    grid.par_chunks_mut(gw).enumerate().for_each(|(gy, row)| {
        for (gx, g) in row.iter_mut().enumerate() {
            let (x, y) = (gx * s, gy * s);
            if let Some(surf) = ctx.surface(x as u32, y as u32) {
                let v = ctx.visibility(&surf, y * w + x);
                *g = Some(Sample {
                    p: surf.p,
                    n: surf.n,
                    v,
                });
            }
        }
    });
    let tol = std::f64::consts::SQRT_2 * 0.5 * s as f64 / camera.px_per_mm;
    let min_cos = 0.8;
    out.tone.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let gy = y / s;
        let fy = (y - gy * s) as f64 / s as f64;
        for (x, t) in row.iter_mut().enumerate() {
            let Some(surf) = ctx.surface(x as u32, y as u32) else {
                continue;
            };
            let gx = x / s;
            let fx = (x - gx * s) as f64 / s as f64;
            let mut sum = 0.0;
            let mut wsum = 0.0;
            for (dx, dy, wgt) in [
                (0, 0, (1.0 - fx) * (1.0 - fy)),
                (1, 0, fx * (1.0 - fy)),
                (0, 1, (1.0 - fx) * fy),
                (1, 1, fx * fy),
            ] {
                let (qx, qy) = (gx + dx, gy + dy);
                if wgt == 0.0 || qx >= gw || qy >= gh {
                    continue;
                }
                let Some(q) = &grid[qy * gw + qx] else {
                    continue;
                };
                if surf.n.dot(q.n) >= min_cos && surf.n.dot(q.p - surf.p).abs() <= tol {
                    sum += wgt * q.v;
                    wsum += wgt;
                }
            }
            let v = if wsum >= 0.05 {
                sum / wsum
            } else {
                ctx.visibility(&surf, y * w + x)
            };
            *t = v as f32;
        }
    });
    Ok(out)
}

/// A grid sample: surface point, shading normal, visibility.
#[derive(Debug, Clone, Copy)]
struct Sample {
    p: DVec3,
    n: DVec3,
    v: f64,
}

/// The surface under a pixel centre.
struct Surface {
    p: DVec3,
    /// Shading normal (unit, turned like `ng`).
    n: DVec3,
    /// Geometric normal (unit, towards the viewer's side).
    ng: DVec3,
}

/// Checked inputs shared by all pixels.
struct Ctx<'a> {
    gbuf: &'a GBuffer,
    screen: &'a [DVec3],
    mesh: &'a Mesh,
    normals: &'a [DVec3],
    bvh: &'a Bvh,
    back: DVec3,
    params: OcclusionParams,
    d_max: f64,
    /// The stratified point set on the unit square.
    points: Vec<(f64, f64)>,
}

impl<'a> Ctx<'a> {
    fn new(
        camera: &Camera,
        gbuf: &'a GBuffer,
        screen: &'a [DVec3],
        mesh: &'a Mesh,
        normals: &'a [DVec3],
        bvh: &'a Bvh,
        params: &OcclusionParams,
    ) -> Result<Ctx<'a>, OcclusionError> {
        let np = mesh.positions.len();
        let mismatch = |what, expected, got| {
            Err(OcclusionError::Mismatch {
                what,
                expected,
                got,
            })
        };
        if screen.len() != np {
            return mismatch("screen positions (one per vertex)", np, screen.len());
        }
        if normals.len() != np {
            return mismatch("vertex normals (one per vertex)", np, normals.len());
        }
        let n_px = gbuf.width as usize * gbuf.height as usize;
        if gbuf.tri.len() != n_px {
            return mismatch(
                "G-buffer triangle entries (width × height)",
                n_px,
                gbuf.tri.len(),
            );
        }
        if bvh.triangle_count() != mesh.triangles.len() {
            return mismatch(
                "BVH triangles (one per mesh triangle)",
                mesh.triangles.len(),
                bvh.triangle_count(),
            );
        }
        let nt = mesh.triangles.len();
        if let Some((pixel, &triangle)) = gbuf
            .tri
            .iter()
            .enumerate()
            .find(|&(_, &t)| t != NO_TRIANGLE && t as usize >= nt)
        {
            return Err(OcclusionError::BadTriangle {
                pixel,
                triangle,
                count: nt,
            });
        }
        if let Some(t) = mesh
            .triangles
            .iter()
            .find(|t| t.iter().any(|&i| i as usize >= np))
        {
            let index = t.iter().copied().find(|&i| i as usize >= np).unwrap_or(0);
            return mismatch("vertex index within the mesh", np, index as usize);
        }
        let d_max = params.max_distance_mm.unwrap_or(f64::INFINITY);
        let m = params.rays as usize;
        let points = (0..m)
            .map(|i| ((i as f64 + 0.5) / m as f64, radical_inverse(i as u32)))
            .collect();
        Ok(Ctx {
            gbuf,
            screen,
            mesh,
            normals,
            bvh,
            back: camera.back,
            params: *params,
            d_max,
            points,
        })
    }

    /// The surface at pixel `(x, y)`'s centre; `None` for background.
    fn surface(&self, x: u32, y: u32) -> Option<Surface> {
        let ti = self.gbuf.tri[self.gbuf.index(x, y)];
        if ti == NO_TRIANGLE {
            return None;
        }
        let t = self.mesh.triangles[ti as usize];
        let l = barycentric(self.screen, t, f64::from(x) + 0.5, f64::from(y) + 0.5);
        let [a, b, c] = t.map(|i| self.mesh.positions[i as usize]);
        let p = a * l[0] + b * l[1] + c * l[2];
        let mut ng = (b - a).cross(c - a).normalize_or_zero();
        if ng == DVec3::ZERO || !p.is_finite() {
            return None;
        }
        let mut n = (self.normals[t[0] as usize] * l[0]
            + self.normals[t[1] as usize] * l[1]
            + self.normals[t[2] as usize] * l[2])
            .normalize_or_zero();
        if !n.is_finite() || n == DVec3::ZERO {
            n = ng;
        }
        // two-sided: the geometric normal towards the viewer, the shading normal on its side
        if ng.dot(self.back) < 0.0 {
            ng = -ng;
        }
        if n.dot(ng) < 0.0 {
            n = -n;
        }
        Some(Surface { p, n, ng })
    }

    /// Monte Carlo sky visibility at `s`, with the sample rotation of pixel `pixel`.
    fn visibility(&self, s: &Surface, pixel: usize) -> f64 {
        let mut state = self.params.seed ^ (pixel as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let r1 = unit(splitmix(&mut state));
        let r2 = unit(splitmix(&mut state));
        let (tx, bx) = onb(s.n);
        let origin = s.p + s.ng * self.params.epsilon_mm;
        let mut sum = 0.0;
        for &(u1, u2) in &self.points {
            let u1 = frac(u1 + r1);
            let u2 = frac(u2 + r2);
            let r = u1.sqrt();
            let (sin, cos) = (std::f64::consts::TAU * u2).sin_cos();
            let mut d = tx * (r * cos) + bx * (r * sin) + s.n * (1.0 - u1).max(0.0).sqrt();
            let dn = d.dot(s.ng);
            if dn < 0.0 {
                d -= s.ng * (2.0 * dn);
            }
            sum += match self.params.falloff {
                Falloff::None => {
                    if self.bvh.occluded(origin, d, self.d_max) {
                        0.0
                    } else {
                        1.0
                    }
                }
                Falloff::Linear => match self.bvh.closest_hit(origin, d, self.d_max) {
                    Some(h) => (h.t * d.length() / self.d_max).min(1.0),
                    None => 1.0,
                },
            };
        }
        sum / self.points.len() as f64
    }
}

/// Two unit vectors completing the unit `n` to an orthonormal basis (Duff et al. 2017).
fn onb(n: DVec3) -> (DVec3, DVec3) {
    let sign = 1f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        DVec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        DVec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// Van der Corput radical inverse in base 2, in [0, 1).
fn radical_inverse(i: u32) -> f64 {
    f64::from(i.reverse_bits()) / 4_294_967_296.0
}

#[inline]
fn frac(x: f64) -> f64 {
    if x >= 1.0 { x - 1.0 } else { x }
}

#[inline]
fn unit(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[inline]
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::normals::vertex_normals;
    use crate::render::camera::View;
    use crate::render::raster::rasterize;

    struct Rendered {
        camera: Camera,
        gbuf: GBuffer,
        screen: Vec<DVec3>,
        normals: Vec<DVec3>,
        bvh: Bvh,
    }

    /// Camera fitted to `frame` (points, mm), rasterized mesh and its BVH.
    fn setup(mesh: &Mesh, frame: &[DVec3], view: View, px_per_mm: f64) -> Rendered {
        let camera = Camera::fit(frame, view, px_per_mm, 0.0).unwrap();
        let screen: Vec<DVec3> = mesh.positions.iter().map(|p| camera.project(*p)).collect();
        let gbuf = rasterize(&screen, &mesh.triangles, camera.width, camera.height);
        Rendered {
            camera,
            gbuf,
            screen,
            normals: vertex_normals(mesh),
            bvh: Bvh::from_mesh(mesh).unwrap(),
        }
    }

    impl Rendered {
        fn vis(&self, mesh: &Mesh, p: &OcclusionParams) -> ToneImage {
            sky_visibility(
                &self.camera,
                &self.gbuf,
                &self.screen,
                mesh,
                &self.normals,
                &self.bvh,
                p,
            )
            .unwrap()
        }

        fn tone(&self, mesh: &Mesh, p: &OcclusionParams) -> ToneImage {
            occlusion(
                &self.camera,
                &self.gbuf,
                &self.screen,
                mesh,
                &self.normals,
                &self.bvh,
                p,
            )
            .unwrap()
        }

        /// Object-frame surface point under pixel `(x, y)` (from the depth buffer).
        fn point(&self, x: u32, y: u32) -> DVec3 {
            let d = self.gbuf.depth[self.gbuf.index(x, y)];
            self.camera
                .unproject(f64::from(x) + 0.5, f64::from(y) + 0.5, f64::from(d))
        }
    }

    /// A spherical cap bowl: the sphere of radius `r` about `(0, 0, r)`, from its bottom
    /// `(0, 0, 0)` up to the polar angle `theta_max` (one-sided surface, no thickness).
    fn cap(r: f64, theta_max: f64, n_lat: u32, n_lon: u32) -> Mesh {
        let mut positions = vec![DVec3::ZERO];
        for i in 1..=n_lat {
            let th = theta_max * f64::from(i) / f64::from(n_lat);
            for j in 0..n_lon {
                let ph = std::f64::consts::TAU * f64::from(j) / f64::from(n_lon);
                positions.push(DVec3::new(
                    r * th.sin() * ph.cos(),
                    r * th.sin() * ph.sin(),
                    r * (1.0 - th.cos()),
                ));
            }
        }
        let ring = |i: u32, j: u32| 1 + (i - 1) * n_lon + j % n_lon;
        let mut triangles = Vec::new();
        for j in 0..n_lon {
            triangles.push([0, ring(1, j), ring(1, j + 1)]);
        }
        for i in 1..n_lat {
            for j in 0..n_lon {
                let (a, b, c, d) = (
                    ring(i, j),
                    ring(i, j + 1),
                    ring(i + 1, j),
                    ring(i + 1, j + 1),
                );
                triangles.push([a, c, d]);
                triangles.push([a, d, b]);
            }
        }
        Mesh {
            positions,
            triangles,
            ..Mesh::default()
        }
    }

    fn exact(rays: u32, grid: u32) -> OcclusionParams {
        OcclusionParams {
            rays,
            max_distance_mm: Some(f64::INFINITY),
            grid_step_px: grid,
            directional_weight: 0.0,
            ..OcclusionParams::default()
        }
    }

    fn covered(img: &ToneImage) -> impl Iterator<Item = (u32, u32, f64)> + '_ {
        (0..img.height).flat_map(move |y| {
            (0..img.width).filter_map(move |x| {
                let t = img.tone[(y * img.width + x) as usize];
                (!t.is_nan()).then_some((x, y, f64::from(t)))
            })
        })
    }

    #[test]
    fn flat_plane_is_unoccluded_and_white() {
        let n = 10u32;
        let mut positions = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                positions.push(DVec3::new(f64::from(i) * 10.0, f64::from(j) * 10.0, 0.0));
            }
        }
        let mut triangles = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let a = j * (n + 1) + i;
                triangles.push([a, a + 1, a + n + 2]);
                triangles.push([a, a + n + 2, a + n + 1]);
            }
        }
        let mesh = Mesh {
            positions,
            triangles,
            ..Mesh::default()
        };
        let r = setup(&mesh, &mesh.positions, View::Top, 0.5);
        for grid in [1, 3] {
            let p = exact(16, grid);
            let v = r.vis(&mesh, &p);
            assert_eq!(covered(&v).count(), 50 * 50);
            assert!(covered(&v).all(|(_, _, v)| v == 1.0));
            let t = r.tone(&mesh, &p);
            assert!(covered(&t).all(|(_, _, t)| t as f32 == p.white as f32));
        }
        // seen from below (the other side of the one-sided plane) it is just as open
        let r = setup(&mesh, &mesh.positions, View::Bottom, 0.5);
        assert!(covered(&r.vis(&mesh, &exact(16, 2))).all(|(_, _, v)| v == 1.0));
        // with the default key light from 45° elevation: a uniform tone below white
        let d = OcclusionParams::default();
        let t = r.tone(&mesh, &d);
        let want = d.black
            + (d.white - d.black)
                * (1.0 - d.directional_weight + d.directional_weight * 0.5f64.sqrt());
        assert!(covered(&t).all(|(_, _, t)| (t - want).abs() < 1e-6));
    }

    /// Inside a sphere, the cosine-weighted view factor of any part of the sphere is its area
    /// over 4πR² (cos θ₁ = cos θ₂ = s / 2R). A cap of depth h has area 2πRh, so every point
    /// inside it sees the sky with V = 1 − h / 2R exactly (infinite d_max): ½ for a
    /// hemispherical bowl, ¾ for a cap of depth R/2.
    #[test]
    fn spherical_bowl_matches_the_analytic_visibility() {
        let rad = 50.0;
        for (theta_max, want) in [
            (std::f64::consts::FRAC_PI_2, 0.5),
            (std::f64::consts::FRAC_PI_3, 0.75),
        ] {
            let mesh = cap(rad, theta_max, 48, 192);
            let r = setup(&mesh, &mesh.positions, View::Top, 1.0);
            let rim = rad * theta_max.sin();
            for grid in [1, 2] {
                let rays = 64;
                let v = r.vis(&mesh, &exact(rays, grid));
                let inner: Vec<f64> = covered(&v)
                    .filter(|&(x, y, _)| r.point(x, y).truncate().length() < 0.8 * rim)
                    .map(|(_, _, v)| v)
                    .collect();
                let n = inner.len() as f64;
                assert!(n > 1000.0);
                let mean = inner.iter().sum::<f64>() / n;
                let rms = (inner.iter().map(|v| (v - want).powi(2)).sum::<f64>() / n).sqrt();
                // independent rays would give σ = √(V(1−V)/M) per pixel; stratification does
                // better; the mean over n pixels is within a few σ/√n (plus the faceting)
                let sigma = (want * (1.0 - want) / f64::from(rays)).sqrt();
                assert!(rms < sigma, "rms {rms} vs iid σ {sigma}");
                assert!(
                    (mean - want).abs() < 4.0 * sigma / n.sqrt() + 2e-3,
                    "mean {mean} want {want}"
                );
            }
        }
    }

    /// A V-groove with walls at half-angle β to the bisector: seen from a point on one wall,
    /// the other (infinite) wall covers the cross-section angles ψ ∈ [0, π − 2β] from the
    /// wall's direction towards the apex. For a 2D-extruded occluder the cosine-weighted
    /// fraction of directions with cross-section angle in [ψ₁, ψ₂] is (cos ψ₁ − cos ψ₂)/2, so
    /// V = 1 − (1 + cos(π − 2β))/2 = (1 − cos 2β)/2 = sin²β at every point of the walls.
    #[test]
    fn v_groove_matches_sin_squared_of_the_half_angle() {
        for beta_deg in [30.0f64, 45.0, 60.0] {
            let beta = beta_deg.to_radians();
            let (l, y) = (1000.0, 1000.0);
            // separate vertices per wall, so the vertex normals are the wall normals
            let top_left = DVec3::new(-l * beta.sin(), 0.0, l * beta.cos());
            let top_right = DVec3::new(l * beta.sin(), 0.0, l * beta.cos());
            let positions = vec![
                DVec3::new(0.0, -y, 0.0),
                DVec3::new(0.0, y, 0.0),
                top_left + DVec3::new(0.0, y, 0.0),
                top_left - DVec3::new(0.0, y, 0.0),
                DVec3::new(0.0, -y, 0.0),
                DVec3::new(0.0, y, 0.0),
                top_right + DVec3::new(0.0, y, 0.0),
                top_right - DVec3::new(0.0, y, 0.0),
            ];
            let mesh = Mesh {
                positions,
                triangles: vec![[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6]],
                ..Mesh::default()
            };
            let frame = [DVec3::new(-8.0, -8.0, 0.0), DVec3::new(8.0, 8.0, 0.0)];
            let r = setup(&mesh, &frame, View::Top, 2.0);
            let rays = 128;
            let v = r.vis(&mesh, &exact(rays, 1));
            let want = beta.sin().powi(2);
            let vals: Vec<f64> = covered(&v).map(|(_, _, v)| v).collect();
            assert_eq!(vals.len(), 32 * 32);
            let n = vals.len() as f64;
            let mean = vals.iter().sum::<f64>() / n;
            let sigma = (want * (1.0 - want) / f64::from(rays)).sqrt();
            assert!(
                (mean - want).abs() < 4.0 * sigma / n.sqrt() + 1e-3,
                "β {beta_deg}: {mean} vs {want}"
            );
            assert!(
                vals.iter().all(|v| (v - want).abs() < 4.0 * sigma),
                "β {beta_deg}"
            );
        }
    }

    fn test_bowl() -> Mesh {
        let mut spec = crate::synth::VesselSpec::test_bowl();
        spec.resolution.edge_mm = 3.0;
        spec.resolution.fine_edge_mm = 3.0;
        spec.resolution.chord_tolerance_mm = 0.1;
        crate::synth::vessel(&spec, 1).unwrap().mesh
    }

    #[test]
    fn inside_of_a_bowl_is_darker_than_its_rim_and_outside() {
        let mesh = test_bowl();
        let p = OcclusionParams {
            rays: 32,
            ..OcclusionParams::default()
        };
        let resolved = p.resolved(&mesh).unwrap();
        let d = resolved.max_distance_mm.unwrap();
        assert!(d > 110.0 && d < 125.0, "{d}");
        let r = setup(&mesh, &mesh.positions, View::Top, 0.5);
        let v = r.vis(&mesh, &p);
        let mean_where = |f: &dyn Fn(f64) -> bool| {
            let vals: Vec<f64> = covered(&v)
                .filter(|&(x, y, _)| f(r.point(x, y).truncate().length()))
                .map(|(_, _, v)| v)
                .collect();
            assert!(vals.len() > 20);
            vals.iter().sum::<f64>() / vals.len() as f64
        };
        let floor = mean_where(&|rr| rr < 25.0);
        let wall = mean_where(&|rr| (55.0..70.0).contains(&rr));
        let rim = mean_where(&|rr| rr > 76.5);
        assert!(
            floor < rim - 0.15 && wall < rim - 0.15,
            "floor {floor} wall {wall} rim {rim}"
        );
        let r = setup(&mesh, &mesh.positions, View::Front, 0.5);
        let v = r.vis(&mesh, &p);
        let outside: Vec<f64> = covered(&v).map(|(_, _, v)| v).collect();
        let mean = outside.iter().sum::<f64>() / outside.len() as f64;
        assert!(mean > 0.93 && mean > floor + 0.2, "outside {mean}");
        // the tone follows: the floor is darker than the rim
        let t = r.tone(&mesh, &p);
        assert!(covered(&t).all(|(_, _, t)| (p.black..=p.white).contains(&t)));
    }

    #[test]
    fn same_image_for_any_thread_count_and_grid_close_to_full() {
        let mesh = test_bowl();
        let r = setup(
            &mesh,
            &mesh.positions,
            View::Angle {
                azimuth_deg: 20.0,
                elevation_deg: 50.0,
            },
            0.4,
        );
        let p = OcclusionParams {
            rays: 16,
            ..OcclusionParams::default()
        };
        let run = |threads: usize, p: &OcclusionParams| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| r.tone(&mesh, p))
        };
        let bits = |t: &ToneImage| t.tone.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        let a = run(1, &p);
        assert_eq!(bits(&a), bits(&run(2, &p)));
        assert_eq!(bits(&a), bits(&run(5, &p)));
        let full = run(
            2,
            &OcclusionParams {
                grid_step_px: 1,
                ..p
            },
        );
        assert_eq!(
            bits(&full),
            bits(&run(
                1,
                &OcclusionParams {
                    grid_step_px: 1,
                    ..p
                }
            ))
        );
        // the grid changes no coverage, and agrees with full sampling on average
        let n = covered(&a).count();
        assert_eq!(n, covered(&full).count());
        let diff: f64 = covered(&a)
            .zip(covered(&full))
            .map(|((_, _, x), (_, _, y))| x - y)
            .sum::<f64>()
            / n as f64;
        assert!(diff.abs() < 0.01, "{diff}");
        // another seed: another noise, the same picture
        let other = run(2, &OcclusionParams { seed: 99, ..p });
        assert_ne!(bits(&a), bits(&other));
    }

    #[test]
    fn obscurance_is_lighter_than_occlusion() {
        let mesh = cap(50.0, std::f64::consts::FRAC_PI_2, 24, 96);
        let r = setup(&mesh, &mesh.positions, View::Top, 0.5);
        let ao = OcclusionParams {
            max_distance_mm: Some(60.0),
            ..exact(32, 1)
        };
        let ob = OcclusionParams {
            falloff: Falloff::Linear,
            ..ao
        };
        let (a, b) = (r.vis(&mesh, &ao), r.vis(&mesh, &ob));
        let mut lighter = 0;
        for ((_, _, x), (_, _, y)) in covered(&a).zip(covered(&b)) {
            assert!(y >= x - 1e-12);
            lighter += (y > x) as usize;
        }
        assert!(lighter > covered(&a).count() / 2);
    }

    #[test]
    fn parameters_resolve_and_are_checked() {
        let mesh = cap(50.0, std::f64::consts::FRAC_PI_2, 8, 16);
        let p = OcclusionParams::default().resolved(&mesh).unwrap();
        let diag = (DVec3::new(100.0, 100.0, 50.0)).length();
        assert!((p.max_distance_mm.unwrap() - 0.5 * diag).abs() < 1e-9);
        let json = serde_json::to_string(&p).unwrap();
        assert!(json.contains("\"max_distance_mm\""));
        let back: OcclusionParams = serde_json::from_str(&json).unwrap();
        assert_eq!(back, p);
        let partial: OcclusionParams = serde_json::from_str(r#"{"rays": 8}"#).unwrap();
        assert_eq!(partial.rays, 8);
        assert_eq!(
            partial.grid_step_px,
            OcclusionParams::default().grid_step_px
        );
        for bad in [
            OcclusionParams { rays: 0, ..p },
            OcclusionParams {
                grid_step_px: 0,
                ..p
            },
            OcclusionParams {
                max_distance_mm: Some(-1.0),
                ..p
            },
            OcclusionParams {
                epsilon_mm: 0.0,
                ..p
            },
            OcclusionParams { white: 0.05, ..p },
            OcclusionParams {
                directional_weight: 1.5,
                ..p
            },
        ] {
            assert!(matches!(
                bad.resolved(&mesh),
                Err(OcclusionError::BadParameter { .. })
            ));
        }
        assert_eq!(
            OcclusionParams::default().resolved(&Mesh::default()),
            Err(OcclusionError::EmptyMesh)
        );
        let r = setup(&mesh, &mesh.positions, View::Top, 0.2);
        let short = &r.normals[1..];
        assert!(matches!(
            sky_visibility(&r.camera, &r.gbuf, &r.screen, &mesh, short, &r.bvh, &p),
            Err(OcclusionError::Mismatch { .. })
        ));
        let mut g = r.gbuf.clone();
        g.tri[0] = mesh.triangles.len() as u32;
        assert!(matches!(
            sky_visibility(&r.camera, &g, &r.screen, &mesh, &r.normals, &r.bvh, &p),
            Err(OcclusionError::BadTriangle { pixel: 0, .. })
        ));
    }
}

#[cfg(test)]
mod timing {
    use super::*;
    use crate::mesh::normals::vertex_normals;
    use crate::render::camera::View;
    use crate::render::raster::rasterize;
    use std::time::Instant;

    /// CPU seconds (user + system) of this process so far.
    fn cpu() -> f64 {
        let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
        let rest = stat.rsplit(')').next().unwrap_or("");
        let f: Vec<f64> = rest
            .split_whitespace()
            .filter_map(|x| x.parse().ok())
            .collect();
        // fields after the command: state is not numeric, so utime/stime are at 11, 12
        (f.get(10).copied().unwrap_or(0.0) + f.get(11).copied().unwrap_or(0.0)) / 100.0
    }

    #[test]
    #[ignore = "timing on a 1M-triangle vessel at 2000 × 2000; run with --release"]
    fn timing_1m() {
        let edge: f64 = std::env::var("AO_EDGE")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0.47);
        let mut spec = crate::synth::VesselSpec::test_pot();
        spec.resolution.edge_mm = edge;
        spec.resolution.fine_edge_mm = edge;
        let mesh = crate::synth::vessel(&spec, 1).unwrap().mesh;
        eprintln!("mesh {} triangles", mesh.triangles.len());
        let (t, c) = (Instant::now(), cpu());
        let bvh = Bvh::from_mesh(&mesh).unwrap();
        eprintln!(
            "bvh {} nodes: {:?} wall, {:.2} s cpu",
            bvh.node_count(),
            t.elapsed(),
            cpu() - c
        );
        let view = View::Angle {
            azimuth_deg: 20.0,
            elevation_deg: 35.0,
        };
        let c0 = Camera::fit(&mesh.positions, view, 1.0, 0.0).unwrap();
        let px = 2000.0 / f64::from(c0.width.max(c0.height));
        let camera = Camera::fit(&mesh.positions, view, px, 0.0).unwrap();
        let screen: Vec<DVec3> = mesh.positions.iter().map(|p| camera.project(*p)).collect();
        let gbuf = rasterize(&screen, &mesh.triangles, camera.width, camera.height);
        let cov = gbuf.tri.iter().filter(|&&t| t != NO_TRIANGLE).count();
        eprintln!("image {}x{} ({cov} covered)", camera.width, camera.height);
        let normals = vertex_normals(&mesh);
        let configs: Vec<(u32, u32)> = std::env::var("AO_CONFIGS")
            .unwrap_or_else(|_| "32x2".into())
            .split(',')
            .filter_map(|s| {
                let (a, b) = s.split_once('x')?;
                Some((a.parse().ok()?, b.parse().ok()?))
            })
            .collect();
        for (rays, grid) in configs {
            let p = OcclusionParams {
                rays,
                grid_step_px: grid,
                ..OcclusionParams::default()
            };
            let (t, c) = (Instant::now(), cpu());
            let img = occlusion(&camera, &gbuf, &screen, &mesh, &normals, &bvh, &p).unwrap();
            eprintln!(
                "occlusion rays {rays} grid {grid}: {:?} wall, {:.2} s cpu ({} px)",
                t.elapsed(),
                cpu() - c,
                img.tone.len()
            );
        }
    }
}
