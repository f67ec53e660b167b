//! The gap's fields for viewing (ParaView): pressure, film (rigid and deformed), each body's
//! deformation, contact stress and cavitation per fluid cell, on the bore surface in 3D, as
//! VTK XML unstructured grids of quadrilaterals (`.vtu`, which ParaView, VTK and meshio read)
//! with a `.pvd` collection that makes them a time series.
//!
//! Coordinates: `z` along the bore axis from the block's top face into the block (the
//! kinematics' `zeta`), `x` radially outward from the shaft (the piston frame's `x_K`), `y`
//! in the direction of rotation; the surface at the piston radius. The grid's corner points
//! close the circumference with a repeated seam column.

use crate::grid::GapGrid;
use std::path::{Path, PathBuf};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, UnstructuredGridPiece, Version,
    VertexNumbers, Vtk,
};

/// One instant's fields, per fluid cell (`k = j * n_circ + i`).
#[derive(Debug, Clone, PartialEq)]
pub struct GapFields {
    pub grid: GapGrid,
    /// Axial position of the gap's DC end, m from the block top face.
    pub zeta_dc: f64,
    pub time: f64,
    /// Shaft angle, rad (unwrapped).
    pub shaft_angle: f64,
    /// Named cell fields, SI units (names carry the unit).
    pub cells: Vec<(&'static str, Vec<f64>)>,
}

impl GapFields {
    /// The field of a name.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.cells
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| &v[..])
    }

    /// The corner points of the cells, `x, y, z` per point, `(n_circ + 1) × (n_axial + 1)`
    /// points with `i` fastest.
    pub fn points(&self) -> Vec<f64> {
        let g = &self.grid;
        let mut pts = Vec::with_capacity(3 * (g.n_circ + 1) * (g.n_axial + 1));
        for j in 0..=g.n_axial {
            let zeta = self.zeta_dc - g.y_face(j);
            for i in 0..=g.n_circ {
                let theta = i as f64 * g.dtheta();
                pts.extend([g.radius * theta.cos(), g.radius * theta.sin(), zeta]);
            }
        }
        pts
    }

    /// The quadrilateral of each cell: its four corner points in order around it.
    pub fn quads(&self) -> Vec<[u64; 4]> {
        let g = &self.grid;
        let row = (g.n_circ + 1) as u64;
        (0..g.n_axial as u64)
            .flat_map(|j| {
                (0..g.n_circ as u64).map(move |i| {
                    let p = j * row + i;
                    [p, p + row, p + row + 1, p + 1]
                })
            })
            .collect()
    }

    /// Writes the fields as a VTK XML unstructured grid (`.vtu`).
    pub fn write_vtu(&self, path: &Path) -> Result<(), String> {
        let quads = self.quads();
        let cell = self
            .cells
            .iter()
            .map(|(name, values)| Attribute::scalars(*name, 1).with_data(values.clone()))
            .collect();
        let vtk = Vtk {
            version: Version::new(),
            title: format!("PistonGap fields at t = {} s", self.time),
            byte_order: ByteOrder::LittleEndian,
            file_path: None,
            data: DataSet::inline(UnstructuredGridPiece {
                points: self.points().into(),
                cells: Cells {
                    cell_verts: VertexNumbers::XML {
                        offsets: (1..=quads.len() as u64).map(|c| 4 * c).collect(),
                        connectivity: quads.into_iter().flatten().collect(),
                    },
                    types: vec![CellType::Quad; self.grid.len()],
                },
                data: Attributes {
                    point: Vec::new(),
                    cell,
                },
            }),
        };
        vtk.export(path)
            .map_err(|e| format!("writing {}: {e}", path.display()))
    }
}

/// A time series of field files in one folder: `fields_NNNNN.vtu` and `fields.pvd`, the
/// collection ParaView opens.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldSeries {
    folder: PathBuf,
    written: Vec<(f64, String)>,
}

impl FieldSeries {
    pub fn new(folder: impl Into<PathBuf>) -> Self {
        Self {
            folder: folder.into(),
            written: Vec::new(),
        }
    }

    pub fn folder(&self) -> &Path {
        &self.folder
    }

    /// Files written so far, with their times.
    pub fn written(&self) -> &[(f64, String)] {
        &self.written
    }

    /// Writes one instant and rewrites the collection.
    pub fn write(&mut self, fields: &GapFields) -> Result<PathBuf, String> {
        std::fs::create_dir_all(&self.folder)
            .map_err(|e| format!("field folder {}: {e}", self.folder.display()))?;
        let name = format!("fields_{:05}.vtu", self.written.len());
        let path = self.folder.join(&name);
        fields.write_vtu(&path)?;
        self.written.push((fields.time, name));
        let mut pvd = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, file) in &self.written {
            pvd.push_str(&format!(
                "    <DataSet timestep=\"{t:e}\" group=\"\" part=\"0\" file=\"{file}\"/>\n"
            ));
        }
        pvd.push_str("  </Collection>\n</VTKFile>\n");
        let pvd_path = self.folder.join("fields.pvd");
        std::fs::write(&pvd_path, pvd)
            .map_err(|e| format!("writing {}: {e}", pvd_path.display()))?;
        Ok(path)
    }
}
