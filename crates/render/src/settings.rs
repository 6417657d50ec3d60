//! What a frame is rendered with, apart from the camera and the transfer function: the blend
//! mode, the accelerations, the integrator, the step, termination, shading, crop and clip planes;
//! their names (one table per enum, used by the CLI, the viewer's sessions, the simulator and the
//! step-map cache) and their one range check, [`Settings::validate`].

use std::fmt;

use crate::shade::Shading;
use crate::walk::ClipPlane;

/// How samples along a ray become a pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mode {
    /// Front-to-back emission-absorption compositing.
    Composite,
    /// Maximum intensity projection (the TF colour and opacity of the largest value).
    Mip,
    /// Minimum intensity projection.
    Minip,
    /// Mean value along the ray, through the TF.
    Average,
    /// The first crossing of this value (physical units), shaded, opaque.
    Iso(f64),
}

/// How the ray integral is approximated between samples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Integrator {
    /// Each sample stands for one step (the rectangle rule with opacity correction): the paper's
    /// baseline and VTK's method, the fastest (on real, noisy data more accurate than
    /// pre-integration at the same step, see docs/benchmarks.md).
    Rectangle,
    /// Pre-integrated classification (Engel, Kraus, Ertl 2001) by integral functions: each segment
    /// between two samples is integrated exactly through the transfer function, assuming the value
    /// varies linearly along it. Same samples, far less error on sharp TF features of smooth data.
    PreIntegrated,
    /// The trapezoid rule on extinction between consecutive samples, each interval halved at a
    /// new sample while its change as the eye sees it, times its length, exceeds
    /// [`Settings::refine_tolerance`], down to 1/8 of a step: sampling refined where one step
    /// fails, and only there. The default: E_rel at most 1 % on the peers' scenes, no wood-grain
    /// rings (docs/benchmarks.md).
    #[default]
    Refined,
}

/// Which accelerations are on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Accel {
    /// Every lattice point is sampled; rays run to the end.
    None,
    /// Space leaping with the distance map.
    Leap,
    /// Space leaping and early ray termination.
    LeapErt,
    /// Leaping, termination and the paper's adaptive sampling: in occupied cells the next sample
    /// is as far as the cell's step code allows, and the segment between is integrated by the
    /// trapezoid rule on extinction.
    Adaptive,
}

/// Which encoder builds the step map for [`Accel::Adaptive`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Encoder {
    /// The paper's heuristic (start at 9, neighbours + 1, Ω14), slice-parallel and deterministic.
    #[default]
    Heuristic,
    /// The same in strict raster order on one thread (the paper's timing).
    HeuristicSequential,
    /// The paper's exhaustive encoder (Ω_2: 98 directions, from half the volume size): slow, for
    /// small volumes.
    Exhaustive,
}

/// How the sample grid is laid out in memory.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MemoryLayout {
    /// Bricks of 16³ cells with a one-voxel apron (the default).
    #[default]
    Bricked,
    /// The file's order, x fastest.
    Linear,
}

/// Which instructions walk the rays of a bundle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Simd {
    /// The fastest this CPU has (AVX-512 packets where they apply, else AVX2 packets, else
    /// the scalar walk).
    #[default]
    Auto,
    /// 16-ray AVX-512 packets where they apply (refused on a CPU without AVX-512F).
    Avx512,
    /// 8-ray AVX2 packets where they apply (refused on a CPU without AVX2).
    Avx2,
    /// One ray at a time: the reference walk.
    Scalar,
}

impl Simd {
    /// The packet paths, widest first.
    pub const PACKETS: [Simd; 2] = [Simd::Avx512, Simd::Avx2];

    /// True when this CPU runs `self` (`Auto` and `Scalar` run everywhere; a packet path needs
    /// its instruction set, which only x86-64 CPUs have).
    pub fn is_available(self) -> bool {
        self.missing_feature().is_none()
    }

    /// The CPU feature `self` needs and this CPU lacks (`AVX-512F`, `AVX2`): the features the
    /// packet paths detect (`packet/isa.rs`, `Isa::detect`), asked of the same detector.
    pub fn missing_feature(self) -> Option<&'static str> {
        #[cfg(target_arch = "x86_64")]
        let has = |simd: Simd| match simd {
            Simd::Avx512 => is_x86_feature_detected!("avx512f"),
            Simd::Avx2 => is_x86_feature_detected!("avx2"),
            Simd::Auto | Simd::Scalar => true,
        };
        #[cfg(not(target_arch = "x86_64"))]
        let has = |simd: Simd| matches!(simd, Simd::Auto | Simd::Scalar);
        match self {
            Simd::Avx512 if !has(self) => Some("AVX-512F"),
            Simd::Avx2 if !has(self) => Some("AVX2"),
            _ => None,
        }
    }
}

/// A name that is not in an enum's table.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{what} '{given}' is not one of {}{}", .choices.join(", "), also(.aliases))]
pub struct UnknownName {
    /// What was named ("mode", "accel", ...).
    pub what: &'static str,
    /// The name given.
    pub given: String,
    /// The names accepted.
    pub choices: &'static [&'static str],
    /// Other spellings accepted for them (`x` for `+x`, `anterior` for `-y`).
    pub aliases: &'static [&'static str],
}

fn also(aliases: &[&str]) -> String {
    if aliases.is_empty() {
        String::new()
    } else {
        format!(" (or {})", aliases.join(", "))
    }
}

/// An enum with a name table ([`name_table!`](crate::name_table!)): what generic code (the CLI's value parsers) needs
/// of it.
pub trait NameTable: std::str::FromStr<Err = UnknownName> + Copy + Send + Sync + 'static {
    /// The names, in the order of the values.
    const NAMES: &'static [&'static str];
    /// The other spellings accepted.
    const ALIASES: &'static [&'static str];
}

/// Gives an enum one name table: `NAMES[i]` is the name of `ALL[i]`, `FromStr` (error
/// [`UnknownName`]) takes exactly these and the aliases written after a name
/// (`PosX => "+x" | "x"`), in any ASCII case, and `Display` writes the name, so every place that
/// spells an option (the CLI, sessions, Python, the simulator's TOML, the step-map cache) agrees.
/// Names and aliases are lowercase. Used for the renderer's settings and cameras here, for the
/// simulator's parameters in vge-sim and for the CLI's distributed options.
#[macro_export]
macro_rules! name_table {
    ($ty:ident, $what:literal, [$($variant:ident => $name:literal $(| $alias:literal)*),+ $(,)?]) => {
        impl $ty {
            /// Every value, in the order of [`Self::NAMES`].
            pub const ALL: &'static [$ty] = &[$($ty::$variant),+];
            /// The names, as the CLI, sessions and caches spell them.
            pub const NAMES: &'static [&'static str] = &[$($name),+];
            /// The other spellings `FromStr` takes.
            pub const ALIASES: &'static [&'static str] = &[$($($alias,)*)+];

            /// This value's name.
            pub fn name(self) -> &'static str {
                match self {
                    $($ty::$variant => $name),+
                }
            }
        }

        impl ::std::str::FromStr for $ty {
            type Err = $crate::UnknownName;
            fn from_str(s: &str) -> ::std::result::Result<Self, $crate::UnknownName> {
                match s.to_ascii_lowercase().as_str() {
                    $($name $(| $alias)* => Ok($ty::$variant),)+
                    _ => Err($crate::UnknownName {
                        what: $what,
                        given: s.to_string(),
                        choices: Self::NAMES,
                        aliases: Self::ALIASES,
                    }),
                }
            }
        }

        impl ::std::fmt::Display for $ty {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl $crate::NameTable for $ty {
            const NAMES: &'static [&'static str] = <$ty>::NAMES;
            const ALIASES: &'static [&'static str] = <$ty>::ALIASES;
        }
    };
}

crate::name_table!(Accel, "accel", [None => "none", Leap => "leap", LeapErt => "leap+ert", Adaptive => "adaptive"]);
crate::name_table!(Encoder, "encoder", [
    Heuristic => "heuristic",
    HeuristicSequential => "sequential",
    Exhaustive => "exhaustive",
]);
crate::name_table!(Integrator, "integrator", [Rectangle => "rectangle", PreIntegrated => "preintegrated", Refined => "refined"]);
crate::name_table!(Simd, "simd", [Auto => "auto", Avx512 => "avx512", Avx2 => "avx2", Scalar => "scalar"]);
crate::name_table!(MemoryLayout, "layout", [Bricked => "bricked", Linear => "linear"]);

/// A blend mode without its iso value: what the CLI, sessions and Python name (`--mode`), the
/// value of `iso` kept apart (so that it survives a visit to another mode).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Blend {
    /// Front-to-back compositing.
    #[default]
    Composite,
    /// Maximum intensity projection.
    Mip,
    /// Minimum intensity projection.
    Minip,
    /// The average along the ray.
    Average,
    /// The first crossing of an iso value.
    Iso,
}

crate::name_table!(Blend, "mode", [
    Composite => "composite",
    Mip => "mip",
    Minip => "minip",
    Average => "average",
    Iso => "iso",
]);

impl Blend {
    /// True for the projections (MIP, MinIP, average), which look at every value.
    pub fn is_projection(self) -> bool {
        matches!(self, Blend::Mip | Blend::Minip | Blend::Average)
    }
}

impl Mode {
    /// This mode's blend (without the iso value).
    pub fn blend(self) -> Blend {
        match self {
            Mode::Composite => Blend::Composite,
            Mode::Mip => Blend::Mip,
            Mode::Minip => Blend::Minip,
            Mode::Average => Blend::Average,
            Mode::Iso(_) => Blend::Iso,
        }
    }

    /// This mode's name (the iso value is not part of it).
    pub fn name(self) -> &'static str {
        self.blend().name()
    }

    /// The mode of `blend`; `iso` is the iso value, which [`Blend::Iso`] needs and the others
    /// refuse.
    pub fn of(blend: Blend, iso: Option<f64>) -> Result<Mode, ModeError> {
        let mode = match blend {
            Blend::Composite => Mode::Composite,
            Blend::Mip => Mode::Mip,
            Blend::Minip => Mode::Minip,
            Blend::Average => Mode::Average,
            Blend::Iso => Mode::Iso(iso.ok_or(ModeError::IsoWithoutValue)?),
        };
        if iso.is_some() && blend != Blend::Iso {
            return Err(ModeError::ValueWithoutIso);
        }
        Ok(mode)
    }

    /// True for the projections (MIP, MinIP, average), which look at every value.
    pub fn is_projection(self) -> bool {
        matches!(self, Mode::Mip | Mode::Minip | Mode::Average)
    }
}

/// A blend and iso value that do not fit together.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ModeError {
    /// Mode `iso` without a value.
    #[error("mode iso needs an iso value")]
    IsoWithoutValue,
    /// An iso value with another mode.
    #[error("an iso value only applies to mode iso")]
    ValueWithoutIso,
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Everything about a frame but the camera and the transfer function.
#[derive(Clone, Debug)]
pub struct Settings {
    /// Blend mode.
    pub mode: Mode,
    /// Accelerations.
    pub accel: Accel,
    /// How segments between samples are integrated.
    pub integrator: Integrator,
    /// Adaptive sampling: the error bound ε of the step codes (optical-depth units).
    pub epsilon: f32,
    /// Adaptive sampling: the encoder.
    pub encoder: Encoder,
    /// Refinement ([`Integrator::Refined`]): the largest change of opacity-weighted colour
    /// across an interval, times the transmittance left, that is not refined.
    pub refine_tolerance: f32,
    /// Distance between samples along a ray, world units.
    pub step: f64,
    /// Early termination once the accumulated opacity reaches this.
    pub ert: f32,
    /// Phong shading, or `None` for unshaded emission.
    pub shading: Option<Shading>,
    /// Background colour.
    pub background: [f32; 3],
    /// Index-space crop box (voxel coordinates, inclusive).
    pub crop: Option<([f64; 3], [f64; 3])>,
    /// Up to six world-space clipping half-spaces.
    pub planes: Vec<ClipPlane>,
    /// Seed of the per-pixel lattice jitter against wood grain, or `None`.
    pub jitter: Option<u64>,
    /// The ground truth: step / 16, f64 accumulation, exact transfer function, no leaping, no
    /// termination.
    pub reference: bool,
    /// Which instructions walk the rays (the same bytes whichever).
    pub simd: Simd,
    /// Projections (MIP, MinIP, average): how the projected value becomes a pixel.
    pub window: Window,
}

/// How a projection (MIP, MinIP, average) shows its projected value.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Window {
    /// Grey through the window the frame's own projected values give: their
    /// [`PROJECTED_TAIL`] and 1 − [`PROJECTED_TAIL`] quantiles over the pixels whose rays
    /// sampled the volume, as ImageJ's auto-contrast does on a projection (the voxels'
    /// histogram would not do: nearly every ray of a MIP through a head crosses the skull).
    /// [`crate::Frame::window`] reports the window used. What the CLI, the viewer and Python
    /// take when no window is given.
    Auto,
    /// Grey from `[lo, hi]` (in the volume's units: black at `lo`, white at `hi`, linear
    /// between).
    Range([f64; 2]),
    /// Through the transfer function's colour and opacity (`--colormap tf`; the library's
    /// default, as before windows were made).
    #[default]
    Table,
}

impl Window {
    /// The grey range, when it is given.
    pub fn range(self) -> Option<[f64; 2]> {
        match self {
            Window::Range(r) => Some(r),
            _ => None,
        }
    }

    /// The window of the frames after one shown through `used` ([`crate::Frame::window`]):
    /// `used`, so that a turntable keeps its first frame's automatic window and does not
    /// flicker; `self` when the frame had none.
    pub fn keeping(self, used: Option<[f64; 2]>) -> Window {
        used.map_or(self, Window::Range)
    }
}

/// The share of a projection's pixels left below its automatic window's low end, and the share
/// above its high end ([`Window::Auto`]).
pub const PROJECTED_TAIL: f64 = 0.005;

/// The default tolerance of [`Integrator::Refined`] (measured: E_rel at most 1 % on the peers'
/// scenes, docs/benchmarks.md).
pub const DEFAULT_REFINE_TOLERANCE: f32 = 0.004;

/// The default early-termination threshold (see docs/benchmarks.md for its measured error).
pub const DEFAULT_ERT: f32 = 0.98;

/// The default error bound of the adaptive step codes (see docs/paper-reproduction.md).
pub const DEFAULT_EPSILON: f32 = 0.01;

/// The visitor a frame's rays are walked by ([`Settings::visitor`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum VisitorKind {
    /// The ground truth: f64, the exact TF, at a finer step.
    Reference,
    /// Adaptive steps by the rectangle rule.
    Adaptive,
    /// Refinement below one step.
    Refined,
    /// Pre-integrated segments.
    PreIntegrated,
    /// The rectangle rule.
    Rectangle,
    /// MIP, MinIP or average.
    Projection,
    /// The first crossing of this value.
    Iso(f64),
}

/// How much finer the reference samples than the frame's step.
pub const REFERENCE_REFINEMENT: f64 = 16.0;

/// The longest step [`Settings::validate`] accepts, in units of the volume's smallest spacing.
pub const MAX_STEP_VOXELS: f64 = 64.0;

/// The shortest step [`Settings::validate`] accepts, in the same units: 64 samples a voxel, a
/// frame about 64 times the default's work (a shorter one would run for minutes and change
/// nothing visible; `--reference` refines below it on purpose).
pub const MIN_STEP_VOXELS: f64 = 1.0 / 64.0;

/// The most clip planes a frame takes.
pub const MAX_CLIP_PLANES: usize = 6;

/// A setting out of its range; the message names the setting as Python and sessions do (the
/// command line names its flags instead).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SettingsError {
    /// A blend mode and iso value that do not fit together.
    #[error(transparent)]
    Mode(#[from] ModeError),
    /// A crop box whose low corner is above its high one along `axis` (0, 1, 2: x, y, z).
    #[error("crop: {}0 = {lo} is above {}1 = {hi}", AXES[*.axis], AXES[*.axis])]
    CropInverted {
        /// The axis.
        axis: usize,
        /// The low corner's coordinate.
        lo: f64,
        /// The high corner's.
        hi: f64,
    },
    /// A crop box that misses the voxels `0..=last` along `axis`.
    #[error("crop: {} {lo}..{hi} lies outside the volume's voxels 0..{last}", AXES[*.axis])]
    CropOutside {
        /// The axis.
        axis: usize,
        /// The box's low coordinate.
        lo: f64,
        /// Its high one.
        hi: f64,
        /// The last voxel along the axis.
        last: usize,
    },
    /// An iso value outside the volume's values `lo ..= hi`.
    #[error("iso {iso} is outside the volume's values {lo} .. {hi}: no surface would be found")]
    IsoOutside {
        /// The iso value.
        iso: f64,
        /// The volume's lowest value.
        lo: f64,
        /// Its highest.
        hi: f64,
    },
    /// A window range outside the projections.
    #[error("a window applies to mode mip, minip and average")]
    WindowWithoutProjection,
    /// The step.
    #[error("step must be in [1/64, 64] (in units of the smallest voxel spacing)")]
    Step,
    /// The refinement tolerance.
    #[error("the refinement tolerance must be in (0, 1]")]
    RefineTolerance,
    /// The termination threshold.
    #[error("ert must be in (0, 1]")]
    Ert,
    /// The adaptive error bound.
    #[error("epsilon must be a non-negative number")]
    Epsilon,
    /// The iso value.
    #[error("the iso value must be finite")]
    Iso,
    /// Shading weights.
    #[error(
        "shading weights must be in 0..=100, the shininess in 0..=10000, the light finite and \
         not zero"
    )]
    Shading,
    /// The ambient occlusion radius.
    #[error("the occlusion radius must be in 1..=32 voxels")]
    AoRadius,
    /// The background.
    #[error("background components must be in 0..=1")]
    Background,
    /// The crop box.
    #[error("crop bounds must be finite, each low at most its high")]
    Crop,
    /// The clip planes.
    #[error("at most 6 clip planes, each with a finite point and a finite, non-zero normal")]
    Planes,
    /// SIMD instructions this CPU lacks.
    #[error("this CPU has no {0}: choose simd auto or scalar")]
    Simd(&'static str),
    /// The projection window.
    #[error("the window must be finite with its low value below its high one")]
    Window,
}

/// The axes' names in messages.
const AXES: [&str; 3] = ["x", "y", "z"];

impl Settings {
    /// The opacity at which rays stop: the ERT threshold with early termination, else never.
    pub fn termination(&self) -> f32 {
        if matches!(self.accel, Accel::LeapErt | Accel::Adaptive) {
            self.ert
        } else {
            f32::INFINITY
        }
    }

    /// With shadows and no light given: the light from `camera`'s upper left
    /// ([`crate::camera_side_light`]), which the front ends take from the first frame's camera
    /// (the light then stays put as a turntable turns, and the light map is built once).
    pub fn light_from(&mut self, camera: &crate::Camera) {
        if let Some(sh) = &mut self.shading
            && sh.shadows
            && sh.light.is_none()
        {
            sh.light = Some(crate::camera_side_light(camera));
        }
    }

    /// True when rays leap with the distance map (the reference never does).
    pub fn leaps(&self) -> bool {
        self.accel != Accel::None && !self.reference
    }

    /// True when rays take the adaptive step codes (the reference never does).
    pub fn adaptive(&self) -> bool {
        self.accel == Accel::Adaptive && !self.reference
    }

    /// Which visitor walks the rays: the one place that decides it. The order is the rule:
    /// the reference first (it overrides the accelerations and the integrator: ground truth
    /// whatever they say), then the mode, then for compositing adaptive sampling (whose step
    /// codes bound the rectangle rule), then the integrator.
    pub(crate) fn visitor(&self) -> VisitorKind {
        match self.mode {
            Mode::Composite if self.reference => VisitorKind::Reference,
            Mode::Composite => match (self.accel, self.integrator) {
                (Accel::Adaptive, Integrator::Rectangle) => VisitorKind::Adaptive,
                (_, Integrator::Refined) => VisitorKind::Refined,
                (_, Integrator::PreIntegrated) => VisitorKind::PreIntegrated,
                (_, Integrator::Rectangle) => VisitorKind::Rectangle,
            },
            Mode::Mip | Mode::Minip | Mode::Average => VisitorKind::Projection,
            Mode::Iso(v) => VisitorKind::Iso(v),
        }
    }

    /// What of these settings keeps a frame from drawing labels (`None`: they are drawn): the
    /// labels are composited by the refined integrator and the rectangle rule, on the walk with
    /// leaping and termination or without; the reference, pre-integration and adaptive steps
    /// (whose step codes know nothing of labels) do not draw them, nor do the other modes.
    pub fn labels_unsupported(&self) -> Option<&'static str> {
        if self.accel == Accel::Adaptive {
            return Some("adaptive steps (--accel adaptive)");
        }
        match self.visitor() {
            VisitorKind::Refined | VisitorKind::Rectangle => None,
            VisitorKind::Reference => Some("--reference"),
            VisitorKind::PreIntegrated => Some("pre-integration"),
            VisitorKind::Projection => Some("a projection"),
            VisitorKind::Iso(_) => Some("the iso-surface"),
            VisitorKind::Adaptive => Some("adaptive steps (--accel adaptive)"),
        }
    }

    /// True when these settings may walk rays as packets (composite with the rectangle rule or
    /// refinement, not the reference, not adaptive; or a projection; packets not refused); the
    /// grid and the CPU decide the rest.
    pub fn packets_allowed(&self) -> bool {
        let kind = self.visitor();
        // Refinement's packets cannot take adaptive steps (it refines the lattice's intervals).
        let composite = matches!(kind, VisitorKind::Rectangle)
            || (kind == VisitorKind::Refined && self.accel != Accel::Adaptive);
        self.simd != Simd::Scalar && (composite || kind == VisitorKind::Projection)
    }

    /// The distance between the samples actually taken: the step, or the reference's finer one.
    pub fn sample_step(&self) -> f64 {
        if self.reference {
            self.step / REFERENCE_REFINEMENT
        } else {
            self.step
        }
    }

    /// Checks every setting's range, for a volume whose smallest voxel spacing is `min_spacing`
    /// (the step is bounded in voxels). The one check behind the CLI, sessions and the viewer.
    pub fn validate(&self, min_spacing: f64) -> Result<(), SettingsError> {
        let steps = self.step / min_spacing;
        // A hair of slack so that a step made world units and back is still in range.
        let slack = 1.0 + 1e-9;
        if !(steps * slack >= MIN_STEP_VOXELS && steps <= MAX_STEP_VOXELS * slack) {
            return Err(SettingsError::Step);
        }
        if !(self.ert > 0.0 && self.ert <= 1.0) {
            return Err(SettingsError::Ert);
        }
        if !(self.epsilon.is_finite() && self.epsilon >= 0.0) {
            return Err(SettingsError::Epsilon);
        }
        if !(self.refine_tolerance > 0.0 && self.refine_tolerance <= 1.0) {
            return Err(SettingsError::RefineTolerance);
        }
        if let Mode::Iso(v) = self.mode
            && !v.is_finite()
        {
            return Err(SettingsError::Iso);
        }
        if let Some(sh) = &self.shading {
            let weights = [sh.ambient, sh.diffuse, sh.specular];
            let weights_ok = weights
                .iter()
                .all(|x| x.is_finite() && (0.0..=100.0).contains(x));
            let shininess_ok = sh.shininess.is_finite() && (0.0..=10000.0).contains(&sh.shininess);
            let light_ok = sh
                .light
                .is_none_or(|l| l.iter().all(|x| x.is_finite()) && l != [0.0; 3]);
            if !(weights_ok && shininess_ok && light_ok) {
                return Err(SettingsError::Shading);
            }
            if !crate::shade::AO_RADIUS_RANGE.contains(&sh.ao_radius) {
                return Err(SettingsError::AoRadius);
            }
        }
        if !self
            .background
            .iter()
            .all(|c| c.is_finite() && (0.0..=1.0).contains(c))
        {
            return Err(SettingsError::Background);
        }
        let crop_ok = |(a, b): ([f64; 3], [f64; 3])| {
            a.iter().chain(&b).all(|x| x.is_finite()) && (0..3).all(|i| a[i] <= b[i])
        };
        if self.crop.is_some_and(|c| !crop_ok(c)) {
            return Err(SettingsError::Crop);
        }
        let plane_ok = |p: &ClipPlane| {
            p.point.iter().chain(&p.normal).all(|x| x.is_finite())
                && p.normal.iter().any(|&x| x != 0.0)
        };
        if self.planes.len() > MAX_CLIP_PLANES || !self.planes.iter().all(plane_ok) {
            return Err(SettingsError::Planes);
        }
        if let Some(missing) = self.simd.missing_feature() {
            return Err(SettingsError::Simd(missing));
        }
        if self
            .window
            .range()
            .is_some_and(|[lo, hi]| !(lo.is_finite() && hi.is_finite() && lo < hi))
        {
            return Err(SettingsError::Window);
        }
        Ok(())
    }
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            mode: Mode::Composite,
            accel: Accel::LeapErt,
            integrator: Integrator::default(),
            epsilon: DEFAULT_EPSILON,
            encoder: Encoder::default(),
            refine_tolerance: DEFAULT_REFINE_TOLERANCE,
            step: 1.0,
            ert: DEFAULT_ERT,
            shading: Some(Shading::default()),
            background: [0.0; 3],
            crop: None,
            planes: Vec::new(),
            jitter: None,
            reference: false,
            simd: Simd::Auto,
            window: Window::Table,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_as_users_spell_them_and_unknown_names_list_the_choices() {
        // What the docs, the README and old sessions spell, written out (not taken from the
        // tables, so a renamed entry fails here).
        let accel = [
            ("none", Accel::None),
            ("leap", Accel::Leap),
            ("leap+ert", Accel::LeapErt),
            ("LEAP+ERT", Accel::LeapErt),
            ("adaptive", Accel::Adaptive),
        ];
        for (s, want) in accel {
            assert_eq!(s.parse::<Accel>(), Ok(want), "{s}");
            assert_eq!(want.to_string(), s.to_ascii_lowercase());
        }
        let integrator = [
            ("rectangle", Integrator::Rectangle),
            ("preintegrated", Integrator::PreIntegrated),
            ("Refined", Integrator::Refined),
        ];
        for (s, want) in integrator {
            assert_eq!(s.parse::<Integrator>(), Ok(want), "{s}");
        }
        for (s, want) in [
            ("heuristic", Encoder::Heuristic),
            ("sequential", Encoder::HeuristicSequential),
            ("exhaustive", Encoder::Exhaustive),
        ] {
            assert_eq!(s.parse::<Encoder>(), Ok(want), "{s}");
        }
        for (s, want) in [
            ("composite", Blend::Composite),
            ("MIP", Blend::Mip),
            ("minip", Blend::Minip),
            ("average", Blend::Average),
            ("iso", Blend::Iso),
        ] {
            assert_eq!(s.parse::<Blend>(), Ok(want), "{s}");
        }
        for s in ["leap-ert", "leap ert", "", " leap", "compositing", "max"] {
            assert!(
                s.parse::<Accel>().is_err() && s.parse::<Blend>().is_err(),
                "{s}"
            );
        }
        assert_eq!(Mode::of(Blend::Iso, Some(5.0)).unwrap().name(), "iso");
        assert_eq!(Mode::of(Blend::Mip, None).unwrap().name(), "mip");
        let e = "fast".parse::<Accel>().unwrap_err().to_string();
        assert_eq!(
            e,
            "accel 'fast' is not one of none, leap, leap+ert, adaptive"
        );
        assert_eq!(Mode::of(Blend::Iso, None), Err(ModeError::IsoWithoutValue));
        assert_eq!(
            Mode::of(Blend::Mip, Some(1.0)),
            Err(ModeError::ValueWithoutIso)
        );
    }

    #[test]
    fn validate_refuses_each_setting_out_of_range() {
        let ok = Settings::default();
        assert_eq!(ok.validate(1.0), Ok(()));
        let bad = |f: &dyn Fn(&mut Settings)| {
            let mut s = Settings::default();
            f(&mut s);
            s.validate(0.5).unwrap_err()
        };
        assert_eq!(bad(&|s| s.step = 0.0), SettingsError::Step);
        assert_eq!(bad(&|s| s.step = 33.0), SettingsError::Step); // 66 voxels of 0.5
        assert_eq!(bad(&|s| s.step = f64::NAN), SettingsError::Step);
        assert_eq!(bad(&|s| s.step = 1e-6), SettingsError::Step);
        assert_eq!(bad(&|s| s.step = 0.5 / 65.0), SettingsError::Step);
        assert_eq!(
            bad(&|s| s.crop = Some(([0.0; 3], [1.0, -1.0, 1.0]))),
            SettingsError::Crop
        );
        let mut fine = Settings {
            step: 0.5 / 64.0,
            ..Settings::default()
        };
        assert_eq!(fine.validate(0.5), Ok(()));
        fine.step = 32.0;
        assert_eq!(fine.validate(0.5), Ok(()));
        assert_eq!(bad(&|s| s.ert = 0.0), SettingsError::Ert);
        assert_eq!(bad(&|s| s.ert = f32::NAN), SettingsError::Ert);
        assert_eq!(bad(&|s| s.epsilon = -1.0), SettingsError::Epsilon);
        assert_eq!(
            bad(&|s| s.mode = Mode::Iso(f64::INFINITY)),
            SettingsError::Iso
        );
        assert_eq!(
            bad(&|s| s.shading.as_mut().unwrap().shininess = -1.0),
            SettingsError::Shading
        );
        assert_eq!(
            bad(&|s| s.shading.as_mut().unwrap().light = Some([0.0; 3])),
            SettingsError::Shading
        );
        assert_eq!(
            bad(&|s| s.shading.as_mut().unwrap().ao_radius = 0.0),
            SettingsError::AoRadius
        );
        assert_eq!(bad(&|s| s.background = [2.0; 3]), SettingsError::Background);
        assert_eq!(
            bad(&|s| s.crop = Some(([0.0; 3], [f64::NAN; 3]))),
            SettingsError::Crop
        );
        let plane = ClipPlane {
            point: [0.0; 3],
            normal: [0.0; 3],
        };
        assert_eq!(bad(&|s| s.planes = vec![plane]), SettingsError::Planes);
        assert_eq!(
            bad(&|s| s.window = Window::Range([5.0, 5.0])),
            SettingsError::Window
        );
        assert_eq!(
            bad(&|s| s.window = Window::Range([0.0, f64::INFINITY])),
            SettingsError::Window
        );
    }
}
