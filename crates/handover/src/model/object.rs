//! The grasped object: a rigid convex polygon, its centre of mass at the origin of its frame {O}.
//!
//! The paper's object is the default: a rectangle of width l between two parallel faces and
//! height h_o, the 4-vertex polygon
//!
//! ```text
//!              y_O ^
//!     v2           |           v1
//!     +------------+-----------+   ^
//!     |          edge 1        |   |
//!     | edge 2     +----> x_O  | edge 0     height h_o
//!     |          {O}           |   |
//!     +------------------------+   v
//!     v3         edge 3        v0
//!     <-------- width l ------->
//! ```
//!
//! Vertices are counter-clockwise; edge k runs from vertex k to vertex k + 1 (mod n), so its
//! outward normal is its direction turned by −90°. A fingertip touches one *feature* at a time:
//! an edge (its contact point inside the edge) or a vertex (docs/model.md, "Object shapes").

use nalgebra::Vector2;

/// Which of the box's two parallel faces a finger touches by default.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Face {
    /// The face at X = −l/2 of the object frame (fingers 1 and 3): edge 2 of the box.
    Left,
    /// The face at X = +l/2 of the object frame (fingers 2 and 4): edge 0 of the box.
    Right,
}

impl Face {
    /// Inward normal in the object frame: +x_O on the left face, −x_O on the right.
    pub fn normal_in_object(self) -> Vector2<f64> {
        match self {
            Face::Left => Vector2::new(1.0, 0.0),
            Face::Right => Vector2::new(-1.0, 0.0),
        }
    }

    /// X coordinate of the face in the object frame, ∓ l/2 [m].
    pub fn x_in_object(self, width: f64) -> f64 {
        match self {
            Face::Left => -0.5 * width,
            Face::Right => 0.5 * width,
        }
    }
}

/// The part of the object's outline a fingertip touches (or, separated, is nearest to).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feature {
    /// Edge k, from vertex k to vertex k + 1.
    Edge(usize),
    /// Vertex k.
    Vertex(usize),
}

impl Default for Feature {
    fn default() -> Self {
        Feature::Edge(0)
    }
}

impl Feature {
    /// The feature in words, as in event logs: `edge 2`, `vertex 3` (indices of
    /// `object.vertices`, from 0).
    pub fn name(self) -> String {
        match self {
            Feature::Edge(k) => format!("edge {k}"),
            Feature::Vertex(k) => format!("vertex {k}"),
        }
    }
}

/// Largest number of vertices of an object.
pub const MAX_VERTICES: usize = 16;

/// A convex polygon, counter-clockwise, with its edges' directions, lengths and outward normals
/// precomputed (fixed-size storage: the model stays `Copy` and evaluations never allocate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Polygon {
    count: usize,
    vertices: [Vector2<f64>; MAX_VERTICES],
    directions: [Vector2<f64>; MAX_VERTICES],
    lengths: [f64; MAX_VERTICES],
    normals: [Vector2<f64>; MAX_VERTICES],
    offsets: [f64; MAX_VERTICES],
}

/// Why a list of vertices is not an object's outline.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolygonError {
    /// Fewer than three or more than [`MAX_VERTICES`] vertices.
    #[error("{0} vertices: expected 3 to {MAX_VERTICES}")]
    Count(usize),
    /// A coordinate is not finite.
    #[error("vertex {0} is not finite")]
    NotFinite(usize),
    /// Two consecutive vertices coincide.
    #[error("vertices {0} and {1} coincide")]
    Repeated(usize, usize),
    /// The polygon is not convex (or three consecutive vertices are collinear).
    #[error("not convex at vertex {0} (every turn must go the same way, none straight)")]
    NotConvex(usize),
    /// The origin (the centre of mass) is not strictly inside.
    #[error("the origin (the centre of mass) is not strictly inside: {0} m from edge {1}")]
    OriginOutside(f64, usize),
}

#[inline]
fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

impl Polygon {
    /// The box of width l and height h_o: vertices (l/2, −h/2), (l/2, h/2), (−l/2, h/2),
    /// (−l/2, −h/2); edge 0 is the right face, edge 2 the left.
    pub fn rectangle(width: f64, height: f64) -> Self {
        let (a, b) = (0.5 * width, 0.5 * height);
        Self::build(&[[a, -b], [a, b], [-a, b], [-a, -b]])
    }

    /// The polygon with `vertices` (body frame, [m]) after checking that they are 3 to
    /// [`MAX_VERTICES`] finite points of a strictly convex polygon with the origin strictly
    /// inside; clockwise vertices are reversed (vertex 0 kept first).
    pub fn new(vertices: &[[f64; 2]]) -> Result<Self, PolygonError> {
        let n = vertices.len();
        if !(3..=MAX_VERTICES).contains(&n) {
            return Err(PolygonError::Count(n));
        }
        if let Some(k) = vertices
            .iter()
            .position(|v| !(v[0].is_finite() && v[1].is_finite()))
        {
            return Err(PolygonError::NotFinite(k));
        }
        let p = |k: usize| Vector2::new(vertices[k % n][0], vertices[k % n][1]);
        for k in 0..n {
            if p(k) == p(k + 1) {
                return Err(PolygonError::Repeated(k, (k + 1) % n));
            }
        }
        let turn = |k: usize| cross(&(p(k) - p(k + n - 1)), &(p(k + 1) - p(k)));
        let sign = turn(0).signum();
        for k in 0..n {
            if turn(k) * sign <= 0.0 {
                return Err(PolygonError::NotConvex(k));
            }
        }
        // Turning the same way at every vertex and winding once: the edges' directions must
        // go round exactly once (a star polygon turns the same way but winds more).
        let winding: f64 = (0..n)
            .map(|k| {
                let (a, b) = (p(k) - p(k + n - 1), p(k + 1) - p(k));
                cross(&a, &b).atan2(a.dot(&b))
            })
            .sum();
        if (winding.abs() - std::f64::consts::TAU).abs() > 1e-6 {
            return Err(PolygonError::NotConvex(0));
        }
        let ordered: Vec<[f64; 2]> = if sign > 0.0 {
            vertices.to_vec()
        } else {
            std::iter::once(vertices[0])
                .chain(vertices[1..].iter().rev().copied())
                .collect()
        };
        let polygon = Self::build(&ordered);
        for k in 0..n {
            if polygon.offsets[k] <= 0.0 {
                return Err(PolygonError::OriginOutside(polygon.offsets[k], k));
            }
        }
        Ok(polygon)
    }

    fn build(vertices: &[[f64; 2]]) -> Self {
        let n = vertices.len();
        let mut p = Polygon {
            count: n,
            vertices: [Vector2::zeros(); MAX_VERTICES],
            directions: [Vector2::zeros(); MAX_VERTICES],
            lengths: [0.0; MAX_VERTICES],
            normals: [Vector2::zeros(); MAX_VERTICES],
            offsets: [0.0; MAX_VERTICES],
        };
        for (k, v) in vertices.iter().enumerate() {
            p.vertices[k] = Vector2::new(v[0], v[1]);
        }
        for k in 0..n {
            let d = p.vertices[(k + 1) % n] - p.vertices[k];
            let length = d.norm();
            // √(d²) = |d| exactly: an axis-aligned edge's direction is exactly ±x or ±y.
            let dir = d / length;
            p.directions[k] = dir;
            p.lengths[k] = length;
            p.normals[k] = Vector2::new(dir.y, -dir.x);
            p.offsets[k] = p.normals[k].dot(&p.vertices[k]);
        }
        p
    }

    /// Number of vertices (= number of edges).
    pub fn len(&self) -> usize {
        self.count
    }

    /// Always false: a polygon has at least three vertices.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Vertex k in the body frame [m].
    pub fn vertex(&self, k: usize) -> Vector2<f64> {
        self.vertices[k]
    }

    /// The vertices, counter-clockwise [m].
    pub fn vertices(&self) -> &[Vector2<f64>] {
        &self.vertices[..self.count]
    }

    /// Unit direction of edge k, from vertex k to vertex k + 1.
    pub fn direction(&self, k: usize) -> Vector2<f64> {
        self.directions[k]
    }

    /// Length of edge k [m].
    pub fn length(&self, k: usize) -> f64 {
        self.lengths[k]
    }

    /// Outward unit normal of edge k (its direction turned by −90°).
    pub fn normal(&self, k: usize) -> Vector2<f64> {
        self.normals[k]
    }

    /// Distance of edge k's line from the origin, n_kᵀ v_k > 0 [m].
    pub fn offset(&self, k: usize) -> f64 {
        self.offsets[k]
    }

    /// The edge before vertex k (ending at it).
    pub fn previous_edge(&self, k: usize) -> usize {
        (k + self.count - 1) % self.count
    }

    /// The vertex after edge k (its end).
    pub fn next_vertex(&self, k: usize) -> usize {
        (k + 1) % self.count
    }

    /// The feature nearest a point `p` of the body frame and the signed distance to it [m]:
    /// outside the polygon its distance, inside minus the distance to the nearest edge's line.
    pub fn nearest(&self, p: &Vector2<f64>) -> (Feature, f64) {
        let mut deepest = (0, f64::NEG_INFINITY);
        let mut best = (Feature::Edge(0), f64::INFINITY);
        for k in 0..self.count {
            let rel = p - self.vertices[k];
            let a = self.normals[k].dot(&rel);
            if a > deepest.1 {
                deepest = (k, a);
            }
            let s = self.directions[k].dot(&rel);
            let (feature, d2) = if s <= 0.0 {
                (Feature::Vertex(k), rel.norm_squared())
            } else if s >= self.lengths[k] {
                let next = self.next_vertex(k);
                (
                    Feature::Vertex(next),
                    (p - self.vertices[next]).norm_squared(),
                )
            } else {
                (Feature::Edge(k), a * a)
            };
            if d2 < best.1 {
                best = (feature, d2);
            }
        }
        if deepest.1 <= 0.0 {
            // Inside (or on) the outline: the nearest edge's line.
            return (Feature::Edge(deepest.0), deepest.1);
        }
        // Outside: an edge whose projection is interior and whose side the point is on.
        match best.0 {
            Feature::Edge(k) => (
                Feature::Edge(k),
                self.normals[k].dot(&(p - self.vertices[k])),
            ),
            f => (f, best.1.sqrt()),
        }
    }

    /// Signed distance of a point of the body frame from the outline [m] (negative inside).
    pub fn distance(&self, p: &Vector2<f64>) -> f64 {
        self.nearest(p).1
    }

    /// The edge whose outward normal is nearest `direction` (the edge facing that way).
    pub fn edge_facing(&self, direction: Vector2<f64>) -> usize {
        (0..self.count)
            .max_by(|&a, &b| {
                self.normals[a]
                    .dot(&direction)
                    .total_cmp(&self.normals[b].dot(&direction))
            })
            .unwrap_or(0)
    }

    /// Area [m²].
    pub fn area(&self) -> f64 {
        0.5 * (0..self.count)
            .map(|k| cross(&self.vertices[k], &self.vertices[self.next_vertex(k)]))
            .sum::<f64>()
    }

    /// Centroid of the uniform polygon [m].
    pub fn centroid(&self) -> Vector2<f64> {
        let mut c = Vector2::zeros();
        for k in 0..self.count {
            let (a, b) = (self.vertices[k], self.vertices[self.next_vertex(k)]);
            c += (a + b) * cross(&a, &b);
        }
        c / (6.0 * self.area())
    }

    /// Moment of inertia about the origin of a uniform polygon of mass `mass` [kg·m²].
    pub fn uniform_inertia(&self, mass: f64) -> f64 {
        let mut j = 0.0;
        for k in 0..self.count {
            let (a, b) = (self.vertices[k], self.vertices[self.next_vertex(k)]);
            j += cross(&a, &b) * (a.dot(&a) + a.dot(&b) + b.dot(&b));
        }
        mass * j / (12.0 * self.area())
    }

    /// Extent along x and y of the body frame (width, height) [m].
    pub fn extent(&self) -> (f64, f64) {
        let (mut lo, mut hi) = (
            Vector2::repeat(f64::INFINITY),
            Vector2::repeat(f64::NEG_INFINITY),
        );
        for v in self.vertices() {
            lo = lo.inf(v);
            hi = hi.sup(v);
        }
        (hi.x - lo.x, hi.y - lo.y)
    }
}

/// Physical parameters of the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectParams {
    /// Width l between the two parallel faces of the box [m] (of a polygon: its extent along
    /// x_O).
    pub width: f64,
    /// Height h_o of the box's faces [m] (of a polygon: its extent along y_O).
    pub height: f64,
    /// Mass m_o [kg].
    pub mass: f64,
    /// Moment of inertia I_o about the centre of mass, about z [kg·m²].
    pub inertia: f64,
    /// The outline in the body frame (the box of `width` × `height` by default).
    pub shape: Polygon,
}

impl ObjectParams {
    /// The box of width l and height h_o with mass m_o and inertia I_o.
    pub fn rectangle(width: f64, height: f64, mass: f64, inertia: f64) -> Self {
        ObjectParams {
            width,
            height,
            mass,
            inertia,
            shape: Polygon::rectangle(width, height),
        }
    }
}
