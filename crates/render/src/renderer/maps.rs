//! Preparing a frame's maps for a transfer function ([`Prepared`]): the tables, the emptiness
//! mask, the distance maps, refinement's potential, the step codes; and when they are stale.

use std::sync::Arc;
use std::time::Instant;

use vge_accel::DistanceMap;
use vge_transfer::{Lut, TransferFunction};

use super::Renderer;
use crate::labels::{LabelNear, LabelOptics, LabelStyle, OverlayOptics};
use crate::light::{LightKey, LightMap};
use crate::potential::{Peaks, Potential};
use crate::prepare::Prepared;
use crate::settings::{Mode, Settings, VisitorKind};
use crate::walk::BLOCK;

/// True when settings `s` refine (composite mode, refined integrator): the frame needs the
/// potential map.
fn refines(s: &Settings) -> bool {
    s.visitor() == VisitorKind::Refined
}

impl Renderer {
    /// Tabulates `tf` for the settings' step and builds the distance map when leaping (and the
    /// step map for adaptive sampling).
    pub fn prepare(&self, tf: &TransferFunction, s: &Settings) -> Prepared {
        self.prepare_with(tf, s, None)
    }

    /// Like [`Renderer::prepare`], with the step codes given (e.g. from a cache) instead of
    /// encoded; they must have one code per voxel of [`Renderer::voxel_dims`].
    pub fn prepare_with(
        &self,
        tf: &TransferFunction,
        s: &Settings,
        codes: Option<Vec<u8>>,
    ) -> Prepared {
        self.prepare_styled(tf, &self.label_style, s, codes)
    }

    /// Like [`Renderer::prepare`] with the labels drawn in `style` instead of the renderer's
    /// own ([`Renderer::set_label_style`]): for a caller that shares the renderer between
    /// threads and changes the labels' look per frame (the viewer). [`Renderer::is_prepared_for`]
    /// compares with the renderer's own style.
    pub fn prepare_labelled(
        &self,
        tf: &TransferFunction,
        style: &LabelStyle,
        s: &Settings,
    ) -> Prepared {
        self.prepare_styled(tf, style, s, None)
    }

    fn prepare_styled(
        &self,
        tf: &TransferFunction,
        style: &LabelStyle,
        s: &Settings,
        codes: Option<Vec<u8>>,
    ) -> Prepared {
        let lut = Lut::new(tf, self.domain, s.step);
        let unit_lut = Lut::new(tf, self.domain, tf.unit_distance);
        let leap = s.leaps();
        let t0 = Instant::now();
        // The mask as the distance map's seed (0 where visible), transformed in its own buffer;
        // when refining, each cell's potential from the same pass over the grid.
        let peaks = refines(s).then(|| Peaks::new(&unit_lut));
        let mut potential = None;
        let mask = match s.mode {
            _ if !leap => None,
            Mode::Composite => {
                let visible = vge_accel::visible_test(&lut);
                match &peaks {
                    Some(p) => {
                        let (seed, pot) = self.cell_map_pair(|l, h| {
                            (if visible(l, h) { 0 } else { u8::MAX }, p.of(l, h))
                        });
                        potential = Some(pot);
                        Some(seed)
                    }
                    None => Some(self.seed(visible)),
                }
            }
            Mode::Iso(v) => Some(self.seed(vge_accel::iso_test(
                self.domain.bin((v - self.domain.offset) as f32),
            ))),
            // Projections look at every value; emptiness under the TF does not bound them.
            Mode::Mip | Mode::Minip | Mode::Average => None,
        };
        if let Some(p) = &peaks
            && potential.is_none()
        {
            potential = Some(self.cell_order(self.cell_map(|l, h| p.of(l, h))));
        }
        // The potential map is in the grid's cell order.
        let potential = potential.map(|c| Potential::new(c, tf, s.step));
        let (labels, overlay, near) = self.extra_optics(tf, s, style);
        // A cell where a visible label or the overlay may show is not empty, whatever the TF says.
        let mask = match (mask, &near) {
            (Some(mut m), Some(n)) => {
                for (m, &v) in m.iter_mut().zip(&n.map) {
                    if v != 0 {
                        *m = 0;
                    }
                }
                Some(m)
            }
            (m, _) => m,
        };
        let mask_ms = t0.elapsed().as_secs_f64() * 1e3;
        let t1 = Instant::now();
        let blocks = mask
            .as_ref()
            .map(|m| DistanceMap::coarse_of_seed(m, self.cell_dims(), BLOCK));
        let mut dist = mask.map(|m| DistanceMap::from_seed(m, self.cell_dims()));
        // The map in the grid's cell order, in its own buffer; adaptive steps encode from the
        // x-fastest map, which is then kept too.
        let cells = if s.adaptive() {
            dist.as_ref().map(|d| self.cell_order(d.d.clone()))
        } else {
            dist.take().map(|d| self.cell_order(d.d))
        };
        let distance_ms = t1.elapsed().as_secs_f64() * 1e3;
        let t2 = Instant::now();
        let given = codes.filter(|c| c.len() == self.voxel_dims().iter().product::<usize>());
        let (codes, cell_codes) = match (&dist, s.adaptive()) {
            (Some(d), true) => {
                let codes =
                    given.unwrap_or_else(|| self.encode(&lut, &d.d, s.epsilon, s.encoder, s.step));
                let cc = vge_accel::cell_codes(&codes, self.voxel_dims(), self.cell_dims());
                (Some(codes), Some(self.cell_order(cc)))
            }
            _ => (None, None),
        };
        let encode_ms = t2.elapsed().as_secs_f64() * 1e3;
        let light = self.light_map(&lut, s);
        Prepared {
            light_ms: light.as_ref().map_or(0.0, |l| l.ms),
            light: light.map(Arc::new),
            lut,
            unit_lut,
            cells,
            blocks,
            codes,
            cell_codes,
            potential,
            labels,
            overlay,
            near,
            encode_ms,
            mask_ms,
            distance_ms,
            tf: tf.clone(),
            mode: s.mode,
            step: s.step,
        }
    }

    /// `p` made for step `s.step` instead of its own, without building its maps again: the
    /// tables for the new step, the emptiness and distance maps as they are. `None` when the
    /// maps would differ: another TF or mode, adaptive steps (their codes depend on the step),
    /// refinement from maps made without its potential, or a table whose visible bins are not
    /// the same at the new step (an opacity that rounds to zero at one step and not at the
    /// other).
    pub fn restep(&self, p: &Prepared, tf: &TransferFunction, s: &Settings) -> Option<Prepared> {
        if p.tf != *tf || p.mode != s.mode || s.adaptive() || p.codes.is_some() {
            return None;
        }
        // The labels keep the style `p` was made with (the viewer's may not be the renderer's).
        if p.labels.is_some() != self.label_optics_style(s).is_some()
            || p.overlay.as_ref().map(|o| &o.tf) != self.overlay_tf(s)
        {
            return None;
        }
        if !self.same_light(p, s) {
            return None;
        }
        if p.cells.is_some() != (s.leaps() && matches!(s.mode, Mode::Composite | Mode::Iso(_)))
            || (refines(s) && p.potential.is_none())
        {
            return None;
        }
        let lut = Lut::new(tf, self.domain, s.step);
        if !lut.same_visibility(&p.lut) {
            return None;
        }
        Some(Prepared {
            lut,
            unit_lut: p.unit_lut.clone(),
            cells: p.cells.clone(),
            blocks: p.blocks.clone(),
            codes: None,
            cell_codes: None,
            potential: p
                .potential
                .as_ref()
                .filter(|_| refines(s))
                .map(|m| m.restep(tf, s.step)),
            labels: p
                .labels
                .as_ref()
                .and_then(|l| self.label_optics(tf, s, &l.style)),
            overlay: p.overlay.clone(),
            near: p.near.clone(),
            light: p.light.clone(),
            light_ms: 0.0,
            encode_ms: 0.0,
            mask_ms: 0.0,
            distance_ms: 0.0,
            tf: tf.clone(),
            mode: s.mode,
            step: s.step,
        })
    }

    /// True if `p` was prepared for this transfer function and these settings.
    pub fn is_prepared_for(&self, p: &Prepared, tf: &TransferFunction, s: &Settings) -> bool {
        let leap = s.leaps();
        p.tf == *tf
            && p.mode == s.mode
            && p.step == s.step
            && (p.cells.is_some() == leap || !matches!(s.mode, Mode::Composite | Mode::Iso(_)))
            && p.potential.is_some() == refines(s)
            && self.same_extras(p, s)
            && self.same_light(p, s)
    }

    /// The light map settings `s` need (`None`: none, or a brick's, which has no light map:
    /// the light's path crosses the other bricks).
    pub(crate) fn light_key(&self, s: &Settings) -> Option<LightKey> {
        if self.is_brick() {
            return None;
        }
        LightKey::of(s, &self.geometry)
    }

    /// True when `p`'s light map is the one settings `s` need.
    fn same_light(&self, p: &Prepared, s: &Settings) -> bool {
        p.light.as_ref().map(|l| &l.key) == self.light_key(s).as_ref()
    }

    /// The light map settings `s` need, from table `lut`.
    fn light_map(&self, lut: &Lut, s: &Settings) -> Option<LightMap> {
        let key = self.light_key(s)?;
        let shading = s.shading.unwrap_or_default().resolved(&self.geometry);
        let shade = crate::shade::ShadeFrame::new(shading, &self.geometry, self.range);
        let space = self.ray_space(s);
        Some(
            crate::renderer::with_grid!(&self.grid, g => LightMap::build(
                g,
                &self.geometry,
                lut,
                &shade,
                &space,
                key,
            )),
        )
    }

    /// True when `p`'s labels and overlay are this renderer's for settings `s`.
    fn same_extras(&self, p: &Prepared, s: &Settings) -> bool {
        p.labels.as_ref().map(|l| &l.style) == self.label_optics_style(s)
            && p.overlay.as_ref().map(|o| &o.tf) == self.overlay_tf(s)
    }

    /// The overlay's TF a frame of settings `s` is prepared with (`None`: no overlay).
    fn overlay_tf(&self, s: &Settings) -> Option<&TransferFunction> {
        self.overlay
            .as_ref()
            .filter(|_| s.mode == Mode::Composite)
            .map(|(_, tf)| tf)
    }

    /// The labels' optics, the overlay's table and the cells either may show in, for `tf` and
    /// settings `s`.
    fn extra_optics(
        &self,
        tf: &TransferFunction,
        s: &Settings,
        style: &LabelStyle,
    ) -> (
        Option<LabelOptics>,
        Option<OverlayOptics>,
        Option<LabelNear>,
    ) {
        let labels = self.label_optics(tf, s, style);
        let overlay = self
            .overlay_tf(s)
            .zip(self.overlay.as_ref())
            .map(|(t, (o, _))| OverlayOptics::new(o, t, s.step));
        let mut shows = Vec::new();
        if let (Some(l), Some(m)) = (&labels, &self.labels)
            && !l.none_visible()
        {
            shows.push(l.visible_cells(m));
        }
        if let (Some(o), Some((ov, _))) = (&overlay, &self.overlay) {
            shows.push(o.visible_cells(ov));
        }
        let near = (!shows.is_empty()).then(|| LabelNear::of(self.cell_dims(), &shows));
        (labels, overlay, near)
    }

    /// The labels' optics for `tf` and settings `s`: when the renderer has labels and the mode
    /// composites.
    fn label_optics(
        &self,
        tf: &TransferFunction,
        s: &Settings,
        style: &LabelStyle,
    ) -> Option<LabelOptics> {
        self.label_optics_style(s)?;
        let map = self.labels.as_ref()?;
        let width = (self.range.1 - self.range.0).abs().max(1e-12) as f32;
        Some(LabelOptics::new(
            map,
            style,
            s.step as f32,
            tf.unit_distance as f32,
            width,
        ))
    }

    /// The label style a frame of settings `s` is prepared with (`None`: no labels).
    fn label_optics_style(&self, s: &Settings) -> Option<&LabelStyle> {
        (self.labels.is_some() && s.mode == Mode::Composite).then_some(&self.label_style)
    }
}
