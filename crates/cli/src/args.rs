//! The argument groups several subcommands flatten (the transfer function; the scene, camera and
//! settings of a frame), the value parsers behind them, and the one place that turns a
//! [`SettingsError`] into the flag a user typed.

use std::fmt;
use std::path::PathBuf;

use anyhow::Result;
use clap::builder::{PossibleValuesParser, TypedValueParser};
use vge_render::{
    Accel, AxisView, Blend, ClipPlane, Encoder, Integrator, MAX_CLIP_PLANES, MAX_STEP_VOXELS,
    MemoryLayout, ModeError, NameTable, SettingsError, Simd, Up,
};
use vge_transfer::TransferFunction;

pub use crate::tf_choice::{AUTO_SUFFIX, resolve_tf, resolve_tf_for};

/// A clap parser for a library enum: its names are the possible values (so `--help` and the
/// errors list them), and the field gets the enum itself.
pub fn names<T: NameTable>() -> impl TypedValueParser<Value = T> {
    PossibleValuesParser::new(T::NAMES.iter().copied()).map(|s| match s.parse::<T>() {
        Ok(v) => v,
        Err(_) => unreachable!("'{s}' is in the name table it was checked against"),
    })
}

/// How a projection's value becomes a colour.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Colormap {
    // No `///` on the values: clap would turn them into a list in `--help`.
    Gray,
    Tf,
}

/// `on` or `off`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Switch {
    // No `///` on the values: clap would turn them into a list in `--help`.
    On,
    Off,
}

impl Switch {
    /// True for `on`.
    pub fn on(self) -> bool {
        self == Switch::On
    }
}

impl fmt::Display for Switch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(if self.on() { "on" } else { "off" })
    }
}

/// The camera's projection, as `--projection` names it.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProjectionKind {
    Perspective,
    Parallel,
}

/// The transfer function a user picks, shared by every command that classifies a volume.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct TfArgs {
    /// A named transfer function: ct-bone, ct-soft-tissue, ct-muscle, ct-lung, mr-default (in the
    /// volume's units: HU for CT), or opaque, semi, transparent (placed from the histogram).
    #[arg(
        long,
        value_name = "NAME",
        conflicts_with = "tf",
        help_heading = "Transfer function"
    )]
    pub preset: Option<String>,
    /// A transfer function file: {"opacity": [[v, a], ...], "color": [[v, r, g, b], ...],
    /// "unit_distance": 1.0, "gradient_opacity": [[g, f], ...]}, a peers' scene file, or
    /// ParaView's colour-map JSON. Default: chosen from the histogram.
    #[arg(long, value_name = "FILE", help_heading = "Transfer function")]
    pub tf: Option<PathBuf>,
}

impl TfArgs {
    /// True if either option was given.
    pub fn given(&self) -> bool {
        self.preset.is_some() || self.tf.is_some()
    }

    /// The transfer function for `vol` and its name ([`resolve_tf`]).
    pub fn resolve(&self, vol: &vge_volume::Volume) -> Result<(TransferFunction, String)> {
        resolve_tf(self.preset.as_deref(), self.tf.as_deref(), vol)
    }
}

/// What a frame shows and how: the transfer function, the camera, the render settings and an
/// optional peers' scene; shared by `render`, `bench frame` and `sim`.
#[derive(clap::Args, Clone, Debug)]
pub struct SceneArgs {
    #[command(flatten)]
    pub transfer: TfArgs,

    #[command(flatten)]
    pub labels: crate::labels::LabelArgs,

    /// Image size: N (square) or WxH.
    #[arg(long, value_name = "N|WxH", default_value = "512", value_parser = parse_size, help_heading = "Camera")]
    pub size: (usize, usize),
    /// Refuse jobs whose images (all frames of a turntable or scene, which are held until the
    /// animated PNG is written) have more pixels than this; checked before rendering.
    #[arg(long, value_name = "N", default_value_t = vge_render::DEFAULT_MAX_PIXELS, help_heading = "Camera")]
    pub max_pixels: u64,
    /// The memory the render may use, in bytes or with a binary suffix (512M, 2G; default:
    /// the memory available). A volume whose renderer (its voxels, the sample grid and its
    /// maps) does not fit renders out of core, brick by brick, from a file read by region
    /// (NRRD, MetaImage, TIFF, DICOM, OME-Zarr); other formats are refused.
    #[arg(long, value_name = "BYTES", value_parser = parse_bytes, help_heading = "Camera")]
    pub max_memory: Option<u64>,
    /// Degrees around the vertical (z) axis; 0 looks along +y [default: 0; a single slice is
    /// seen face-on unless --azimuth or --elevation is given]
    #[arg(long, allow_negative_numbers = true, help_heading = "Camera")]
    pub azimuth: Option<f64>,
    /// Degrees above the horizontal plane [default: 15]
    #[arg(long, allow_negative_numbers = true, help_heading = "Camera")]
    pub elevation: Option<f64>,
    /// Magnification (1 fits the volume's bounding sphere; the default 1.5 fills the image).
    #[arg(long, default_value_t = 1.5, help_heading = "Camera")]
    pub zoom: f64,
    /// Shift in the image plane, in image heights: X,Y.
    #[arg(long, value_name = "X,Y", value_parser = parse_pair, allow_hyphen_values = true, help_heading = "Camera")]
    pub pan: Option<[f64; 2]>,
    /// Put the camera on an axis looking at the centre: +x, -x, +y, -y, +z, -z; or, in the
    /// patient's LPS frame (DICOM; x towards the left, y posterior, z superior), anterior,
    /// posterior, left, right, superior, inferior (the eye on that side, as Slicer's A P L R S I)
    #[arg(long, value_name = "AXIS|SIDE", value_parser = parse_named::<AxisView>, allow_hyphen_values = true, help_heading = "Camera")]
    pub view: Option<AxisView>,
    /// The world axis kept pointing up in the picture, and the one --azimuth turns about:
    /// +x, -x, +y, -y, +z, -z [default: +z]
    #[arg(long, value_name = "AXIS", value_parser = parse_named::<Up>, allow_hyphen_values = true, help_heading = "Camera")]
    pub up: Option<Up>,
    /// Turn the picture counter-clockwise by this many degrees about the view direction.
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = 0.0,
        allow_negative_numbers = true,
        help_heading = "Camera"
    )]
    pub roll: f64,
    /// Projection.
    #[arg(
        long,
        value_name = "perspective|parallel",
        value_enum,
        default_value_t = ProjectionKind::Perspective,
        help_heading = "Camera"
    )]
    pub projection: ProjectionKind,
    /// Vertical field of view in degrees (perspective).
    #[arg(long, default_value_t = 30.0, help_heading = "Camera")]
    pub fov: f64,

    /// Blend mode.
    #[arg(long, default_value_t = Blend::Composite, value_parser = names::<Blend>(), help_heading = "Rendering")]
    pub mode: Blend,
    /// The isovalue for --mode iso (volume units).
    #[arg(long, allow_negative_numbers = true, help_heading = "Rendering")]
    pub iso: Option<f64>,
    /// Projections (mip, minip, average): the window width, with --level: values from
    /// LEVEL - W/2 (black) to LEVEL + W/2 (white) [default: from the frame's projected values:
    /// their 0.5-99.5 percentiles over the pixels whose rays met the volume, at least a twentieth
    /// of the value range wide; a turntable keeps its first frame's]
    #[arg(
        long,
        value_name = "W",
        requires = "level",
        allow_negative_numbers = true,
        help_heading = "Projections"
    )]
    pub window: Option<f64>,
    /// Projections: the window's centre (with --window).
    #[arg(
        long,
        value_name = "L",
        requires = "window",
        allow_negative_numbers = true,
        help_heading = "Projections"
    )]
    pub level: Option<f64>,
    /// Projections: the values shown black and white, LO,HI (instead of --window and --level).
    #[arg(long, value_name = "LO,HI", value_parser = parse_pair, conflicts_with_all = ["window", "level"], allow_hyphen_values = true, help_heading = "Projections")]
    pub range: Option<[f64; 2]>,
    /// Projections: gray (the value through the window) or tf (through the transfer function's
    /// colour and opacity).
    #[arg(long, value_enum, default_value_t = Colormap::Gray, help_heading = "Projections")]
    pub colormap: Colormap,
    /// Acceleration: none, leap (space leaping), leap+ert (and early ray termination), adaptive
    /// (and the paper's adaptive sampling by per-voxel step codes) [default: leap+ert]. Given,
    /// it also makes the rectangle rule the default integrator (the paper's fixed step).
    #[arg(long, value_parser = names::<Accel>(), help_heading = "Rendering")]
    pub accel: Option<Accel>,
    /// Adaptive sampling: the error bound ε of the step codes, in optical-depth units.
    #[arg(long, default_value_t = vge_render::DEFAULT_EPSILON, allow_negative_numbers = true, help_heading = "Rendering")]
    pub epsilon: f32,
    /// Adaptive sampling: heuristic (the paper's fast encoder, slice-parallel), sequential (the same
    /// in raster order), exhaustive (98 directions from half the volume size; small volumes only).
    #[arg(long, default_value_t = Encoder::Heuristic, value_parser = names::<Encoder>(), help_heading = "Rendering")]
    pub encoder: Encoder,
    /// How segments between samples are integrated: refined (trapezoid rule, each interval that
    /// may be off by more than --refine-tolerance resampled finer, down to 1/8 step: E_rel at
    /// most 1 %, no rings), rectangle (one opacity-corrected sample per step: the paper's and
    /// VTK's method, about twice as fast) or preintegrated (exact through the TF for a value
    /// varying linearly between samples). See docs/benchmarks.md for what each costs and gains
    /// [default: refined; rectangle when --accel is given]
    #[arg(long, value_parser = names::<Integrator>(), help_heading = "Rendering")]
    pub integrator: Option<Integrator>,
    /// --integrator refined: the largest change of opacity-weighted colour across an interval,
    /// times its length in steps and the transmittance left, that is not refined.
    #[arg(long, default_value_t = vge_render::DEFAULT_REFINE_TOLERANCE, help_heading = "Rendering")]
    pub refine_tolerance: f32,
    /// Early termination threshold (accumulated opacity).
    #[arg(long, default_value_t = vge_render::DEFAULT_ERT, help_heading = "Rendering")]
    pub ert: f32,
    /// Sample distance in units of the smallest voxel spacing.
    #[arg(long, default_value_t = 1.0, help_heading = "Rendering")]
    pub step: f64,
    /// The ground-truth render: step / 16, f64, exact transfer function, no leaping or termination.
    #[arg(long, help_heading = "Rendering")]
    pub reference: bool,
    /// Seeded per-pixel jitter of the sample positions against wood-grain artefacts.
    #[arg(long, value_name = "SEED", help_heading = "Rendering")]
    pub jitter: Option<u64>,
    /// Phong shading on or off.
    #[arg(long, value_enum, default_value_t = Switch::On, help_heading = "Shading")]
    pub shading: Switch,
    /// Ambient weight (default 0.15).
    #[arg(long, value_name = "W", help_heading = "Shading")]
    pub ambient: Option<f32>,
    /// Diffuse weight (default 0.75).
    #[arg(long, value_name = "W", help_heading = "Shading")]
    pub diffuse: Option<f32>,
    /// Specular weight (default 0.25).
    #[arg(long, value_name = "W", help_heading = "Shading")]
    pub specular: Option<f32>,
    /// Specular exponent (default 16).
    #[arg(long, value_name = "W", help_heading = "Shading")]
    pub shininess: Option<f32>,
    /// Direction towards the light, world X,Y,Z (default: a headlight; with --shadows, from
    /// the upper left of the first frame's camera).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true, help_heading = "Shading")]
    pub light: Option<[f64; 3]>,
    /// Shadows: the light reaching each sample through the volume (docs/lighting.md).
    #[arg(long, value_enum, default_value_t = Switch::Off, help_heading = "Shading")]
    pub shadows: Switch,
    /// Ambient occlusion: the opacity around a sample darkens it.
    #[arg(long, value_enum, default_value_t = Switch::Off, help_heading = "Shading")]
    pub ao: Switch,
    /// Ambient occlusion's radius, voxels (1..=32).
    #[arg(long, value_name = "VOXELS", default_value_t = vge_render::DEFAULT_AO_RADIUS, help_heading = "Shading")]
    pub ao_radius: f32,
    /// Background: black, white or R,G,B (0..255).
    #[arg(long, default_value = "black", value_parser = parse_background, help_heading = "Output")]
    pub background: [f32; 3],
    /// Keep only voxels in this index box: X0,Y0,Z0,X1,Y1,Z1.
    #[arg(long, value_name = "X0,Y0,Z0,X1,Y1,Z1", value_parser = parse_box, allow_hyphen_values = true, help_heading = "Clipping")]
    pub crop: Option<([f64; 3], [f64; 3])>,
    /// Keep the world half-space in front of a plane: PX,PY,PZ,NX,NY,NZ (point, normal). Up to 6.
    #[arg(long, value_name = "PX,PY,PZ,NX,NY,NZ", value_parser = parse_plane, allow_hyphen_values = true, help_heading = "Clipping")]
    pub clip: Vec<ClipPlane>,
    /// Adaptive sampling: do not read or write the step-map cache (see `vge encode`).
    #[arg(long, help_heading = "Rendering")]
    pub no_cache: bool,
    /// Memory layout of the sample grid (for measurements): bricked or linear.
    #[arg(long, default_value_t = MemoryLayout::Bricked, value_parser = names::<MemoryLayout>(), help_heading = "Rendering")]
    pub layout: MemoryLayout,
    /// Instructions that walk the rays: auto (AVX-512 packets of 16 rays where they apply, else
    /// AVX2 packets of 8), avx512 or avx2 (refused on a CPU without it) or scalar (one ray at a
    /// time). The image is the same.
    #[arg(long, default_value_t = Simd::Auto, value_parser = names::<Simd>(), help_heading = "Rendering")]
    pub simd: Simd,
    /// Replay a peers' scene file (its TF, shading, step, image size and camera path).
    #[arg(long, value_name = "FILE", help_heading = "Scene")]
    pub scene: Option<PathBuf>,
}

/// The message of a setting out of range, naming the flag that set it.
pub fn flag_error(e: SettingsError) -> anyhow::Error {
    let msg = match e {
        SettingsError::Step => format!("--step must be in [1/64, {MAX_STEP_VOXELS}]"),
        SettingsError::Ert => "--ert must be in (0, 1]".into(),
        SettingsError::Epsilon => "--epsilon must be a non-negative number".into(),
        SettingsError::RefineTolerance => "--refine-tolerance must be in (0, 1]".into(),
        SettingsError::Iso => "--iso must be a finite number".into(),
        SettingsError::Shading => "--ambient, --diffuse and --specular must be in 0..=100, \
                                   --shininess in 0..=10000, --light not zero"
            .into(),
        SettingsError::AoRadius => "--ao-radius must be in 1..=32 voxels".into(),
        SettingsError::Background => "--background components must be 0..255".into(),
        SettingsError::Crop => "--crop bounds must be finite, each low at most its high".into(),
        // The parser refuses non-finite and zero normals, so only the count is left.
        SettingsError::Planes => format!("at most {MAX_CLIP_PLANES} --clip planes"),
        SettingsError::Simd(missing) => {
            format!("--simd: this CPU has no {missing} (use auto or scalar)")
        }
        SettingsError::Window => {
            "--window must be positive and --level, --range finite, LO below HI".into()
        }
        SettingsError::WindowWithoutProjection => {
            "--window, --level and --range apply to --mode mip, minip and average".into()
        }
        SettingsError::Mode(ModeError::IsoWithoutValue) => "--mode iso needs --iso VALUE".into(),
        SettingsError::Mode(ModeError::ValueWithoutIso) => {
            "--iso only applies to --mode iso".into()
        }
        SettingsError::CropInverted { axis, lo, hi } => {
            let a = ["X", "Y", "Z"][axis];
            format!("--crop: {a}0 = {lo} is above {a}1 = {hi} (the box is X0,Y0,Z0,X1,Y1,Z1)")
        }
        SettingsError::CropOutside { axis, lo, hi, last } => {
            let a = ["X", "Y", "Z"][axis];
            format!("--crop: {a} {lo}..{hi} lies outside the volume's voxels 0..{last} along {a}")
        }
        SettingsError::IsoOutside { iso, lo, hi } => {
            format!(
                "--iso {iso} is outside the volume's values {lo} .. {hi}: no surface would be found"
            )
        }
    };
    anyhow::Error::msg(msg)
}

/// `N` (square) or `WxH`, each from 1 to 16384.
pub fn parse_size(s: &str) -> Result<(usize, usize), String> {
    let p = |x: &str| {
        x.parse::<usize>()
            .ok()
            .filter(|&v| (1..=16384).contains(&v))
            .ok_or_else(|| format!("'{x}' is not a size from 1 to 16384"))
    };
    match s.split_once('x') {
        Some((w, h)) => Ok((p(w)?, p(h)?)),
        None => {
            let n = p(s)?;
            Ok((n, n))
        }
    }
}

fn floats(s: &str, n: usize) -> Result<Vec<f64>, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| format!("'{x}' is not a number"))
        })
        .collect::<Result<_, _>>()?;
    if v.len() != n || v.iter().any(|x| !x.is_finite()) {
        return Err(format!("expected {n} comma-separated finite numbers"));
    }
    Ok(v)
}

fn parse_pair(s: &str) -> Result<[f64; 2], String> {
    let v = floats(s, 2)?;
    Ok([v[0], v[1]])
}

fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let v = floats(s, 3)?;
    if v.iter().all(|x| *x == 0.0) {
        return Err("the direction must not be zero".into());
    }
    Ok([v[0], v[1], v[2]])
}

fn parse_box(s: &str) -> Result<([f64; 3], [f64; 3]), String> {
    let v = floats(s, 6)?;
    Ok(([v[0], v[1], v[2]], [v[3], v[4], v[5]]))
}

fn parse_plane(s: &str) -> Result<ClipPlane, String> {
    let v = floats(s, 6)?;
    if v[3..].iter().all(|x| *x == 0.0) {
        return Err("the plane normal must not be zero".into());
    }
    Ok(ClipPlane {
        point: [v[0], v[1], v[2]],
        normal: [v[3], v[4], v[5]],
    })
}

/// An up axis, or an axis view by axis or, in LPS, by the patient's side the eye is on (any
/// case, or its initial): the name table's own parser, which also takes the aliases that a
/// list of possible values would refuse.
fn parse_named<T: NameTable>(s: &str) -> Result<T, vge_render::UnknownName> {
    s.parse()
}

/// `black`, `white` or `R,G,B` (0..255), as linear 0..1.
pub fn parse_background(s: &str) -> Result<[f32; 3], String> {
    match s {
        "black" => Ok([0.0; 3]),
        "white" => Ok([1.0; 3]),
        _ => {
            let v = floats(s, 3).map_err(|_| format!("'{s}' is not black, white or R,G,B"))?;
            if v.iter().any(|c| !(0.0..=255.0).contains(c)) {
                return Err("colour components must be 0..255".into());
            }
            Ok([
                v[0] as f32 / 255.0,
                v[1] as f32 / 255.0,
                v[2] as f32 / 255.0,
            ])
        }
    }
}

/// A number of bytes, with an optional binary suffix: `1048576`, `512K`, `512M`, `2G`, `1T`.
pub fn parse_bytes(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let (digits, shift) = match t.char_indices().last() {
        Some((i, c)) if c.is_ascii_alphabetic() => {
            let shift = match c.to_ascii_uppercase() {
                'K' => 10,
                'M' => 20,
                'G' => 30,
                'T' => 40,
                _ => return Err(format!("'{s}': the suffix is K, M, G or T (binary)")),
            };
            (&t[..i], shift)
        }
        _ => (t, 0),
    };
    let n: u64 = digits
        .parse()
        .map_err(|_| format!("'{s}' is not a number of bytes (like 536870912 or 512M)"))?;
    n.checked_mul(1u64 << shift)
        .filter(|&b| b > 0)
        .ok_or_else(|| format!("'{s}' is not a positive number of bytes below 2^64"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn byte_counts_take_binary_suffixes() {
        assert_eq!(parse_bytes("512M"), Ok(512 << 20));
        assert_eq!(parse_bytes("2g"), Ok(2 << 30));
        assert_eq!(parse_bytes("1048576"), Ok(1 << 20));
        assert!(parse_bytes("12Q").unwrap_err().contains("suffix"));
        assert!(parse_bytes("0").is_err());
        assert!(parse_bytes("M").is_err());
        assert!(parse_bytes("99999999999T").is_err());
    }
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        scene: SceneArgs,
    }

    #[test]
    fn enum_options_parse_into_the_library_enums_with_its_defaults() {
        let d = Cli::try_parse_from(["vge"]).unwrap().scene;
        let o = d.frame_options().unwrap();
        let s = vge_render::Settings::default();
        assert_eq!(
            (o.accel(), d.encoder, o.integrator(), d.layout),
            (s.accel, s.encoder, s.integrator, MemoryLayout::default())
        );
        // An acceleration given makes the paper's fixed step the default; an integrator given
        // stays.
        let options = |args: &[&str]| {
            let c = Cli::try_parse_from(std::iter::once("vge").chain(args.iter().copied()));
            c.unwrap().scene.frame_options().unwrap()
        };
        assert_eq!(
            options(&["--accel", "leap+ert"]).integrator(),
            Integrator::Rectangle
        );
        let both = options(&["--accel", "leap", "--integrator", "refined"]);
        assert_eq!(both.integrator(), Integrator::Refined);
        assert_eq!(
            (d.shading, d.projection),
            (Switch::On, ProjectionKind::Perspective)
        );
        for (a, n) in Accel::ALL.iter().zip(Accel::NAMES) {
            assert_eq!(options(&["--accel", n]).accel(), *a);
        }
        assert!(Cli::try_parse_from(["vge", "--accel", "warp"]).is_err());
        assert!(Cli::try_parse_from(["vge", "--shading", "maybe"]).is_err());
    }

    #[test]
    fn settings_errors_name_the_flags() {
        assert_eq!(
            flag_error(SettingsError::Step).to_string(),
            "--step must be in [1/64, 64]"
        );
        assert_eq!(
            flag_error(SettingsError::Planes).to_string(),
            "at most 6 --clip planes"
        );
        assert_eq!(
            flag_error(SettingsError::Mode(ModeError::IsoWithoutValue)).to_string(),
            "--mode iso needs --iso VALUE"
        );
    }
}
