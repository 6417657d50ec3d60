//! [`Renderer::depth`]: a frame's depth image (see `crate::depth`).

use super::{Renderer, Watch, pixel_index, tiles_of, with_grid};
use crate::camera::Camera;
use crate::grid::{Layout, SampleGrid, Word};
use crate::prepare::Prepared;
use crate::settings::Settings;
use crate::shade::ShadeFrame;
use crate::tile::Ctx;
use crate::walk::Medium;

impl Renderer {
    /// The depth image of the frame [`Renderer::render`] draws with the same arguments: per
    /// pixel (row by row) the distance along its ray, in world units from the camera's eye
    /// (from the plane through the eye across the view, for a parallel projection), at which
    /// the opacity composited front to back first reaches `threshold` (in (0, 1]), found to
    /// within one step; NaN where it never does. `watch` stops it and counts its bundles, as
    /// [`Renderer::render_until`]'s; `None` when stopped.
    ///
    /// # Panics
    /// On a brick's renderer ([`Renderer::for_brick`]): a brick sees only part of each ray.
    pub fn depth(
        &self,
        prep: &Prepared,
        camera: &Camera,
        (width, height): (usize, usize),
        s: &Settings,
        threshold: f32,
        watch: Option<&Watch>,
    ) -> Option<Vec<f32>> {
        assert!(self.brick.is_none(), "a depth image is a whole volume's");
        let size = (width, height);
        with_grid!(&self.grid, g => self.depth_grid(g, prep, camera, size, s, threshold, watch))
    }

    #[allow(clippy::too_many_arguments)] // the arguments of `depth`, and its grid
    fn depth_grid<W: Word, L: Layout>(
        &self,
        grid: &SampleGrid<W, L>,
        prep: &Prepared,
        camera: &Camera,
        (width, height): (usize, usize),
        s: &Settings,
        threshold: f32,
        watch: Option<&Watch>,
    ) -> Option<Vec<f32>> {
        let shade = ShadeFrame::new(
            s.shading.unwrap_or_default().resolved(&self.geometry),
            &self.geometry,
            self.range,
        );
        let plain = Medium::new(grid, None).expect("a grid without maps always fits");
        let leaping = Medium::new(grid, prep.leap_map(s))
            .unwrap_or_else(|e| panic!("the prepared maps are for another grid: {e}"));
        let ctx = Ctx {
            shadows: None,
            leaping,
            plain,
            prep,
            rays: camera.rays(width, height),
            space: self.ray_space(s),
            shade: &shade,
            packets: None,
            extras: self.extras(prep),
            parts: false,
            s,
            domain: self.domain,
            front: None,
        };
        let tiles = tiles_of((width, height), watch, |x0, y0| {
            ctx.depth_tile((x0, y0), (width, height), threshold)
        })?;
        let mut depth = vec![f32::NAN; width * height];
        for (i, tile) in tiles.into_iter().enumerate() {
            for (j, p) in tile.px.into_iter().enumerate() {
                depth[pixel_index(i, j, width)] = p[0];
            }
        }
        Some(depth)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Orbit;
    use vge_volume::{Geometry, Volume, VoxelData};

    /// A 64^3 volume, 0 but for an opaque ball of radius 12 voxels centred at `c`.
    fn ball(c: [f64; 3]) -> Volume {
        let n = 64;
        let mut v = vec![0u8; n * n * n];
        for z in 0..n {
            for y in 0..n {
                for x in 0..n {
                    let d = [x as f64 - c[0], y as f64 - c[1], z as f64 - c[2]];
                    if d.iter().map(|a| a * a).sum::<f64>() <= 144.0 {
                        v[(z * n + y) * n + x] = 200;
                    }
                }
            }
        }
        Volume::new(Geometry::new([n, n, n], [1.0; 3]), VoxelData::U8(v)).unwrap()
    }

    /// The centre pixel's depth and the top-left corner's, looking along +y.
    fn depths(v: &Volume, threshold: f32) -> (f32, f32) {
        let r = Renderer::new(v);
        let tf = vge_transfer::TransferFunction {
            opacity: vec![[0.0, 0.0], [100.0, 0.0], [101.0, 1.0], [255.0, 1.0]],
            color: vec![[0.0, 1.0, 1.0, 1.0], [255.0, 1.0, 1.0, 1.0]],
            unit_distance: 1.0,
            gradient_opacity: None,
        };
        let s = Settings::default();
        let p = r.prepare(&tf, &s);
        let cam = Camera::orbit(v.geometry(), &Orbit::default());
        let d = r.depth(&p, &cam, (33, 33), &s, threshold, None).unwrap();
        (d[16 * 33 + 16], d[0])
    }

    #[test]
    fn the_depth_of_a_ball_moved_towards_the_camera_shrinks_by_the_move() {
        let (far, corner) = depths(&ball([31.5, 31.5, 31.5]), 0.5);
        let (near, _) = depths(&ball([31.5, 21.5, 31.5]), 0.5);
        // The camera looks along +y: the ball 10 voxels lower in y is 10 units nearer; the
        // depth is found to within one step (1 voxel) at each.
        assert!(far.is_finite() && near.is_finite(), "{far} {near}");
        assert!((far - near - 10.0).abs() <= 1.0, "far {far}, near {near}");
        // The corner's ray misses the ball: no depth.
        assert!(corner.is_nan());
        // The ball's front is 12 voxels before its centre; the eye is where the centre's depth
        // less the radius puts it, the same for both (a sanity check of the unit: world units).
        let (first, _) = depths(&ball([31.5, 31.5, 31.5]), 1e-3);
        assert!(
            first <= far && far - first <= 1.0,
            "first {first}, at half {far}"
        );
    }
}
