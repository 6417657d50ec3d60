//! A frame's options as a person gives them (the command line's flags, Python's keyword
//! arguments, a viewer session) and the one way they become [`Settings`]: the defaults of
//! what was not given, the checks against the volume, the projection window. The front ends
//! only spell the options; a flag's name in an error message is theirs to add.

use crate::settings::{
    Accel, Blend, DEFAULT_EPSILON, DEFAULT_ERT, DEFAULT_REFINE_TOLERANCE, Encoder, Integrator,
    Mode, Settings, SettingsError, Simd, Window,
};
use crate::shade::Shading;
use crate::walk::ClipPlane;

/// What a front end was given for a frame; `None` where nothing was said.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameOptions {
    /// The blend mode.
    pub mode: Blend,
    /// The iso value (mode iso only).
    pub iso: Option<f64>,
    /// The accelerations; leap+ERT when not given.
    pub accel: Option<Accel>,
    /// The integrator: when not given, refinement below one step, or what [`Self::accel_alone`]
    /// says when an acceleration is given.
    pub integrator: Option<Integrator>,
    /// What an acceleration given without an integrator asks for.
    pub accel_alone: AccelAlone,
    /// The step-code encoder of adaptive sampling.
    pub encoder: Encoder,
    /// Adaptive sampling's error bound.
    pub epsilon: f32,
    /// Refinement's tolerance.
    pub refine_tolerance: f32,
    /// The distance between samples, in units of the volume's smallest voxel spacing.
    pub step: f64,
    /// The early-termination opacity.
    pub ert: f32,
    /// Phong shading with these weights, or `None` for unshaded emission.
    pub shading: Option<ShadingOptions>,
    /// The background colour, linear 0..1.
    pub background: [f32; 3],
    /// The index-space crop box.
    pub crop: Option<([f64; 3], [f64; 3])>,
    /// World-space clipping half-spaces.
    pub planes: Vec<ClipPlane>,
    /// The lattice jitter's seed.
    pub jitter: Option<u64>,
    /// The ground truth ([`Settings::reference`]).
    pub reference: bool,
    /// Which instructions walk the rays.
    pub simd: Simd,
    /// How a projection shows its values: [`Window::Auto`] unless a range or the table is
    /// asked for. Ignored outside projections, where a range is refused.
    pub window: Window,
}

impl Default for FrameOptions {
    /// Nothing given: what `vge render` with no flags renders.
    fn default() -> Self {
        FrameOptions {
            mode: Blend::Composite,
            iso: None,
            accel: None,
            integrator: None,
            accel_alone: AccelAlone::PaperStep,
            encoder: Encoder::default(),
            epsilon: DEFAULT_EPSILON,
            refine_tolerance: DEFAULT_REFINE_TOLERANCE,
            step: 1.0,
            ert: DEFAULT_ERT,
            shading: Some(ShadingOptions::default()),
            background: [0.0; 3],
            crop: None,
            planes: Vec::new(),
            jitter: None,
            reference: false,
            simd: Simd::Auto,
            window: Window::Auto,
        }
    }
}

/// What an acceleration given without an integrator asks for: the one place where the front
/// ends differ on purpose.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum AccelAlone {
    /// The paper's fixed step too, the rectangle rule: on the command line, `--accel leap+ert`
    /// (or `adaptive`) reproduces the paper's frames and tables.
    #[default]
    PaperStep,
    /// Only the acceleration changes (Python: `accel=` is a speed option there, and the
    /// picture stays the accurate default's; `integrator="rectangle"` asks for the paper's).
    OnlyAccel,
}

/// Phong weights given one by one; each one not given keeps the base's ([`Shading::default`],
/// or a scene's own shading).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ShadingOptions {
    /// The ambient weight.
    pub ambient: Option<f32>,
    /// The diffuse weight.
    pub diffuse: Option<f32>,
    /// The specular weight.
    pub specular: Option<f32>,
    /// The specular exponent.
    pub shininess: Option<f32>,
    /// The light's direction (world space, towards the light); the headlight when not given
    /// (with shadows: [`Shading::resolved`]'s).
    pub light: Option<[f64; 3]>,
    /// Shadows on or off.
    pub shadows: Option<bool>,
    /// Ambient occlusion on or off.
    pub ao: Option<bool>,
    /// The occlusion radius, voxels.
    pub ao_radius: Option<f32>,
}

impl ShadingOptions {
    /// `base` with the weights given in place of its own.
    pub fn over(&self, base: Shading) -> Shading {
        Shading {
            ambient: self.ambient.unwrap_or(base.ambient),
            diffuse: self.diffuse.unwrap_or(base.diffuse),
            specular: self.specular.unwrap_or(base.specular),
            shininess: self.shininess.unwrap_or(base.shininess),
            light: self.light.or(base.light),
            shadows: self.shadows.unwrap_or(base.shadows),
            ao: self.ao.unwrap_or(base.ao),
            ao_radius: self.ao_radius.unwrap_or(base.ao_radius),
        }
    }
}

impl FrameOptions {
    /// The accelerations: as given, else leap+ERT.
    pub fn accel(&self) -> Accel {
        self.accel.unwrap_or(Accel::LeapErt)
    }

    /// The integrator: as given; else refinement below one step, unless an acceleration is
    /// given and [`Self::accel_alone`] asks for the paper's step with it.
    pub fn integrator(&self) -> Integrator {
        match (self.integrator, self.accel, self.accel_alone) {
            (Some(i), _, _) => i,
            (None, Some(_), AccelAlone::PaperStep) => Integrator::Rectangle,
            (None, _, _) => Integrator::Refined,
        }
    }

    /// The settings of a frame of a volume of `dims` voxels with values in `range` and smallest
    /// voxel spacing `min_spacing`: [`Self::check_against`] the volume, then
    /// [`Self::settings`].
    pub fn settings_for(
        &self,
        dims: [usize; 3],
        range: (f64, f64),
        min_spacing: f64,
    ) -> Result<Settings, SettingsError> {
        self.check_against(dims, range)?;
        self.settings(min_spacing)
    }

    /// The settings, checked ([`Settings::validate`]), for a volume whose smallest voxel spacing
    /// is `min_spacing` (the unit of [`Self::step`]). A range window outside the projections is
    /// refused; the window of other modes is [`Window::Auto`], whatever was asked.
    pub fn settings(&self, min_spacing: f64) -> Result<Settings, SettingsError> {
        let mode = Mode::of(self.mode, self.iso)?;
        let window = match (mode.is_projection(), self.window) {
            (true, w) => w,
            (false, Window::Range(_)) => return Err(SettingsError::WindowWithoutProjection),
            (false, _) => Window::Auto,
        };
        let settings = Settings {
            mode,
            accel: self.accel(),
            integrator: self.integrator(),
            epsilon: self.epsilon,
            encoder: self.encoder,
            refine_tolerance: self.refine_tolerance,
            step: self.step * min_spacing,
            ert: self.ert,
            shading: self.shading.map(|s| s.over(Shading::default())),
            background: self.background,
            crop: self.crop,
            planes: self.planes.clone(),
            jitter: self.jitter,
            reference: self.reference,
            simd: self.simd,
            window,
        };
        settings.validate(min_spacing)?;
        Ok(settings)
    }

    /// The options that only make sense against the volume's values and size: a crop box with
    /// its low corner at most its high one that meets the voxels, an iso value the values reach.
    pub fn check_against(&self, dims: [usize; 3], range: (f64, f64)) -> Result<(), SettingsError> {
        if let Some((lo, hi)) = self.crop {
            for axis in 0..3 {
                let (a, b) = (lo[axis], hi[axis]);
                if a > b {
                    return Err(SettingsError::CropInverted { axis, lo: a, hi: b });
                }
                let last = dims[axis].max(2) - 1;
                if b < 0.0 || a > last as f64 {
                    return Err(SettingsError::CropOutside {
                        axis,
                        lo: a,
                        hi: b,
                        last: dims[axis].saturating_sub(1),
                    });
                }
            }
        }
        if let Some(iso) = self.iso
            && iso.is_finite()
            && !(range.0..=range.1).contains(&iso)
        {
            return Err(SettingsError::IsoOutside {
                iso,
                lo: range.0,
                hi: range.1,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::ModeError;

    #[test]
    fn nothing_given_is_the_accurate_default_and_an_acceleration_asks_for_the_fixed_step() {
        let s = FrameOptions::default().settings(0.5).unwrap();
        assert_eq!(
            (s.accel, s.integrator, s.step, s.window),
            (Accel::LeapErt, Integrator::Refined, 0.5, Window::Auto)
        );
        assert_eq!(s.shading, Some(Shading::default()));
        let paper = FrameOptions {
            accel: Some(Accel::LeapErt),
            ..FrameOptions::default()
        };
        assert_eq!(
            paper.settings(1.0).unwrap().integrator,
            Integrator::Rectangle
        );
        let both = FrameOptions {
            accel: Some(Accel::Leap),
            integrator: Some(Integrator::Refined),
            ..FrameOptions::default()
        };
        assert_eq!(both.settings(1.0).unwrap().integrator, Integrator::Refined);
    }

    #[test]
    fn weights_given_replace_the_base_ones_only() {
        let o = ShadingOptions {
            specular: Some(0.0),
            light: Some([1.0, 0.0, 0.0]),
            ..ShadingOptions::default()
        };
        let base = Shading {
            ambient: 0.5,
            ..Shading::default()
        };
        let s = o.over(base);
        assert_eq!((s.ambient, s.specular), (0.5, 0.0));
        assert_eq!((s.diffuse, s.light), (base.diffuse, Some([1.0, 0.0, 0.0])));
    }

    #[test]
    fn windows_belong_to_projections() {
        let range = FrameOptions {
            window: Window::Range([0.0, 100.0]),
            ..FrameOptions::default()
        };
        assert_eq!(
            range.settings(1.0).unwrap_err(),
            SettingsError::WindowWithoutProjection
        );
        let mip = FrameOptions {
            mode: Blend::Mip,
            ..range.clone()
        };
        assert_eq!(
            mip.settings(1.0).unwrap().window,
            Window::Range([0.0, 100.0])
        );
        let table = FrameOptions {
            window: Window::Table,
            ..FrameOptions::default()
        };
        assert_eq!(table.settings(1.0).unwrap().window, Window::Auto);
        let backwards = FrameOptions {
            window: Window::Range([100.0, 0.0]),
            ..mip
        };
        assert_eq!(backwards.settings(1.0).unwrap_err(), SettingsError::Window);
    }

    #[test]
    fn the_volume_bounds_the_crop_box_and_the_iso_value() {
        let crop = |lo, hi| FrameOptions {
            crop: Some((lo, hi)),
            ..FrameOptions::default()
        };
        let dims = [10, 20, 30];
        assert_eq!(
            crop([0.0, 5.0, 0.0], [9.0, 4.0, 29.0]).check_against(dims, (0.0, 1.0)),
            Err(SettingsError::CropInverted {
                axis: 1,
                lo: 5.0,
                hi: 4.0
            })
        );
        assert_eq!(
            crop([0.0, 0.0, 30.0], [9.0, 19.0, 40.0]).check_against(dims, (0.0, 1.0)),
            Err(SettingsError::CropOutside {
                axis: 2,
                lo: 30.0,
                hi: 40.0,
                last: 29
            })
        );
        assert!(
            crop([-5.0, 0.0, 0.0], [0.0, 19.0, 29.0])
                .check_against(dims, (0.0, 1.0))
                .is_ok()
        );
        let iso = |v| FrameOptions {
            mode: Blend::Iso,
            iso: Some(v),
            ..FrameOptions::default()
        };
        let e = iso(300.0)
            .settings_for(dims, (0.0, 255.0), 1.0)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "iso 300 is outside the volume's values 0 .. 255: no surface would be found"
        );
        assert!(iso(255.0).settings_for(dims, (0.0, 255.0), 1.0).is_ok());
        let no_value = FrameOptions {
            mode: Blend::Iso,
            ..FrameOptions::default()
        };
        assert_eq!(
            no_value.settings(1.0).unwrap_err(),
            SettingsError::Mode(ModeError::IsoWithoutValue)
        );
    }
}
