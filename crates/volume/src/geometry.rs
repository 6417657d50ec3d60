//! Where the voxels sit in the world: dimensions, spacing, origin, direction.

use crate::Error;

/// The placement of a voxel grid in world (patient) space.
///
/// World coordinates follow the DICOM/ITK convention (LPS: +x to the patient's left, +y posterior,
/// +z superior); readers of RAS formats (NIfTI, NRRD with a RAS space) convert. A voxel index
/// `(i, j, k)` maps to `origin + direction · (spacing ⊙ (i, j, k))`: the columns of `direction` are
/// the unit vectors of the grid axes.
#[derive(Clone, Debug, PartialEq)]
pub struct Geometry {
    /// Number of voxels along x, y, z (x fastest in memory).
    pub dims: [usize; 3],
    /// Distance between voxel centres along each axis, in world units (usually mm).
    pub spacing: [f64; 3],
    /// World position of the centre of voxel (0, 0, 0).
    pub origin: [f64; 3],
    /// Row-major 3x3 matrix whose columns are the unit directions of the i, j, k axes.
    pub direction: [[f64; 3]; 3],
}

/// The identity direction matrix.
pub const IDENTITY: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

impl Geometry {
    /// The smallest voxel spacing (the unit of sample steps).
    pub fn min_spacing(&self) -> f64 {
        self.spacing.iter().cloned().fold(f64::INFINITY, f64::min)
    }

    /// A grid with the given dims and spacing, at the origin, axis-aligned.
    pub fn new(dims: [usize; 3], spacing: [f64; 3]) -> Geometry {
        Geometry {
            dims,
            spacing,
            origin: [0.0; 3],
            direction: IDENTITY,
        }
    }

    /// Number of voxels, or `None` if the product overflows.
    pub fn voxel_count(&self) -> Option<usize> {
        self.dims
            .iter()
            .try_fold(1usize, |acc, &d| acc.checked_mul(d))
    }

    /// Checks that dims are non-zero, spacing positive and finite, origin finite and the
    /// direction matrix finite and non-singular.
    pub fn validate(&self) -> Result<(), Error> {
        if self.dims.contains(&0) {
            return Err(Error::Geometry(format!(
                "dimensions {:?} contain a zero",
                self.dims
            )));
        }
        if self.voxel_count().is_none() {
            return Err(Error::Geometry(format!(
                "dimensions {:?} overflow the address space",
                self.dims
            )));
        }
        for (a, s) in self.spacing.iter().enumerate() {
            if !(s.is_finite() && *s > 0.0) {
                return Err(Error::Geometry(format!(
                    "spacing along axis {a} is {s}; it must be positive and finite"
                )));
            }
        }
        if self.origin.iter().any(|o| !o.is_finite()) {
            return Err(Error::Geometry(format!(
                "origin {:?} is not finite",
                self.origin
            )));
        }
        let d = &self.direction;
        if d.iter().flatten().any(|x| !x.is_finite()) {
            return Err(Error::Geometry("direction matrix is not finite".into()));
        }
        let det = d[0][0] * (d[1][1] * d[2][2] - d[1][2] * d[2][1])
            - d[0][1] * (d[1][0] * d[2][2] - d[1][2] * d[2][0])
            + d[0][2] * (d[1][0] * d[2][1] - d[1][1] * d[2][0]);
        if det.abs() < 1e-6 {
            return Err(Error::Geometry(format!(
                "direction matrix {d:?} is singular"
            )));
        }
        Ok(())
    }

    /// World position of the centre of voxel `(i, j, k)` (fractional indices allowed).
    pub fn index_to_world(&self, ijk: [f64; 3]) -> [f64; 3] {
        let s = [
            ijk[0] * self.spacing[0],
            ijk[1] * self.spacing[1],
            ijk[2] * self.spacing[2],
        ];
        let d = &self.direction;
        [
            self.origin[0] + d[0][0] * s[0] + d[0][1] * s[1] + d[0][2] * s[2],
            self.origin[1] + d[1][0] * s[0] + d[1][1] * s[1] + d[1][2] * s[2],
            self.origin[2] + d[2][0] * s[0] + d[2][1] * s[1] + d[2][2] * s[2],
        ]
    }

    /// The 4x4 row-major affine that maps homogeneous voxel indices to world coordinates.
    pub fn affine(&self) -> [[f64; 4]; 4] {
        let mut m = [[0.0; 4]; 4];
        for (r, row) in m.iter_mut().take(3).enumerate() {
            for (c, cell) in row.iter_mut().take(3).enumerate() {
                *cell = self.direction[r][c] * self.spacing[c];
            }
            row[3] = self.origin[r];
        }
        m[3][3] = 1.0;
        m
    }

    /// Physical extent of the grid (distance between the first and last voxel centres) per axis.
    pub fn extent(&self) -> [f64; 3] {
        [0, 1, 2].map(|a| (self.dims[a].saturating_sub(1)) as f64 * self.spacing[a])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn affine_matches_index_to_world() {
        let g = Geometry {
            dims: [4, 5, 6],
            spacing: [0.5, 1.5, 2.0],
            origin: [10.0, -3.0, 7.0],
            direction: [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
        };
        g.validate().unwrap();
        let a = g.affine();
        let p = [1.0, 2.0, 3.0];
        let w = g.index_to_world(p);
        for r in 0..3 {
            let v = a[r][0] * p[0] + a[r][1] * p[1] + a[r][2] * p[2] + a[r][3];
            assert!((v - w[r]).abs() < 1e-12);
        }
        assert_eq!(w, [10.0 - 3.0, -3.0 + 0.5, 7.0 + 6.0]);
    }

    #[test]
    fn rejects_bad_geometry() {
        assert!(Geometry::new([0, 1, 1], [1.0; 3]).validate().is_err());
        assert!(
            Geometry::new([1, 1, 1], [1.0, 0.0, 1.0])
                .validate()
                .is_err()
        );
        assert!(
            Geometry::new([1, 1, 1], [1.0, -2.0, 1.0])
                .validate()
                .is_err()
        );
        assert!(
            Geometry::new([1, 1, 1], [1.0, f64::NAN, 1.0])
                .validate()
                .is_err()
        );
        let mut g = Geometry::new([2, 2, 2], [1.0; 3]);
        g.direction = [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(g.validate().is_err());
        assert!(
            Geometry::new([usize::MAX, 2, 2], [1.0; 3])
                .validate()
                .is_err()
        );
    }
}
