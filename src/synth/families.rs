//! Typological families of synthetic vessel profiles, and copies of their sections as an
//! independent draughtsman would draw them.
//!
//! A [`TypeFamily`] is a pottery type: a nominal [`VesselSpec`] and bounds on how its members
//! vary (overall size, proportions, the heights of landmarks such as the carination or the
//! neck, jittered control points, wall and base thickness, lip variants). [`family_member`]
//! draws one member deterministically from a seed; [`type_families`] lists the types.
//!
//! The section of a member ([`vessel_section`]) is a closed outline in the (r, z) half plane
//! (mm, z up from the base plane). [`crop_rim`] turns it into a rim sherd's section with a
//! slightly wavy, oblique break; [`draw_profile_svg`] draws it as an SVG figure in a random
//! but plausible [`DrawingStyle`] (hand tremor, vertex reduction, tilt, scale error, units,
//! side, SVG element kind), reporting the true scale and axis position so that importers
//! can be checked; [`distort_outline`] distorts an outline given in drawing units (x right,
//! y down), for copies of real reference drawings.
//!
//! Everything is deterministic in its seed ([`Rng`] streams, no hash-order iteration).

use std::f64::consts::PI;
use std::fmt::Write as _;

use glam::DVec2;
use serde::{Deserialize, Serialize};

use super::SynthError;
use super::geom2::{perp_ccw, signed_area};
use super::rng::Rng;
use super::section::build_vessel;
use super::spec::{BaseSpec, LipShape, ProfilePoint, Realism, Resolution, VesselSpec};

/// Stream tags of the random draws (so that one purpose never shifts another's draws).
const TAG_MEMBER: u64 = 0x4641_4D31;
const TAG_CROP: u64 = 0x4352_4F50;
const TAG_DRAW: u64 = 0x4452_4157;
const TAG_STYLE: u64 = 0x5354_594C;
const TAG_DISTORT: u64 = 0x4449_5354;

/// How the members of a type vary. Standard deviations of truncated normal draws (cut at
/// ±2σ), so every member stays within ±2σ of the nominal in every parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Variation {
    /// Overall size: σ of the log scale factor applied to r and z alike.
    pub size_sd: f64,
    /// Height against diameter: σ of the log factor applied to z only.
    pub aspect_sd: f64,
    /// Heights of the landmark control points (carination, maximum diameter, neck): σ as a
    /// fraction of the vessel height.
    pub landmark_sd: f64,
    /// Jitter of every control point: σ as a fraction of the largest radius (r) and of half
    /// the height (z).
    pub point_sd: f64,
    /// Wall thickness: σ of the relative change (the result is kept within ±20 %).
    pub thickness_sd: f64,
    /// Share of members with a flat instead of a rounded lip (ignored for everted rims).
    pub flat_lip_share: f64,
}

impl Default for Variation {
    fn default() -> Self {
        Variation {
            size_sd: 0.085,
            aspect_sd: 0.03,
            landmark_sd: 0.02,
            point_sd: 0.008,
            thickness_sd: 0.08,
            flat_lip_share: 0.3,
        }
    }
}

/// A pottery type: a nominal vessel and how its members vary.
#[derive(Debug, Clone, PartialEq)]
pub struct TypeFamily {
    /// Short snake_case name of the type.
    pub name: &'static str,
    /// What the type is and what distinguishes it (one sentence, with period).
    pub description: &'static str,
    /// The nominal vessel (exact geometry, drawing resolution).
    pub nominal: VesselSpec,
    /// Indices into `nominal.outer` of landmark control points whose heights vary between
    /// members (ascending; never the first or the last point).
    pub landmarks: Vec<usize>,
    /// How members vary.
    pub variation: Variation,
}

impl TypeFamily {
    /// Nominal rim diameter (outer edge at the lip's highest point), mm.
    pub fn nominal_rim_diameter_mm(&self) -> Result<f64, SynthError> {
        let s = vessel_section(&self.nominal)?;
        Ok(2.0 * s.outline[s.lip_index][0])
    }

    /// Nominal height (base plane to the lip's highest point), mm.
    pub fn nominal_height_mm(&self) -> Result<f64, SynthError> {
        let s = vessel_section(&self.nominal)?;
        Ok(s.outline[s.lip_index][1])
    }
}

/// The resolution of family members: fine enough for drawings, cheap to build.
fn drawing_resolution() -> Resolution {
    Resolution {
        edge_mm: 1.0,
        fine_edge_mm: 0.5,
        chord_tolerance_mm: 0.02,
    }
}

fn pp(r: f64, z: f64) -> ProfilePoint {
    ProfilePoint::new(r, z)
}

fn cn(r: f64, z: f64) -> ProfilePoint {
    ProfilePoint::corner(r, z)
}

/// A plain vessel spec (no decoration, exact geometry).
fn plain(
    outer: Vec<ProfilePoint>,
    thickness: Vec<[f64; 2]>,
    base: BaseSpec,
    lip: LipShape,
) -> VesselSpec {
    VesselSpec {
        outer,
        thickness,
        base,
        lip,
        grooves: vec![],
        dots: vec![],
        handle: None,
        resolution: drawing_resolution(),
        realism: Realism::none(),
    }
}

fn family(
    name: &'static str,
    description: &'static str,
    nominal: VesselSpec,
    landmarks: &[usize],
    flat_lip_share: f64,
) -> TypeFamily {
    let mut landmarks = landmarks.to_vec();
    landmarks.sort_unstable();
    TypeFamily {
        name,
        description,
        nominal,
        landmarks,
        variation: Variation {
            flat_lip_share,
            ..Variation::default()
        },
    }
}

/// The synthetic typology: fourteen Bronze Age to Roman vessel types, including close pairs
/// (deep vs shallow conical bowl, high vs low carination, cylindrical neck vs everted rim).
pub fn type_families() -> Vec<TypeFamily> {
    let flat = |t: f64| BaseSpec::Flat { thickness_mm: t };
    vec![
        family(
            "conical_bowl_deep",
            "Deep conical bowl (Urnfield, Ha A-B): straight, slightly convex flaring wall on a \
             flat base; height/rim diameter about 0.45.",
            plain(
                vec![
                    pp(36.0, 0.0),
                    pp(50.0, 15.0),
                    pp(66.0, 37.0),
                    pp(80.0, 59.0),
                    pp(90.0, 76.0),
                ],
                vec![[0.0, 6.5], [1.0, 5.0]],
                flat(8.0),
                LipShape::Rounded,
            ),
            &[],
            0.4,
        ),
        family(
            "conical_bowl_shallow",
            "Shallow conical bowl (Urnfield, Ha A-B): as the deep form but lower and wider; \
             height/rim diameter about 0.35.",
            plain(
                vec![
                    pp(38.0, 0.0),
                    pp(55.0, 12.5),
                    pp(73.0, 31.0),
                    pp(88.0, 48.5),
                    pp(95.0, 61.0),
                ],
                vec![[0.0, 6.5], [1.0, 5.0]],
                flat(8.0),
                LipShape::Rounded,
            ),
            &[],
            0.4,
        ),
        family(
            "hemispherical_bowl",
            "Hemispherical bowl (Late Bronze Age): round bottom, evenly curved wall rising to a \
             near-vertical rim.",
            plain(
                vec![
                    pp(0.0, 0.0),
                    pp(30.0, 5.0),
                    pp(52.0, 19.0),
                    pp(66.0, 38.0),
                    pp(72.5, 54.0),
                    pp(73.5, 66.0),
                ],
                vec![[0.0, 6.0], [1.0, 4.5]],
                BaseSpec::Round,
                LipShape::Rounded,
            ),
            &[],
            0.3,
        ),
        family(
            "carinated_bowl_high",
            "Carinated bowl with high carination (Bz D-Ha A): conical lower body to a sharp \
             carination at about two thirds of the height, short inward-leaning upper wall.",
            plain(
                vec![
                    pp(30.0, 0.0),
                    pp(46.0, 12.0),
                    pp(64.0, 30.0),
                    cn(82.0, 47.0),
                    pp(79.0, 57.0),
                    pp(77.0, 70.0),
                ],
                vec![[0.0, 6.0], [0.7, 5.0], [1.0, 4.5]],
                flat(7.0),
                LipShape::Rounded,
            ),
            &[3],
            0.3,
        ),
        family(
            "carinated_bowl_low",
            "Carinated bowl with low carination (Bz D-Ha A): short lower body to a sharp \
             carination at under half the height, tall inward-leaning upper wall.",
            plain(
                vec![
                    pp(32.0, 0.0),
                    pp(52.0, 12.0),
                    cn(80.0, 31.0),
                    pp(77.0, 44.0),
                    pp(75.0, 57.0),
                    pp(74.0, 70.0),
                ],
                vec![[0.0, 6.0], [0.5, 5.0], [1.0, 4.5]],
                flat(7.0),
                LipShape::Rounded,
            ),
            &[2],
            0.3,
        ),
        family(
            "shallow_plate",
            "Shallow plate (Roman): wide flat base, low flaring wall, height/rim diameter about \
             0.17; flat or rounded lip.",
            plain(
                vec![
                    pp(68.0, 0.0),
                    pp(84.0, 5.0),
                    pp(98.0, 14.0),
                    pp(108.0, 26.0),
                    pp(114.0, 38.0),
                ],
                vec![[0.0, 7.0], [1.0, 5.5]],
                flat(7.0),
                LipShape::Rounded,
            ),
            &[],
            0.5,
        ),
        family(
            "ring_foot_bowl",
            "Ring-foot bowl (Roman, sigillata-like): hemispherical body on a low foot ring, the \
             underside recessed inside the ring.",
            plain(
                vec![
                    pp(40.0, 0.0),
                    cn(41.0, 8.0),
                    pp(58.0, 18.0),
                    pp(76.0, 38.0),
                    pp(86.0, 60.0),
                    pp(88.0, 80.0),
                ],
                vec![[0.0, 6.0], [1.0, 4.5]],
                BaseSpec::RingFoot {
                    inner_radius_mm: 34.0,
                    height_mm: 7.0,
                    thickness_mm: 6.0,
                },
                LipShape::Rounded,
            ),
            &[],
            0.2,
        ),
        family(
            "biconical_urn",
            "Biconical urn (Urnfield): large, a sharp carination near mid height, conical \
             shoulder to a concave neck and a slightly flaring rim.",
            plain(
                vec![
                    pp(50.0, 0.0),
                    pp(78.0, 35.0),
                    pp(108.0, 75.0),
                    cn(132.0, 108.0),
                    pp(118.0, 145.0),
                    pp(100.0, 178.0),
                    pp(90.0, 198.0),
                    pp(89.0, 212.0),
                    pp(93.0, 228.0),
                ],
                vec![[0.0, 9.0], [0.5, 7.5], [1.0, 6.0]],
                flat(10.0),
                LipShape::Rounded,
            ),
            &[3, 6],
            0.4,
        ),
        family(
            "s_profile_beaker",
            "S-profile beaker (Early Bronze Age): tall, the maximum diameter below mid height, \
             a concave neck and a slightly flaring rim.",
            plain(
                vec![
                    pp(28.0, 0.0),
                    pp(38.0, 12.0),
                    pp(49.0, 35.0),
                    pp(51.0, 50.0),
                    pp(46.0, 78.0),
                    pp(44.0, 94.0),
                    pp(48.0, 112.0),
                ],
                vec![[0.0, 6.0], [0.4, 5.0], [1.0, 4.0]],
                flat(7.0),
                LipShape::Rounded,
            ),
            &[3, 5],
            0.2,
        ),
        family(
            "cylindrical_necked_jar",
            "Jar with cylindrical neck (Late Bronze Age): globular body, the shoulder meeting a \
             straight vertical neck at an angle.",
            plain(
                vec![
                    pp(42.0, 0.0),
                    pp(70.0, 24.0),
                    pp(92.0, 58.0),
                    pp(96.0, 78.0),
                    pp(86.0, 102.0),
                    cn(64.0, 120.0),
                    pp(62.0, 140.0),
                    pp(63.0, 160.0),
                ],
                vec![[0.0, 8.0], [0.5, 6.5], [1.0, 5.5]],
                flat(9.0),
                LipShape::Rounded,
            ),
            &[3, 5],
            0.5,
        ),
        family(
            "globular_pot_everted",
            "Globular pot with everted rim (Late Bronze/Iron Age): globular body, short concave \
             neck and a rim bent outward at about 55 degrees.",
            plain(
                vec![
                    pp(40.0, 0.0),
                    pp(64.0, 24.0),
                    pp(84.0, 58.0),
                    pp(86.0, 78.0),
                    pp(76.0, 104.0),
                    pp(64.0, 120.0),
                ],
                vec![[0.0, 7.5], [0.5, 6.0], [1.0, 5.0]],
                flat(8.0),
                LipShape::Everted {
                    length_mm: 16.0,
                    angle_deg: 55.0,
                },
            ),
            &[3],
            0.0,
        ),
        family(
            "straight_sided_beaker",
            "Straight-sided beaker (Roman/Iron Age): tall, nearly cylindrical, slightly \
             flaring wall; height/rim diameter about 1.6.",
            plain(
                vec![
                    pp(32.0, 0.0),
                    pp(33.0, 30.0),
                    pp(35.0, 65.0),
                    pp(37.0, 100.0),
                    pp(39.0, 125.0),
                ],
                vec![[0.0, 5.5], [1.0, 4.0]],
                flat(7.0),
                LipShape::Rounded,
            ),
            &[],
            0.4,
        ),
        family(
            "flared_cup",
            "Cup with flared rim (Early Bronze Age): small, a rounded lower body with a \
             near-vertical waist and a concave, widely flaring rim.",
            plain(
                vec![
                    pp(22.0, 0.0),
                    pp(30.0, 8.0),
                    pp(36.0, 20.0),
                    pp(36.0, 32.0),
                    pp(38.0, 42.0),
                    pp(46.0, 54.0),
                ],
                vec![[0.0, 4.5], [1.0, 3.5]],
                flat(5.0),
                LipShape::Rounded,
            ),
            &[3],
            0.2,
        ),
        family(
            "funnel_necked_bowl",
            "Funnel-necked bowl (Neolithic/Bronze Age tradition): low rounded body, an angular \
             neck junction and a tall, straight funnel-shaped neck flaring to the widest rim.",
            plain(
                vec![
                    pp(36.0, 0.0),
                    pp(58.0, 14.0),
                    pp(76.0, 30.0),
                    pp(80.0, 40.0),
                    cn(74.0, 48.0),
                    pp(80.0, 64.0),
                    pp(92.0, 84.0),
                ],
                vec![[0.0, 6.5], [0.5, 5.5], [1.0, 4.5]],
                flat(7.0),
                LipShape::Rounded,
            ),
            &[3, 4],
            0.3,
        ),
    ]
}

/// A normal draw truncated at ±2σ, times `sd`.
fn tnorm(rng: &mut Rng, sd: f64) -> f64 {
    rng.normal().clamp(-2.0, 2.0) * sd
}

/// FNV-1a hash of a name (a stable stream tag per family).
fn name_tag(name: &str) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for b in name.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

/// Member `seed` of a family: the nominal vessel with realistic within-type variation
/// (see [`Variation`]). Deterministic in (family, seed). Control points keep their order in
/// height, corners and the base type; ring-foot proportions scale with the vessel.
pub fn family_member(family: &TypeFamily, seed: u64) -> VesselSpec {
    let mut rng = Rng::stream(seed, TAG_MEMBER ^ name_tag(family.name));
    let v = &family.variation;
    let nom = &family.nominal;
    let n = nom.outer.len();
    let mut spec = nom.clone();
    if n < 2 {
        return spec;
    }
    let round = matches!(nom.base, BaseSpec::Round);
    let z0: Vec<f64> = nom.outer.iter().map(|p| p.z_mm).collect();
    let h0 = z0[n - 1].max(1e-6);
    let r_ref = nom.outer.iter().map(|p| p.r_mm).fold(0.0, f64::max);
    let gap = |z: &[f64], i: usize| -> f64 {
        let lo = if i > 0 {
            z[i] - z[i - 1]
        } else {
            f64::INFINITY
        };
        let hi = if i + 1 < z.len() {
            z[i + 1] - z[i]
        } else {
            f64::INFINITY
        };
        lo.min(hi).max(0.0)
    };

    // Landmark heights, the points between them remapped linearly (order is kept: each
    // anchor moves by at most 30 % of its smaller gap).
    let mut anchors: Vec<(usize, f64)> = vec![(0, z0[0])];
    for &i in &family.landmarks {
        if i == 0 || i + 1 >= n {
            continue;
        }
        let lim = 0.3 * gap(&z0, i);
        let dz = tnorm(&mut rng, v.landmark_sd * h0).clamp(-lim, lim);
        anchors.push((i, z0[i] + dz));
    }
    anchors.push((n - 1, z0[n - 1]));
    let mut z = z0.clone();
    for w in anchors.windows(2) {
        let ((a, za), (b, zb)) = (w[0], w[1]);
        let span = z0[b] - z0[a];
        for j in a..=b {
            let t = if span > 0.0 {
                (z0[j] - z0[a]) / span
            } else {
                0.0
            };
            z[j] = za + (zb - za) * t;
        }
    }

    // Jitter of every control point (the base edge stays on z = 0, a round bottom's first
    // point on the axis).
    let zs = z.clone();
    let mut r: Vec<f64> = nom.outer.iter().map(|p| p.r_mm).collect();
    for j in 0..n {
        let dr = tnorm(&mut rng, v.point_sd * r_ref);
        let lim = 0.25 * gap(&zs, j);
        let dz = tnorm(&mut rng, v.point_sd * 0.5 * h0).clamp(-lim, lim);
        if j == 0 {
            if !round {
                r[0] = (r[0] + dr).max(0.5 * r[0]);
            }
            continue;
        }
        r[j] = (r[j] + dr).max(0.5);
        z[j] += dz;
    }

    // Size and proportions.
    let s = tnorm(&mut rng, v.size_sd).exp();
    let a = tnorm(&mut rng, v.aspect_sd).exp();
    for (j, p) in spec.outer.iter_mut().enumerate() {
        p.r_mm = r[j] * s;
        p.z_mm = z[j] * s * a;
    }

    // Wall thickness: a common factor (larger vessels a little thicker) and a per-knot one.
    let g = 1.0 + tnorm(&mut rng, v.thickness_sd);
    for (k, knot) in spec.thickness.iter_mut().enumerate() {
        let local = 1.0 + tnorm(&mut rng, 0.04);
        let f = (g * s.sqrt() * local).clamp(0.8, 1.2);
        knot[1] = nom.thickness[k][1] * f;
    }
    let fb = (1.0 + tnorm(&mut rng, 0.1)) * s.sqrt();
    spec.base = match nom.base {
        BaseSpec::Flat { thickness_mm } => BaseSpec::Flat {
            thickness_mm: thickness_mm * fb.clamp(0.75, 1.25),
        },
        BaseSpec::RingFoot {
            inner_radius_mm,
            height_mm,
            thickness_mm,
        } => {
            let ratio = inner_radius_mm / nom.outer[0].r_mm.max(1e-6);
            BaseSpec::RingFoot {
                inner_radius_mm: ratio * spec.outer[0].r_mm,
                height_mm: height_mm * s * (1.0 + tnorm(&mut rng, 0.05)),
                thickness_mm: thickness_mm * fb.clamp(0.75, 1.25),
            }
        }
        BaseSpec::Round => BaseSpec::Round,
    };

    // Lip variants within the type.
    let u = rng.uniform();
    spec.lip = match nom.lip {
        LipShape::Everted {
            length_mm,
            angle_deg,
        } => LipShape::Everted {
            length_mm: length_mm * s * (1.0 + tnorm(&mut rng, 0.06)),
            angle_deg: angle_deg + tnorm(&mut rng, 3.0),
        },
        LipShape::Rounded | LipShape::Flat => {
            if u < v.flat_lip_share {
                LipShape::Flat
            } else {
                LipShape::Rounded
            }
        }
    };
    spec.realism = Realism::none();
    spec
}

/// The wall section of a vessel as a closed outline in the (r, z) half plane, mm.
#[derive(Debug, Clone, PartialEq)]
pub struct DrawnSection {
    /// Counter-clockwise, first point not repeated. For a whole vessel: from the base centre
    /// along the underside and the outer wall to the lip, back along the inner wall and the
    /// floor to the floor centre (the axis segment closes it).
    pub outline: Vec<[f64; 2]>,
    /// Index of the lip's highest point (for a flat lip: its outer edge).
    pub lip_index: usize,
    /// Whether the outline is closed by a segment of the axis (r = 0).
    pub reaches_axis: bool,
}

impl DrawnSection {
    /// Height of the outline (highest minus lowest z), mm.
    pub fn height(&self) -> f64 {
        let (lo, hi) = self
            .outline
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p[1]), hi.max(p[1]))
            });
        if hi >= lo { hi - lo } else { 0.0 }
    }
}

/// The ideal wall section of `spec` (realism ignored), built at the spec's resolution.
pub fn vessel_section(spec: &VesselSpec) -> Result<DrawnSection, SynthError> {
    let ideal = spec.ideal();
    let g = build_vessel(&ideal, &ideal.resolution)?;
    let outline = g.section.pts.iter().map(|p| [p.x, p.y]).collect();
    Ok(DrawnSection {
        outline,
        lip_index: g.landmarks.lip_top,
        reaches_axis: true,
    })
}

fn to_vecs(pts: &[[f64; 2]]) -> Vec<DVec2> {
    pts.iter().map(|p| DVec2::new(p[0], p[1])).collect()
}

fn to_arrays(pts: &[DVec2]) -> Vec<[f64; 2]> {
    pts.iter().map(|p| [p.x, p.y]).collect()
}

/// A break line `z = z0 + slope·clamp(r − r0, ±w) + amp·sin(2π r / wavelength + phase)`: a
/// graph over r, oblique only near the wall (within `w` = `half_width`); the kept part lies
/// above it.
#[derive(Debug, Clone, Copy)]
struct Cut {
    z0: f64,
    r0: f64,
    slope: f64,
    half_width: f64,
    amp: f64,
    wavelength: f64,
    phase: f64,
}

impl Cut {
    fn f(&self, r: f64) -> f64 {
        self.z0
            + self.slope * (r - self.r0).clamp(-self.half_width, self.half_width)
            + self.amp * (2.0 * PI * r / self.wavelength + self.phase).sin()
    }

    fn g(&self, p: DVec2) -> f64 {
        p.y - self.f(p.x)
    }

    /// Sampling step along r that resolves the wave.
    fn step(&self) -> f64 {
        self.wavelength / 24.0
    }
}

/// Where the boundary of a polygon crosses the cut.
#[derive(Debug, Clone, Copy)]
struct Crossing {
    edge: usize,
    p: DVec2,
    /// Entering the kept side (g goes from < 0 to ≥ 0).
    entry: bool,
}

/// The r at the middle of the wall where the horizontal z = `z` crosses the boundary next to
/// `top`, walking both ways round the polygon (the top point's r when there is none).
fn wall_middle(poly: &[DVec2], top: usize, z: f64) -> f64 {
    let n = poly.len();
    let walk = |forward: bool| -> Option<f64> {
        let mut i = top;
        for _ in 0..n {
            let j = if forward {
                (i + 1) % n
            } else {
                (i + n - 1) % n
            };
            let (a, b) = (poly[i], poly[j]);
            if a.y >= z && b.y < z {
                let t = (a.y - z) / (a.y - b.y);
                return Some(a.x + (b.x - a.x) * t);
            }
            i = j;
        }
        None
    };
    match (walk(true), walk(false)) {
        (Some(a), Some(b)) => 0.5 * (a + b),
        (Some(a), None) | (None, Some(a)) => a,
        (None, None) => poly[top].x,
    }
}

/// The component above `cut` of a counter-clockwise simple polygon that contains vertex
/// `top` (which must lie above the cut), closed along the cut. Returns the outline, starting
/// at the point where the boundary enters the kept side before reaching `top`, and the index
/// of `top` in it. `None` when the walk does not close consistently.
fn crop_above(poly: &[DVec2], top: usize, cut: &Cut) -> Option<(Vec<DVec2>, usize)> {
    let n = poly.len();
    if n < 3 || cut.g(poly[top]) < 0.0 {
        return None;
    }
    // Rotate so that the top is vertex 0.
    let p: Vec<DVec2> = (0..n).map(|i| poly[(top + i) % n]).collect();
    let inside = |q: DVec2| cut.g(q) >= 0.0;
    let step = cut.step();
    let mut cross: Vec<Crossing> = Vec::new();
    for e in 0..n {
        let (a, b) = (p[e], p[(e + 1) % n]);
        let m = (((b.x - a.x).abs() / step).ceil() as usize).clamp(1, 100_000);
        let at = |t: f64| a + (b - a) * t;
        for k in 0..m {
            let (t0, t1) = (k as f64 / m as f64, (k + 1) as f64 / m as f64);
            let (i0, i1) = (inside(at(t0)), inside(at(t1)));
            if i0 == i1 {
                continue;
            }
            let (mut lo, mut hi) = (t0, t1);
            for _ in 0..48 {
                let mid = 0.5 * (lo + hi);
                if inside(at(mid)) == i0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let q = at(0.5 * (lo + hi));
            cross.push(Crossing {
                edge: e,
                p: DVec2::new(q.x, cut.f(q.x)),
                entry: !i0,
            });
        }
    }
    if cross.is_empty() {
        return Some((p, 0));
    }
    // Order along the cut (increasing r).
    let mut by_r: Vec<usize> = (0..cross.len()).collect();
    by_r.sort_by(|&i, &j| cross[i].p.x.total_cmp(&cross[j].p.x));
    let mut rank = vec![0usize; cross.len()];
    for (k, &i) in by_r.iter().enumerate() {
        rank[i] = k;
    }
    let mut out: Vec<DVec2> = vec![p[0]];
    let mut start = 0usize;
    let mut v = 0usize;
    let mut ci = 0usize;
    let mut guard = 0usize;
    loop {
        guard += 1;
        if guard > 4 * (n + cross.len()) + 16 {
            return None;
        }
        if ci < cross.len() && cross[ci].edge == v {
            let x = cross[ci];
            if x.entry {
                return None;
            }
            out.push(x.p);
            let k = rank[ci] + 1;
            if k >= by_r.len() {
                return None;
            }
            let j = by_r[k];
            let y = cross[j];
            if !y.entry || j < ci {
                return None;
            }
            let mut r = x.p.x + step;
            while r < y.p.x - 0.5 * step {
                out.push(DVec2::new(r, cut.f(r)));
                r += step;
            }
            start = out.len();
            out.push(y.p);
            v = y.edge;
            ci = j + 1;
        } else {
            v += 1;
            if v == n {
                break;
            }
            out.push(p[v]);
        }
    }
    // Drop (cyclically) consecutive near-duplicates, keeping the top and the start.
    let mut keep: Vec<DVec2> = Vec::with_capacity(out.len());
    let mut top_idx = 0usize;
    let mut start_idx = 0usize;
    for (i, q) in out.iter().enumerate() {
        let dup = keep
            .last()
            .is_some_and(|l: &DVec2| (*l - *q).length() < 1e-9);
        if dup {
            if i == start {
                start_idx = keep.len() - 1;
            }
            continue;
        }
        if i == start {
            start_idx = keep.len();
        }
        keep.push(*q);
    }
    if keep.len() >= 2 && (keep[keep.len() - 1] - keep[0]).length() < 1e-9 {
        if start_idx == keep.len() - 1 {
            start_idx = 0;
        }
        keep.pop();
    }
    if keep.len() < 3 {
        return None;
    }
    let m = keep.len();
    let rotated: Vec<DVec2> = (0..m).map(|i| keep[(start_idx + i) % m]).collect();
    top_idx = (top_idx + m - start_idx) % m;
    Some((rotated, top_idx))
}

/// The shape of a break: wave amplitude and wavelength, half width of the oblique part.
#[derive(Debug, Clone, Copy)]
struct BreakShape {
    amp: f64,
    wavelength: f64,
    half_width: f64,
    /// Largest obliqueness of the break (degrees).
    max_tilt_deg: f64,
}

/// Crop a counter-clockwise polygon (y up) above a wavy, oblique break at `z_break`; slope
/// (up to `max_tilt_deg`) and phase are drawn from `rng`. Falls back to a straight horizontal break, then to
/// the whole polygon.
fn crop_with_break(
    poly: &[DVec2],
    top: usize,
    z_break: f64,
    shape: BreakShape,
    rng: &mut Rng,
) -> (Vec<DVec2>, usize) {
    let slope = (shape.max_tilt_deg * rng.range(-1.0, 1.0))
        .to_radians()
        .tan();
    let phase = rng.range(0.0, 2.0 * PI);
    let r0 = wall_middle(poly, top, z_break);
    let wavy = Cut {
        z0: z_break,
        r0,
        slope,
        half_width: shape.half_width,
        amp: shape.amp,
        wavelength: shape.wavelength.max(1e-9),
        phase,
    };
    if let Some(c) = crop_above(poly, top, &wavy) {
        return c;
    }
    let straight = Cut {
        slope: 0.0,
        amp: 0.0,
        ..wavy
    };
    crop_above(poly, top, &straight).unwrap_or_else(|| (poly.to_vec(), top))
}

/// A rim sherd's section as drawn: the part of `section` above a break `keep_fraction`
/// (clamped to 0.02..=1) of the section's height below the lip, the break slightly wavy
/// (amplitude 0.2–0.5 mm, at most 2.5 % of the kept height; wavelength 8–20 mm) and oblique
/// (up to ±6° near the wall, less for breaks under 30 mm below the lip); the component containing
/// the lip, closed along the break, starting at the break on the outer wall.
/// `reaches_axis` is false unless the break lies so low that the axis segment survives.
pub fn crop_rim(section: &DrawnSection, keep_fraction: f64, seed: u64) -> DrawnSection {
    let poly = to_vecs(&section.outline);
    if poly.len() < 3 || section.lip_index >= poly.len() {
        return section.clone();
    }
    let mut rng = Rng::stream(seed, TAG_CROP);
    let f = keep_fraction.clamp(0.02, 1.0);
    let top = poly[section.lip_index].y;
    let z_break = top - f * section.height();
    // Shallow breaks (small sherds) are less wavy and less oblique.
    let depth = f * section.height();
    let shape = BreakShape {
        amp: rng.range(0.2, 0.5).min(0.025 * depth),
        wavelength: rng.range(8.0, 20.0),
        half_width: 12.0,
        max_tilt_deg: 6.0 * (depth / 30.0).min(1.0),
    };
    let (out, lip_index) = crop_with_break(&poly, section.lip_index, z_break, shape, &mut rng);
    let m = out.len();
    let reaches_axis = (0..m).any(|i| out[i].x.abs() < 1e-9 && out[(i + 1) % m].x.abs() < 1e-9);
    DrawnSection {
        outline: to_arrays(&out),
        lip_index,
        reaches_axis,
    }
}

/// Units of an SVG drawing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SvgUnits {
    /// `width`/`height` in mm with a `viewBox`: one user unit is one paper millimetre.
    Mm,
    /// Bare numbers: no absolute scale.
    Px,
}

/// Which side of the axis the section is drawn on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SvgSide {
    Left,
    Right,
}

/// The SVG element the section is written as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SvgElement {
    /// `<polygon points="…">`.
    Polygon,
    /// `<polyline points="…">`, closed by repeating the first point.
    Polyline,
    /// `<path d="M … L … Z">`.
    PathAbsolute,
    /// `<path d="m … l/h/v/c … z">` with relative commands, some segments as cubic curves
    /// through the points.
    PathRelative,
    /// A `<polygon>` inside `<g transform="translate(..) scale(..)">`, its coordinates
    /// pre-transformed inversely.
    InGroupTransform,
}

/// How an independent draughtsman draws a profile.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DrawingStyle {
    /// Hand tremor: σ (mm) of a smooth displacement along the normal, correlated over a few mm.
    pub noise_mm: f64,
    /// Douglas–Peucker vertex reduction tolerance (mm); 0 keeps every vertex.
    pub simplify_mm: f64,
    /// The drawing not quite upright: rotation about the lip (degrees, counter-clockwise in
    /// the (r, z) plane).
    pub tilt_deg: f64,
    /// Relative error of the stated scale: the drawing is `1 + scale_error` times as large as
    /// the stated scale says.
    pub scale_error: f64,
    /// Stated paper units per object mm (1:2 in mm = 0.5; px per mm at some dpi and scale).
    pub drawing_scale: f64,
    pub units: SvgUnits,
    pub side: SvgSide,
    /// Draw the dash-dot axis as a `<line>`.
    pub with_axis_line: bool,
    pub element: SvgElement,
}

impl DrawingStyle {
    /// An exact drawing: no tremor, no simplification, upright, true scale 1:1 in mm, left
    /// side, axis drawn, a polygon.
    pub fn exact() -> DrawingStyle {
        DrawingStyle {
            noise_mm: 0.0,
            simplify_mm: 0.0,
            tilt_deg: 0.0,
            scale_error: 0.0,
            drawing_scale: 1.0,
            units: SvgUnits::Mm,
            side: SvgSide::Left,
            with_axis_line: true,
            element: SvgElement::Polygon,
        }
    }

    /// A plausible random style: tremor 0.05–0.4 mm, simplification 0.05–0.5 mm, tilt
    /// ±1.5°, scale error ±3 %, scale 1:1, 1:2 or 1:3 in mm or 96/150/300 dpi in px,
    /// mostly the left side, mostly with the axis.
    pub fn random(seed: u64) -> DrawingStyle {
        let mut rng = Rng::stream(seed, TAG_STYLE);
        let noise_mm = rng.range(0.05, 0.4);
        let simplify_mm = rng.range(0.05, 0.5);
        let tilt_deg = rng.range(-1.5, 1.5);
        let scale_error = rng.range(-0.03, 0.03);
        let units = if rng.uniform() < 0.5 {
            SvgUnits::Mm
        } else {
            SvgUnits::Px
        };
        let ratio = [1.0, 0.5, 1.0 / 3.0][rng.below(3)];
        let drawing_scale = match units {
            SvgUnits::Mm => ratio,
            SvgUnits::Px => ratio * [96.0, 150.0, 300.0][rng.below(3)] / 25.4,
        };
        let side = if rng.uniform() < 0.75 {
            SvgSide::Left
        } else {
            SvgSide::Right
        };
        let with_axis_line = rng.uniform() < 0.7;
        let element = [
            SvgElement::Polygon,
            SvgElement::Polyline,
            SvgElement::PathAbsolute,
            SvgElement::PathRelative,
            SvgElement::InGroupTransform,
        ][rng.below(5)];
        DrawingStyle {
            noise_mm,
            simplify_mm,
            tilt_deg,
            scale_error,
            drawing_scale,
            units,
            side,
            with_axis_line,
            element,
        }
    }
}

/// An SVG drawing of a section and what an importer should recover from it.
#[derive(Debug, Clone, PartialEq)]
pub struct SvgDrawing {
    /// The SVG document.
    pub svg: String,
    /// Object mm per SVG user unit as the file claims it (its mm units and the stated scale,
    /// which is also written in `<desc>`); `None` for px drawings (no absolute scale).
    pub mm_per_unit_claimed: Option<f64>,
    /// The true object mm per SVG user unit (the claim corrected by the scale error).
    pub mm_per_unit_true: f64,
    /// The axis position (x, user units of the root).
    pub axis_x: f64,
    pub side: SvgSide,
}

/// Outward-agnostic unit normals of a closed ring (perpendicular to next − previous).
fn ring_normals(pts: &[DVec2]) -> Vec<DVec2> {
    let n = pts.len();
    (0..n)
        .map(|i| perp_ccw((pts[(i + 1) % n] - pts[(i + n - 1) % n]).normalize_or_zero()))
        .collect()
}

/// A smooth random field along a closed ring: Gaussian-smoothed white noise in arc length
/// with autocorrelation `exp(−d²/(2ℓ²))`, ℓ = `corr`, scaled to RMS `sigma` on its grid;
/// `corr ≤ 0` gives independent values per vertex.
fn ring_noise(pts: &[DVec2], sigma: f64, corr: f64, rng: &mut Rng) -> Vec<f64> {
    let n = pts.len();
    if sigma <= 0.0 || n == 0 {
        return vec![0.0; n];
    }
    if corr <= 0.0 {
        return (0..n).map(|_| sigma * rng.normal()).collect();
    }
    let mut s = Vec::with_capacity(n);
    let mut acc = 0.0;
    for i in 0..n {
        s.push(acc);
        acc += (pts[(i + 1) % n] - pts[i]).length();
    }
    let total = acc;
    if total <= 0.0 {
        return vec![0.0; n];
    }
    let m = ((total / (corr / 4.0)).ceil() as usize).clamp(16, 20_000);
    let h = total / m as f64;
    let white: Vec<f64> = (0..m).map(|_| rng.normal()).collect();
    let sk = corr / std::f64::consts::SQRT_2 / h;
    let half = ((3.0 * sk).ceil() as usize).min((m - 1) / 2);
    let kernel: Vec<f64> = (0..=half)
        .map(|j| (-(j as f64).powi(2) / (2.0 * sk * sk)).exp())
        .collect();
    let mut field = vec![0.0; m];
    for (k, f) in field.iter_mut().enumerate() {
        let mut v = kernel[0] * white[k];
        for (j, w) in kernel.iter().enumerate().skip(1) {
            v += w * (white[(k + j) % m] + white[(k + m - j) % m]);
        }
        *f = v;
    }
    let rms = (field.iter().map(|x| x * x).sum::<f64>() / m as f64).sqrt();
    if rms <= 0.0 {
        return vec![0.0; n];
    }
    s.iter()
        .map(|&si| {
            let x = si / h;
            let k = (x.floor() as usize).min(m - 1);
            let t = x - k as f64;
            sigma / rms * (field[k] * (1.0 - t) + field[(k + 1) % m] * t)
        })
        .collect()
}

/// Douglas–Peucker on an open chain: marks the kept vertices of `pts[a..=b]`.
fn dp_chain(pts: &[DVec2], a: usize, b: usize, tol: f64, keep: &mut [bool]) {
    let mut stack = vec![(a, b)];
    while let Some((i, j)) = stack.pop() {
        if j <= i + 1 {
            continue;
        }
        let (p, q) = (pts[i], pts[j]);
        let d = q - p;
        let len = d.length();
        let mut best = (0.0, i);
        for (k, &x) in pts.iter().enumerate().take(j).skip(i + 1) {
            let dist = if len > 0.0 {
                (x - p).perp_dot(d).abs() / len
            } else {
                (x - p).length()
            };
            if dist > best.0 {
                best = (dist, k);
            }
        }
        if best.0 > tol {
            keep[best.1] = true;
            stack.push((i, best.1));
            stack.push((best.1, j));
        }
    }
}

/// Simplify a closed ring with Douglas–Peucker, keeping the `anchors` (sorted, distinct).
/// Returns the kept indices.
fn simplify_ring(pts: &[DVec2], anchors: &[usize], tol: f64) -> Vec<usize> {
    let n = pts.len();
    if tol <= 0.0 || n < 4 || anchors.is_empty() {
        return (0..n).collect();
    }
    let mut keep = vec![false; n];
    for &a in anchors {
        keep[a] = true;
    }
    // Unroll the ring once so every chain between consecutive anchors is contiguous.
    let ext: Vec<DVec2> = (0..2 * n).map(|i| pts[i % n]).collect();
    let mut keep_ext = vec![false; 2 * n];
    for (k, &a) in anchors.iter().enumerate() {
        let b = if k + 1 < anchors.len() {
            anchors[k + 1]
        } else {
            anchors[0] + n
        };
        dp_chain(&ext, a, b, tol, &mut keep_ext);
    }
    for (i, k) in keep_ext.iter().enumerate() {
        if *k {
            keep[i % n] = true;
        }
    }
    (0..n).filter(|&i| keep[i]).collect()
}

/// A number for SVG: fixed decimals, trailing zeros and "-0" removed.
fn num(x: f64, dec: usize) -> String {
    crate::render::hatch::num(x, dec)
}

fn round_to(x: f64, dec: usize) -> f64 {
    let f = 10f64.powi(dec as i32);
    (x * f).round() / f
}

/// Draw a section as an SVG figure in `style`: the section filled black on the chosen side of
/// a vertical axis (x = `axis_x`), the lip at the top, y down; optionally the dash-dot axis
/// line and (chosen by `seed`) a horizontal rim line across both halves. Tremor, vertex
/// reduction (the lip and axis vertices are kept) and tilt about the lip are applied in mm
/// before scaling; the axis line is drawn where the untilted axis is, so the rim radius is
/// exact at the lip.
pub fn draw_profile_svg(section: &DrawnSection, style: &DrawingStyle, seed: u64) -> SvgDrawing {
    let mut rng = Rng::stream(seed, TAG_DRAW);
    let mut pts = to_vecs(&section.outline);
    let n = pts.len();
    let lip = section.lip_index.min(n.saturating_sub(1));

    // Hand tremor along the normals (axis vertices stay on the axis).
    let corr = rng.range(2.0, 5.0);
    if style.noise_mm > 0.0 && n >= 3 {
        let d = ring_noise(&pts, style.noise_mm, corr, &mut rng);
        let nrm = ring_normals(&pts);
        for i in 0..n {
            if pts[i].x.abs() > 1e-9 {
                pts[i] += nrm[i] * d[i];
            }
        }
    }
    // Vertex reduction.
    let mut anchors: Vec<usize> = (0..n)
        .filter(|&i| i == 0 || i == lip || section.outline[i][0].abs() < 1e-9)
        .collect();
    anchors.dedup();
    let kept = simplify_ring(&pts, &anchors, style.simplify_mm);
    let lip_k = kept.iter().position(|&i| i == lip).unwrap_or(0);
    let mut pts: Vec<DVec2> = kept.iter().map(|&i| pts[i]).collect();
    // Tilt about the lip.
    if style.tilt_deg != 0.0 && !pts.is_empty() {
        let c = pts[lip_k];
        let (s, co) = style.tilt_deg.to_radians().sin_cos();
        for p in pts.iter_mut() {
            let d = *p - c;
            *p = c + DVec2::new(co * d.x - s * d.y, s * d.x + co * d.y);
        }
    }

    // Paper mapping.
    let k = style.drawing_scale.abs().max(1e-9) * (1.0 + style.scale_error);
    let dec = match style.units {
        SvgUnits::Mm => 3,
        SvgUnits::Px => 2,
    };
    let (mut r_max, mut z_min, mut z_max) = (0.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for p in &pts {
        r_max = r_max.max(p.x.abs());
        z_min = z_min.min(p.y);
        z_max = z_max.max(p.y);
    }
    if pts.is_empty() {
        (z_min, z_max) = (0.0, 0.0);
    }
    let margin = 10.0 * k;
    let offset = rng.range(0.0, 20.0) * k;
    let axis_x = round_to(margin + r_max * k + offset, 1);
    let width = round_to(axis_x + r_max * k + margin, 1);
    let y_top = round_to(margin, 1);
    let height = round_to(y_top + (z_max - z_min) * k + margin, 1);
    let sign = match style.side {
        SvgSide::Left => -1.0,
        SvgSide::Right => 1.0,
    };
    let user: Vec<DVec2> = pts
        .iter()
        .map(|p| {
            DVec2::new(
                round_to(axis_x + sign * p.x * k, dec),
                round_to(y_top + (z_max - p.y) * k, dec),
            )
        })
        .collect();

    let mut svg = String::new();
    let (w, h) = (num(width, 1), num(height, 1));
    svg.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    match style.units {
        SvgUnits::Mm => {
            let _ = writeln!(
                svg,
                "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}mm\" height=\"{h}mm\" \
                 viewBox=\"0 0 {w} {h}\">"
            );
        }
        SvgUnits::Px => {
            let _ = writeln!(
                svg,
                "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" \
                 viewBox=\"0 0 {w} {h}\">"
            );
        }
    }
    let ratio = 1.0 / style.drawing_scale.abs().max(1e-9);
    match style.units {
        SvgUnits::Mm => {
            let _ = writeln!(
                svg,
                "  <desc>profile section, scale 1:{}</desc>",
                num(ratio, 2)
            );
        }
        SvgUnits::Px => svg.push_str("  <desc>profile section</desc>\n"),
    }
    let stroke = num(0.25 * k.max(0.4), 3);
    if style.with_axis_line {
        let dash = [num(6.0 * k, 2), num(1.5 * k, 2), num(0.6 * k, 2)];
        let _ = writeln!(
            svg,
            "  <line class=\"axis\" x1=\"{a}\" y1=\"{y1}\" x2=\"{a}\" y2=\"{y2}\" stroke=\"black\" \
             stroke-width=\"{stroke}\" stroke-dasharray=\"{} {} {} {}\" fill=\"none\"/>",
            dash[0],
            dash[1],
            dash[2],
            dash[1],
            a = num(axis_x, 1),
            y1 = num(0.5 * margin, 2),
            y2 = num(height - 0.5 * margin, 2),
        );
    }
    if rng.uniform() < 0.5 && !user.is_empty() {
        let l = user[lip_k];
        let _ = writeln!(
            svg,
            "  <line class=\"rim\" x1=\"{}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"black\" \
             stroke-width=\"{stroke}\"/>",
            num(l.x, dec),
            num(2.0 * axis_x - l.x, dec),
            y = num(l.y, dec),
        );
    }
    let point_list = |pts: &[DVec2], dec: usize, close: bool| -> String {
        let mut s = String::new();
        for (i, p) in pts.iter().enumerate() {
            if i > 0 {
                s.push(' ');
            }
            let _ = write!(s, "{},{}", num(p.x, dec), num(p.y, dec));
        }
        if close && let Some(p) = pts.first() {
            let _ = write!(s, " {},{}", num(p.x, dec), num(p.y, dec));
        }
        s
    };
    match style.element {
        SvgElement::Polygon => {
            let _ = writeln!(
                svg,
                "  <polygon class=\"section\" points=\"{}\" fill=\"black\" stroke=\"none\"/>",
                point_list(&user, dec, false)
            );
        }
        SvgElement::Polyline => {
            let _ = writeln!(
                svg,
                "  <polyline class=\"section\" points=\"{}\" fill=\"black\" stroke=\"none\"/>",
                point_list(&user, dec, true)
            );
        }
        SvgElement::PathAbsolute => {
            let mut d = String::new();
            for (i, p) in user.iter().enumerate() {
                let cmd = if i == 0 { "M" } else { "L" };
                let _ = write!(d, "{cmd}{} {} ", num(p.x, dec), num(p.y, dec));
            }
            d.push('Z');
            let _ = writeln!(
                svg,
                "  <path class=\"section\" d=\"{d}\" fill=\"black\" stroke=\"none\"/>"
            );
        }
        SvgElement::PathRelative => {
            let d = relative_path(&user, dec, &mut rng);
            let _ = writeln!(
                svg,
                "  <path class=\"section\" d=\"{d}\" fill=\"black\" stroke=\"none\"/>"
            );
        }
        SvgElement::InGroupTransform => {
            let s = [k, 2.0, 0.5][rng.below(3)];
            let (tx, ty) = (axis_x, y_top);
            let inner: Vec<DVec2> = user
                .iter()
                .map(|p| DVec2::new((p.x - tx) / s, (p.y - ty) / s))
                .collect();
            let _ = writeln!(
                svg,
                "  <g transform=\"translate({} {}) scale({})\">\n    <polygon class=\"section\" \
                 points=\"{}\" fill=\"black\" stroke=\"none\"/>\n  </g>",
                num(tx, 1),
                num(ty, 1),
                num(s, 9),
                point_list(&inner, 6, false)
            );
        }
    }
    svg.push_str("</svg>\n");
    let mm_per_unit_true = 1.0 / k;
    let mm_per_unit_claimed = match style.units {
        SvgUnits::Mm => Some(ratio),
        SvgUnits::Px => None,
    };
    SvgDrawing {
        svg,
        mm_per_unit_claimed,
        mm_per_unit_true,
        axis_x,
        side: style.side,
    }
}

/// A relative path through `pts` (already rounded to `dec`): `m`, then `h`/`v` for axis-
/// parallel steps, a quarter of the others as cubic `c` curves through the points
/// (Catmull–Rom control points), the rest `l`; closed with `z`.
fn relative_path(pts: &[DVec2], dec: usize, rng: &mut Rng) -> String {
    let n = pts.len();
    let mut d = String::new();
    if n == 0 {
        return d;
    }
    let _ = write!(d, "m{},{}", num(pts[0].x, dec), num(pts[0].y, dec));
    for i in 1..n {
        let (a, b) = (pts[i - 1], pts[i]);
        let dx = round_to(b.x - a.x, dec);
        let dy = round_to(b.y - a.y, dec);
        let curve = rng.uniform() < 0.25;
        if dy == 0.0 && dx != 0.0 {
            let _ = write!(d, " h{}", num(dx, dec));
        } else if dx == 0.0 && dy != 0.0 {
            let _ = write!(d, " v{}", num(dy, dec));
        } else if curve && i >= 2 && i + 1 < n {
            let c1 = (pts[i] - pts[i - 2]) / 6.0;
            let c2 = pts[i] - (pts[i + 1] - pts[i - 1]) / 6.0 - a;
            let _ = write!(
                d,
                " c{},{} {},{} {},{}",
                num(c1.x, dec),
                num(c1.y, dec),
                num(c2.x, dec),
                num(c2.y, dec),
                num(dx, dec),
                num(dy, dec)
            );
        } else {
            let _ = write!(d, " l{},{}", num(dx, dec), num(dy, dec));
        }
    }
    d.push_str(" z");
    d
}

/// How to distort an outline in drawing units (see [`distort_outline`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Distortion {
    /// σ of the correlated displacement along the normal (drawing units); 0 for none.
    pub noise: f64,
    /// Correlation length ℓ of the noise along the outline (units; autocorrelation
    /// `exp(−d²/(2ℓ²))`); ≤ 0 for independent per-vertex noise.
    pub correlation: f64,
    /// Scale factor about the axis at the top's height (about the top point when the axis is
    /// unknown); 1 for none.
    pub scale: f64,
    /// Rotation about the top point (degrees; counter-clockwise on the page).
    pub tilt_deg: f64,
    /// Keep only the part above a break at this fraction (0..1] of the height below the top
    /// (a rim sherd); `None` keeps all.
    pub crop_fraction: Option<f64>,
}

impl Distortion {
    /// No distortion at all.
    pub const fn none() -> Distortion {
        Distortion {
            noise: 0.0,
            correlation: 0.0,
            scale: 1.0,
            tilt_deg: 0.0,
            crop_fraction: None,
        }
    }
}

/// Distort a closed outline given in SVG-like coordinates (x right, y down, any units):
/// correlated noise along the normals (vertices on a known axis keep their x), scaling by
/// `scale` about the axis at the top's height (so `axis_x` stays valid), tilt about the top
/// (lowest y) point, and an optional rim crop with a slightly wavy, oblique break. The
/// coordinates are not renormalised, so `axis_x` remains the axis position. The orientation
/// of the input is preserved; with no distortion the input is returned unchanged.
pub fn distort_outline(
    outline: &[[f64; 2]],
    axis_x: Option<f64>,
    d: &Distortion,
    seed: u64,
) -> Vec<[f64; 2]> {
    let n = outline.len();
    if n < 3 {
        return outline.to_vec();
    }
    let mut rng = Rng::stream(seed, TAG_DISTORT);
    let mut pts = to_vecs(outline);
    if d.noise > 0.0 {
        let disp = ring_noise(&pts, d.noise, d.correlation, &mut rng);
        let nrm = ring_normals(&pts);
        for i in 0..n {
            let mut v = nrm[i] * disp[i];
            if axis_x.is_some_and(|a| (pts[i].x - a).abs() < 1e-9) {
                v.x = 0.0;
            }
            pts[i] += v;
        }
    }
    let top_of = |pts: &[DVec2]| -> usize {
        (0..pts.len())
            .min_by(|&i, &j| pts[i].y.total_cmp(&pts[j].y))
            .unwrap_or(0)
    };
    let top = top_of(&pts);
    if d.scale != 1.0 {
        let c = DVec2::new(axis_x.unwrap_or(pts[top].x), pts[top].y);
        for p in pts.iter_mut() {
            *p = c + (*p - c) * d.scale;
        }
    }
    if d.tilt_deg != 0.0 {
        let c = pts[top];
        // y down: a counter-clockwise rotation on the page is clockwise in these coordinates.
        let (s, co) = (-d.tilt_deg).to_radians().sin_cos();
        for p in pts.iter_mut() {
            let v = *p - c;
            *p = c + DVec2::new(co * v.x - s * v.y, s * v.x + co * v.y);
        }
    }
    if let Some(f) = d.crop_fraction {
        // Work with y up and counter-clockwise.
        let mut up: Vec<DVec2> = pts.iter().map(|p| DVec2::new(p.x, -p.y)).collect();
        let reversed = signed_area(&up) < 0.0;
        if reversed {
            up.reverse();
        }
        let top = (0..up.len())
            .max_by(|&i, &j| up[i].y.total_cmp(&up[j].y))
            .unwrap_or(0);
        let (lo, hi) = up
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.y), hi.max(p.y))
            });
        let height = hi - lo;
        let f = f.clamp(0.02, 1.0);
        let z_break = hi - f * height;
        let shape = BreakShape {
            amp: (0.005 * height * rng.range(0.5, 1.0)).min(0.025 * f * height),
            wavelength: 0.12 * height * rng.range(0.7, 1.7),
            half_width: 0.15 * height,
            max_tilt_deg: 6.0 * (f / 0.3).min(1.0),
        };
        let (mut out, _) = crop_with_break(&up, top, z_break, shape, &mut rng);
        if reversed {
            out.reverse();
        }
        pts = out.iter().map(|p| DVec2::new(p.x, -p.y)).collect();
    }
    to_arrays(&pts)
}

#[cfg(test)]
mod tests {
    use std::sync::OnceLock;

    use super::*;
    use crate::synth::geom2::is_simple_polygon;

    const SEEDS: u64 = 30;

    /// Every family with the sections of its first `SEEDS` members (built once per process).
    fn members() -> &'static Vec<(TypeFamily, Vec<DrawnSection>)> {
        static CELL: OnceLock<Vec<(TypeFamily, Vec<DrawnSection>)>> = OnceLock::new();
        CELL.get_or_init(|| {
            use rayon::prelude::*;
            type_families()
                .into_par_iter()
                .map(|f| {
                    let secs = (0..SEEDS)
                        .map(|seed| match vessel_section(&family_member(&f, seed)) {
                            Ok(s) => s,
                            Err(e) => panic!("{} seed {seed}: {e}", f.name),
                        })
                        .collect();
                    (f, secs)
                })
                .collect()
        })
    }

    fn family_named(name: &str) -> &'static (TypeFamily, Vec<DrawnSection>) {
        match members().iter().find(|(f, _)| f.name == name) {
            Some(m) => m,
            None => panic!("no family {name}"),
        }
    }

    fn rim_diameter(s: &DrawnSection) -> f64 {
        2.0 * s.outline[s.lip_index][0]
    }

    fn height(s: &DrawnSection) -> f64 {
        s.outline[s.lip_index][1]
    }

    /// Height of the widest point of the outer wall (before the lip) over the height.
    fn max_diameter_position(s: &DrawnSection) -> f64 {
        let k = (0..s.lip_index)
            .max_by(|&i, &j| s.outline[i][0].total_cmp(&s.outline[j][0]))
            .unwrap_or(0);
        s.outline[k][1] / height(s)
    }

    fn mean_sd(v: &[f64]) -> (f64, f64) {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
        (m, var.sqrt())
    }

    fn assert_valid(s: &DrawnSection, what: &str) {
        let poly = to_vecs(&s.outline);
        assert!(is_simple_polygon(&poly), "{what}: not simple");
        assert!(signed_area(&poly) > 0.0, "{what}: not counter-clockwise");
        let top = s.outline[s.lip_index][1];
        assert!(
            s.outline.iter().all(|p| p[1] <= top + 1e-9),
            "{what}: the lip is not the highest point"
        );
    }

    #[test]
    #[ignore = "prints the family table and timings"]
    fn family_table() {
        let t0 = std::time::Instant::now();
        let fams = type_families();
        for f in &fams {
            let _ = vessel_section(&family_member(f, 0)).unwrap();
        }
        eprintln!("one build per family: {:?}", t0.elapsed());
        let t1 = std::time::Instant::now();
        let _ = members();
        eprintln!("members: {:?}", t1.elapsed());
        for (f, secs) in members() {
            let n = vessel_section(&f.nominal).unwrap();
            let hd: Vec<f64> = secs.iter().map(|s| height(s) / rim_diameter(s)).collect();
            let mp: Vec<f64> = secs.iter().map(max_diameter_position).collect();
            let (m1, s1) = mean_sd(&hd);
            let (m2, s2) = mean_sd(&mp);
            let d: Vec<f64> = secs.iter().map(rim_diameter).collect();
            let (md, sd) = mean_sd(&d);
            eprintln!(
                "{:24} rim {:6.1} H {:6.1} H/D {:.3} ({m1:.3}±{s1:.3}) zmax/H {:.2} ({m2:.3}±{s2:.3}) cv {:.3} n {}",
                f.name,
                rim_diameter(&n),
                height(&n),
                height(&n) / rim_diameter(&n),
                max_diameter_position(&n),
                sd / md,
                n.outline.len()
            );
        }
    }

    #[test]
    #[ignore = "slow: many seeds"]
    fn many_seeds_build_and_crop() {
        use rayon::prelude::*;
        let fams = type_families();
        let failures: Vec<String> = fams
            .par_iter()
            .flat_map_iter(|f| {
                (0..300u64).filter_map(move |seed| {
                    let s = match vessel_section(&family_member(f, seed)) {
                        Ok(s) => s,
                        Err(e) => return Some(format!("{} {seed}: {e}", f.name)),
                    };
                    let c = crop_rim(&s, 0.1 + 0.6 * (seed % 7) as f64 / 6.0, seed);
                    let poly = to_vecs(&c.outline);
                    let rel = c.height() / ((0.1 + 0.6 * (seed % 7) as f64 / 6.0) * s.height());
                    if !is_simple_polygon(&poly) || signed_area(&poly) <= 0.0 || c.reaches_axis {
                        return Some(format!("{} {seed}: bad crop", f.name));
                    }
                    if !(0.9..=1.1).contains(&rel) {
                        return Some(format!("{} {seed}: crop height ratio {rel}", f.name));
                    }
                    None
                })
            })
            .collect();
        assert!(failures.is_empty(), "{failures:#?}");
    }

    #[test]
    #[ignore = "prints a few drawings"]
    fn print_drawings() {
        let s = &family_named("carinated_bowl_high").1[0];
        let c = crop_rim(s, 0.5, 3);
        for seed in [1u64, 2, 3] {
            let st = DrawingStyle::random(seed);
            eprintln!("{st:?}\n{}", draw_profile_svg(&c, &st, seed).svg);
        }
    }

    #[test]
    fn every_family_builds_valid_members() {
        let all = members();
        assert!(all.len() >= 12);
        let mut names: Vec<&str> = all.iter().map(|(f, _)| f.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), all.len(), "family names are unique");
        for (f, secs) in all {
            assert!(!f.description.is_empty());
            assert_valid(&vessel_section(&f.nominal).unwrap(), f.name);
            for (seed, s) in secs.iter().enumerate() {
                assert!(s.reaches_axis);
                assert_valid(s, &format!("{} seed {seed}", f.name));
            }
        }
    }

    #[test]
    fn variation_is_real_and_bounded() {
        for (f, secs) in members() {
            let d: Vec<f64> = secs.iter().map(rim_diameter).collect();
            let (m, sd) = mean_sd(&d);
            let cv = sd / m;
            assert!((0.05..=0.20).contains(&cv), "{}: rim CV {cv}", f.name);
            // Every member keeps its type's proportions: height / rim diameter within ±15 %
            // of the nominal.
            let nominal = vessel_section(&f.nominal).unwrap();
            let hd0 = height(&nominal) / rim_diameter(&nominal);
            for s in secs {
                let hd = height(s) / rim_diameter(s);
                assert!(
                    (hd / hd0 - 1.0).abs() < 0.15,
                    "{}: H/D {hd} vs {hd0}",
                    f.name
                );
            }
        }
    }

    /// Close pairs: the discriminating index of each member of one type lies outside the
    /// range of the other type's members, and the within-type spread (sd) is under 0.3 times
    /// the difference between the nominal values.
    #[test]
    fn close_types_are_close_but_separable() {
        type Index = fn(&DrawnSection) -> f64;
        let hd: Index = |s| height(s) / rim_diameter(s);
        let carination: Index = max_diameter_position;
        let pairs: [(&str, &str, Index); 2] = [
            ("conical_bowl_deep", "conical_bowl_shallow", hd),
            ("carinated_bowl_high", "carinated_bowl_low", carination),
        ];
        for (a, b, index) in pairs {
            let (fa, sa) = family_named(a);
            let (fb, sb) = family_named(b);
            let na = index(&vessel_section(&fa.nominal).unwrap());
            let nb = index(&vessel_section(&fb.nominal).unwrap());
            let va: Vec<f64> = sa.iter().map(index).collect();
            let vb: Vec<f64> = sb.iter().map(index).collect();
            let (_, sda) = mean_sd(&va);
            let (_, sdb) = mean_sd(&vb);
            let gap = (na - nb).abs();
            assert!(
                gap < 0.3,
                "{a}/{b}: nominal indices {na} {nb} are not close"
            );
            assert!(
                sda < 0.3 * gap && sdb < 0.3 * gap,
                "{a}/{b}: sd {sda} {sdb}, gap {gap}"
            );
            let (lo_a, hi_a) = va
                .iter()
                .fold((f64::MAX, f64::MIN), |(l, h), x| (l.min(*x), h.max(*x)));
            let (lo_b, hi_b) = vb
                .iter()
                .fold((f64::MAX, f64::MIN), |(l, h), x| (l.min(*x), h.max(*x)));
            assert!(hi_a < lo_b || hi_b < lo_a, "{a}/{b}: member ranges overlap");
            // The variation is real.
            assert!(sda > 0.0 && sdb > 0.0);
        }
    }

    #[test]
    fn members_are_deterministic() {
        let fams = type_families();
        for f in &fams {
            assert_eq!(family_member(f, 7), family_member(f, 7));
            assert_ne!(family_member(f, 7), family_member(f, 8));
        }
        let s = &members()[0].1[3];
        assert_eq!(crop_rim(s, 0.4, 1), crop_rim(s, 0.4, 1));
        assert_ne!(crop_rim(s, 0.4, 1), crop_rim(s, 0.4, 2));
        let style = DrawingStyle::random(5);
        assert_eq!(style, DrawingStyle::random(5));
        assert_ne!(style, DrawingStyle::random(6));
        assert_eq!(
            draw_profile_svg(s, &style, 1),
            draw_profile_svg(s, &style, 1)
        );
        assert_ne!(
            draw_profile_svg(s, &style, 1).svg,
            draw_profile_svg(s, &style, 2).svg
        );
        let d = Distortion {
            noise: 0.3,
            correlation: 3.0,
            scale: 1.02,
            tilt_deg: 0.5,
            crop_fraction: Some(0.5),
        };
        assert_eq!(
            distort_outline(&s.outline, None, &d, 3),
            distort_outline(&s.outline, None, &d, 3)
        );
        assert_ne!(
            distort_outline(&s.outline, None, &d, 3),
            distort_outline(&s.outline, None, &d, 4)
        );
    }

    #[test]
    fn crop_rim_keeps_the_lip_and_the_height() {
        for (f, secs) in members() {
            for (k, s) in secs.iter().take(4).enumerate() {
                let h = s.height();
                for (j, frac) in [0.2, 0.45, 0.7].into_iter().enumerate() {
                    let seed = (k * 3 + j) as u64;
                    let c = crop_rim(s, frac, seed);
                    let what = format!("{} member {k} keep {frac}", f.name);
                    assert_valid(&c, &what);
                    assert!(!c.reaches_axis, "{what}");
                    assert_eq!(c.outline[c.lip_index], s.outline[s.lip_index], "{what}");
                    let rel = c.height() / (frac * h);
                    assert!((0.9..=1.1).contains(&rel), "{what}: height ratio {rel}");
                    assert!(c.outline.len() < s.outline.len());
                }
            }
        }
        // Keeping everything keeps a valid polygon.
        let s = &family_named("biconical_urn").1[0];
        let c = crop_rim(s, 1.0, 9);
        assert_valid(&c, "keep 1.0");
        assert!((c.height() / s.height() - 1.0).abs() < 0.1);
    }

    /// A minimal well-formedness check: one root, balanced tags, quoted attributes.
    fn well_formed(xml: &str) -> Result<(), String> {
        let mut stack: Vec<String> = Vec::new();
        let mut roots = 0;
        let mut rest = xml;
        while let Some(lt) = rest.find('<') {
            let text = &rest[..lt];
            if text.contains('>') || text.contains('&') {
                return Err(format!("stray markup in text {text:?}"));
            }
            if stack.is_empty() && !text.trim().is_empty() {
                return Err("text outside the root".into());
            }
            let after = &rest[lt + 1..];
            let gt = after.find('>').ok_or("unclosed tag")?;
            let tag = &after[..gt];
            if tag.contains('<') || !tag.matches('"').count().is_multiple_of(2) {
                return Err(format!("bad tag {tag:?}"));
            }
            if let Some(pi) = tag.strip_prefix('?') {
                if !pi.ends_with('?') || !stack.is_empty() || roots > 0 {
                    return Err("bad processing instruction".into());
                }
            } else if let Some(name) = tag.strip_prefix('/') {
                if stack.pop().as_deref() != Some(name.trim()) {
                    return Err(format!("unbalanced </{name}>"));
                }
            } else {
                let name = tag
                    .trim_end_matches('/')
                    .split_whitespace()
                    .next()
                    .ok_or("empty tag")?;
                if stack.is_empty() {
                    roots += 1;
                }
                if !tag.ends_with('/') {
                    stack.push(name.to_string());
                }
            }
            rest = &after[gt + 1..];
        }
        if !stack.is_empty() || roots != 1 || !rest.trim().is_empty() {
            return Err(format!("open {stack:?}, {roots} roots"));
        }
        Ok(())
    }

    fn attr<'a>(svg: &'a str, tag: &str, name: &str) -> &'a str {
        let start = svg.find(&format!("<{tag}")).unwrap();
        let key = format!(" {name}=\"");
        let a = start + svg[start..].find(&key).unwrap() + key.len();
        let b = a + svg[a..].find('"').unwrap();
        &svg[a..b]
    }

    fn numbers(s: &str) -> Vec<f64> {
        s.split(|c: char| c == ',' || c.is_whitespace())
            .filter(|t| !t.is_empty())
            .map(|t| t.parse::<f64>().unwrap())
            .collect()
    }

    fn pairs(v: &[f64]) -> Vec<DVec2> {
        v.chunks(2).map(|c| DVec2::new(c[0], c[1])).collect()
    }

    /// The vertices of the section element in root user units, whatever the element kind.
    fn section_points(svg: &str, element: SvgElement) -> Vec<DVec2> {
        match element {
            SvgElement::Polygon => pairs(&numbers(attr(svg, "polygon", "points"))),
            SvgElement::Polyline => {
                let mut p = pairs(&numbers(attr(svg, "polyline", "points")));
                assert_eq!(
                    p.first(),
                    p.last(),
                    "a closed polyline repeats its first point"
                );
                p.pop();
                p
            }
            SvgElement::PathAbsolute | SvgElement::PathRelative => {
                path_points(attr(svg, "path", "d"))
            }
            SvgElement::InGroupTransform => {
                let t = attr(svg, "g", "transform");
                let v = numbers(
                    &t.replace("translate(", " ")
                        .replace(") scale(", " ")
                        .replace(')', " "),
                );
                assert_eq!(v.len(), 3);
                pairs(&numbers(attr(svg, "polygon", "points")))
                    .into_iter()
                    .map(|p| DVec2::new(v[0], v[1]) + p * v[2])
                    .collect()
            }
        }
    }

    /// The end points of a path's segments (M/L/m/l/h/v/c/z).
    fn path_points(d: &str) -> Vec<DVec2> {
        let mut tokens: Vec<String> = Vec::new();
        let mut cur = String::new();
        for ch in d.chars() {
            if ch.is_ascii_alphabetic() {
                if !cur.is_empty() {
                    tokens.push(std::mem::take(&mut cur));
                }
                tokens.push(ch.to_string());
            } else if ch == ',' || ch.is_whitespace() {
                if !cur.is_empty() {
                    tokens.push(std::mem::take(&mut cur));
                }
            } else {
                cur.push(ch);
            }
        }
        if !cur.is_empty() {
            tokens.push(cur);
        }
        let mut out: Vec<DVec2> = Vec::new();
        let mut pos = DVec2::ZERO;
        let mut i = 0;
        let mut cmd = ' ';
        let take = |i: &mut usize, n: usize| -> Vec<f64> {
            let v = tokens[*i..*i + n]
                .iter()
                .map(|t| t.parse::<f64>().unwrap())
                .collect();
            *i += n;
            v
        };
        while i < tokens.len() {
            if tokens[i].chars().all(|c| c.is_ascii_alphabetic()) {
                cmd = tokens[i].chars().next().unwrap();
                i += 1;
                if cmd == 'z' || cmd == 'Z' {
                    continue;
                }
            }
            let v = match cmd {
                'M' | 'L' => {
                    let v = take(&mut i, 2);
                    DVec2::new(v[0], v[1])
                }
                'm' | 'l' => {
                    let v = take(&mut i, 2);
                    pos + DVec2::new(v[0], v[1])
                }
                'h' => pos + DVec2::new(take(&mut i, 1)[0], 0.0),
                'v' => pos + DVec2::new(0.0, take(&mut i, 1)[0]),
                'c' => {
                    let v = take(&mut i, 6);
                    pos + DVec2::new(v[4], v[5])
                }
                other => panic!("unexpected path command {other}"),
            };
            pos = v;
            out.push(v);
        }
        out
    }

    #[test]
    fn svg_is_well_formed_and_reports_its_scale() {
        let s = &family_named("s_profile_beaker").1[2];
        // Exact geometry at a stated 1:2 drawn 2 % too large: the numbers written are the
        // section mapped with the reported true scale and axis.
        let style = DrawingStyle {
            scale_error: 0.02,
            drawing_scale: 0.5,
            ..DrawingStyle::exact()
        };
        let d = draw_profile_svg(s, &style, 4);
        well_formed(&d.svg).unwrap();
        assert_eq!(d.mm_per_unit_claimed, Some(2.0));
        assert!((d.mm_per_unit_true - 2.0 / 1.02).abs() < 1e-12);
        assert!(d.svg.contains("scale 1:2<"));
        let w = attr(&d.svg, "svg", "width");
        let vb = numbers(attr(&d.svg, "svg", "viewBox"));
        let w_mm: f64 = w.trim_end_matches("mm").parse().unwrap();
        assert!((w_mm - vb[2]).abs() < 1e-9, "one user unit is one paper mm");
        let pts = section_points(&d.svg, SvgElement::Polygon);
        assert_eq!(pts.len(), s.outline.len());
        let lip = pts[s.lip_index];
        let z_lip = s.outline[s.lip_index][1];
        for (p, q) in pts.iter().zip(&s.outline) {
            let r = (d.axis_x - p.x) * d.mm_per_unit_true;
            let z = z_lip - (p.y - lip.y) * d.mm_per_unit_true;
            assert!(
                (r - q[0]).abs() < 5e-3 && (z - q[1]).abs() < 5e-3,
                "{r},{z} vs {q:?}"
            );
        }
        let axis = attr(&d.svg, "line class=\"axis\"", "x1")
            .parse::<f64>()
            .unwrap();
        assert_eq!(axis, d.axis_x);

        // All element kinds write the same vertices (up to rounding); random styles are
        // well formed and consistent on both sides.
        let base = DrawingStyle {
            element: SvgElement::Polygon,
            ..DrawingStyle::random(11)
        };
        let reference = section_points(&draw_profile_svg(s, &base, 8).svg, SvgElement::Polygon);
        for element in [
            SvgElement::Polyline,
            SvgElement::PathAbsolute,
            SvgElement::PathRelative,
            SvgElement::InGroupTransform,
        ] {
            let st = DrawingStyle { element, ..base };
            let dr = draw_profile_svg(s, &st, 8);
            well_formed(&dr.svg).unwrap();
            let p = section_points(&dr.svg, element);
            assert_eq!(p.len(), reference.len(), "{element:?}");
            for (a, b) in p.iter().zip(&reference) {
                assert!((*a - *b).length() < 0.02, "{element:?}: {a} vs {b}");
            }
        }
        for seed in 0..40 {
            let st = DrawingStyle::random(seed);
            assert!((0.05..=0.4).contains(&st.noise_mm) && st.tilt_deg.abs() <= 1.5);
            let dr = draw_profile_svg(s, &st, seed);
            if let Err(e) = well_formed(&dr.svg) {
                panic!("style {seed}: {e}\n{}", dr.svg);
            }
            assert_eq!(dr.mm_per_unit_claimed.is_some(), st.units == SvgUnits::Mm);
            // The rim radius is exact at the lip (tilt is about the lip, tremor is small).
            let p = section_points(&dr.svg, st.element);
            let sign = if st.side == SvgSide::Left { -1.0 } else { 1.0 };
            let top = p.iter().min_by(|a, b| a.y.total_cmp(&b.y)).unwrap();
            let r = sign * (top.x - dr.axis_x) * dr.mm_per_unit_true;
            let r0 = s.outline[s.lip_index][0];
            assert!((r - r0).abs() < 2.0, "style {seed}: rim radius {r} vs {r0}");
        }
    }

    #[test]
    fn distortion_is_identity_at_zero_and_has_the_stated_noise() {
        let s = &family_named("cylindrical_necked_jar").1[1];
        // In drawing coordinates: 4 px/mm, y down, left of an axis at x = 500.
        let axis = 500.0;
        let px: Vec<[f64; 2]> = s
            .outline
            .iter()
            .map(|p| [axis - 4.0 * p[0], 800.0 - 4.0 * p[1]])
            .collect();
        assert_eq!(distort_outline(&px, Some(axis), &Distortion::none(), 1), px);
        for (sigma, corr) in [(1.0, 12.0), (0.5, 0.0), (2.0, 40.0)] {
            let d = Distortion {
                noise: sigma,
                correlation: corr,
                ..Distortion::none()
            };
            let out = distort_outline(&px, None, &d, 5);
            assert_eq!(out.len(), px.len());
            let ms = out
                .iter()
                .zip(&px)
                .map(|(a, b)| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2))
                .sum::<f64>()
                / px.len() as f64;
            let rms = ms.sqrt();
            assert!(
                (rms / sigma - 1.0).abs() < 0.3,
                "σ {sigma}, ℓ {corr}: rms {rms}"
            );
        }
        // Scaling and tilting keep the axis at the top's height; the crop keeps the top part.
        let d = Distortion {
            noise: 0.0,
            correlation: 0.0,
            scale: 1.1,
            tilt_deg: 1.0,
            crop_fraction: Some(0.4),
        };
        let out = distort_outline(&px, Some(axis), &d, 2);
        let top_in = px.iter().map(|p| p[1]).fold(f64::MAX, f64::min);
        let top_out = out.iter().map(|p| p[1]).fold(f64::MAX, f64::min);
        assert!((top_in - top_out).abs() < 1e-6);
        let lip_in = px[s.lip_index];
        let lip_out = out.iter().min_by(|a, b| a[1].total_cmp(&b[1])).unwrap();
        assert!(((lip_out[0] - axis) / (lip_in[0] - axis) - 1.1).abs() < 1e-3);
        let h_in = px.iter().map(|p| p[1]).fold(f64::MIN, f64::max) - top_in;
        let h_out = out.iter().map(|p| p[1]).fold(f64::MIN, f64::max) - top_out;
        let rel = h_out / (0.4 * 1.1 * h_in);
        assert!((0.9..=1.1).contains(&rel), "cropped height ratio {rel}");
        let poly: Vec<DVec2> = to_vecs(&out);
        assert!(is_simple_polygon(&poly));
        // Rim crops of noisy, tilted copies of every type stay simple polygons.
        for (k, (f, secs)) in members().iter().enumerate() {
            let px: Vec<[f64; 2]> = secs[0]
                .outline
                .iter()
                .map(|p| [axis + 4.0 * p[0], 900.0 - 4.0 * p[1]])
                .collect();
            let d = Distortion {
                noise: 0.5,
                correlation: 10.0,
                scale: 0.97,
                tilt_deg: -1.0,
                crop_fraction: Some(0.25 + 0.04 * k as f64),
            };
            let out = distort_outline(&px, Some(axis), &d, k as u64);
            assert!(is_simple_polygon(&to_vecs(&out)), "{}", f.name);
        }
        // The input orientation (clockwise on a y-down page here... whichever) is preserved.
        assert_eq!(signed_area(&poly) > 0.0, signed_area(&to_vecs(&px)) > 0.0);
    }
}
