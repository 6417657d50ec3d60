//! vge-render: the ray caster.
//!
//! A [`Renderer`] holds a volume's sample grid (value and gradient per voxel, bricked) and per-cell
//! value ranges; [`Renderer::prepare`] tabulates a transfer function and builds the distance map;
//! [`Renderer::render`] casts one ray per pixel from a [`Camera`] in 8x8 tiles over threads, each
//! ray walked by the crate's one ray walk (enter, leap, sample, classify, shade, composite,
//! terminate, exit), which the VGE simulator replays through [`Renderer::trace`].
//! [`compare`] measures one image against another.
//!
//! ```
//! use vge_render::{Camera, Orbit, Renderer, Settings};
//! use vge_transfer::TransferFunction;
//! use vge_volume::{Geometry, Volume, VoxelData};
//!
//! // A 16³ cube of value 200 in a 32³ volume.
//! let n = 32;
//! let data: Vec<u8> = (0..n * n * n)
//!     .map(|i| {
//!         let (x, y, z) = (i % n, (i / n) % n, i / (n * n));
//!         if (8..24).contains(&x) && (8..24).contains(&y) && (8..24).contains(&z) { 200 } else { 0 }
//!     })
//!     .collect();
//! let vol = Volume::new(Geometry::new([n, n, n], [1.0; 3]), VoxelData::U8(data)).unwrap();
//! let tf = TransferFunction::from_json(r#"{"opacity": [[100, 0], [150, 0.5]]}"#, "inline").unwrap();
//! let r = Renderer::new(&vol);
//! let s = Settings::default();
//! let frame = r.render(&r.prepare(&tf, &s), &Camera::orbit(vol.geometry(), &Orbit::default()), 32, 32, &s);
//! assert!(frame.image.rgb[16 * 32 + 16][0] > 0.5); // the centre pixel sees the cube
//! assert_eq!(frame.image.rgb[0], [0.0; 3]);        // the corner sees the background
//! ```
#![deny(missing_docs)]

mod blend;
mod brick;
mod camera;
mod classify;
mod composite;
mod depth;
mod extinction;
mod grid;
mod image;
mod labels;
mod light;
mod metrics;
mod options;
mod packet;
mod part;
mod potential;
mod prepare;
mod rays;
mod refine;
mod renderer;
mod seed;
mod settings;
mod shade;
mod simd;
mod tile;
mod trace;
mod walk;
mod window;
mod work;

pub use brick::{Brick, KdTree, SplitError, footprint, ghost_layers, radix_factors};
pub use camera::{
    AxisView, Camera, CameraError, FOV_DEGREES, MAX_ZOOM, Orbit, Projection, RayGen, Up, bounds,
};
pub use composite::{composite_segment, over_background};
pub use image::{
    DEFAULT_MAX_PIXELS, Image, ImageError, check_pixel_budget, may_replace, to_u8, write_apng,
    write_file,
};
pub use labels::{
    LabelError, LabelLook, LabelMap, LabelStyle, MAX_LABEL_VALUE, MAX_LABELS, Overlay,
    label_counts, palette,
};
pub use metrics::{Metrics, SizeMismatch, compare, e_rel_estimate, heatmap, ssim};
pub use options::{AccelAlone, FrameOptions, ShadingOptions};
pub use part::{Part, empty_part, merge};
pub use prepare::Prepared;
pub use renderer::stepmap_tables;
pub use renderer::{Frame, FrameTrace, PartFrame, Renderer, Watch, memory_estimate};
pub use settings::{
    Accel, Blend, DEFAULT_EPSILON, DEFAULT_ERT, DEFAULT_REFINE_TOLERANCE, Encoder, Integrator,
    MAX_CLIP_PLANES, MAX_STEP_VOXELS, MIN_STEP_VOXELS, MemoryLayout, Mode, ModeError, NameTable,
    PROJECTED_TAIL, REFERENCE_REFINEMENT, Settings, SettingsError, Simd, UnknownName, Window,
};
pub use shade::{AO_RADIUS_RANGE, DEFAULT_AO_RADIUS, Shading, camera_side_light};
pub use trace::{NO_VISIT, RayRecord, Trace, Visit};
pub use walk::{ClipPlane, Counts};
pub use work::{PacketWork, Stats};
