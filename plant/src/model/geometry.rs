//! Plan geometry: which wall pieces two zones share, which are exterior, and where the windows
//! go on them.

use super::floorplan::{FloorPlan, MIN_LENGTH, Window, Zone};

/// A side of a zone rectangle, in drawing coordinates (+y is "north").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Facade {
    /// The y1 edge, facing +y.
    North,
    /// The x1 edge, facing +x.
    East,
    /// The y0 edge, facing -y.
    South,
    /// The x0 edge, facing -x.
    West,
}

impl Facade {
    /// All four, in a fixed order.
    pub const ALL: [Facade; 4] = [Facade::North, Facade::East, Facade::South, Facade::West];

    /// The lowercase key used in plan files.
    pub fn key(self) -> &'static str {
        match self {
            Facade::North => "north",
            Facade::East => "east",
            Facade::South => "south",
            Facade::West => "west",
        }
    }

    /// The facade facing the other way.
    pub fn opposite(self) -> Facade {
        match self {
            Facade::North => Facade::South,
            Facade::East => Facade::West,
            Facade::South => Facade::North,
            Facade::West => Facade::East,
        }
    }

    /// The edge of `z` on this side: (fixed coordinate, low end, high end).
    fn edge(self, z: &Zone) -> (f64, f64, f64) {
        match self {
            Facade::North => (z.y1, z.x0, z.x1),
            Facade::South => (z.y0, z.x0, z.x1),
            Facade::East => (z.x1, z.y0, z.y1),
            Facade::West => (z.x0, z.y0, z.y1),
        }
    }
}

/// A straight piece of one zone's wall: the `facade` edge of `zone` between `lo` and `hi`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallSegment {
    /// Index of the zone in the plan.
    pub zone: usize,
    /// Which side of the zone.
    pub facade: Facade,
    /// The edge's fixed coordinate: y for north/south, x for east/west, m.
    pub at: f64,
    /// Low end along the edge (x for north/south, y for east/west), m.
    pub lo: f64,
    /// High end along the edge, m.
    pub hi: f64,
}

impl WallSegment {
    /// Length, m.
    pub fn length(&self) -> f64 {
        self.hi - self.lo
    }

    /// End points (x, y) in the zone's counter-clockwise order seen from above, so that the
    /// zone lies to the left of start -> end and the wall faces right.
    pub fn ccw_points(&self) -> ([f64; 2], [f64; 2]) {
        let (a, l, h) = (self.at, self.lo, self.hi);
        match self.facade {
            Facade::South => ([l, a], [h, a]),
            Facade::East => ([a, l], [a, h]),
            Facade::North => ([h, a], [l, a]),
            Facade::West => ([a, h], [a, l]),
        }
    }
}

/// The same piece of wall seen from both of the zones that share it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SharedWall {
    /// The piece as a wall of the lower-indexed zone.
    pub a: WallSegment,
    /// The piece as a wall of the other zone (opposite facade).
    pub b: WallSegment,
}

/// How the zones of a plan meet each other and the outdoors.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Adjacency {
    /// Wall pieces shared by two zones.
    pub shared: Vec<SharedWall>,
    /// Wall pieces of one zone that face the outdoors.
    pub exterior: Vec<WallSegment>,
}

impl Adjacency {
    /// Exterior pieces of `zone` on `facade`, low end first.
    pub fn exterior_of(&self, zone: usize, facade: Facade) -> impl Iterator<Item = &WallSegment> {
        self.exterior
            .iter()
            .filter(move |s| s.zone == zone && s.facade == facade)
    }

    /// Pieces of `zone`'s wall on `facade` shared with another zone, as
    /// (piece on this zone, the other zone's index).
    pub fn shared_of(&self, zone: usize, facade: Facade) -> Vec<(WallSegment, usize)> {
        let mut out: Vec<_> = self
            .shared
            .iter()
            .filter_map(|w| {
                if w.a.zone == zone && w.a.facade == facade {
                    Some((w.a, w.b.zone))
                } else if w.b.zone == zone && w.b.facade == facade {
                    Some((w.b, w.a.zone))
                } else {
                    None
                }
            })
            .collect();
        out.sort_by(|p, q| p.0.lo.total_cmp(&q.0.lo));
        out
    }

    /// Indices of the zones sharing a wall with `zone`, ascending.
    pub fn neighbours(&self, zone: usize) -> Vec<usize> {
        let mut out: Vec<usize> = self
            .shared
            .iter()
            .filter_map(|w| match (w.a.zone == zone, w.b.zone == zone) {
                (true, _) => Some(w.b.zone),
                (_, true) => Some(w.a.zone),
                _ => None,
            })
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    }
}

/// Shared walls are 1-D overlaps of collinear, opposite edges; touching at a corner is not
/// adjacency. Whatever is left of each edge is exterior.
pub(crate) fn adjacency(zones: &[Zone]) -> Adjacency {
    let mut adj = Adjacency::default();
    for (i, zi) in zones.iter().enumerate() {
        for (j, zj) in zones.iter().enumerate().skip(i + 1) {
            for facade in Facade::ALL {
                let (at_i, lo_i, hi_i) = facade.edge(zi);
                let (at_j, lo_j, hi_j) = facade.opposite().edge(zj);
                let (lo, hi) = (lo_i.max(lo_j), hi_i.min(hi_j));
                if (at_i - at_j).abs() < MIN_LENGTH && hi - lo > MIN_LENGTH {
                    let a = WallSegment {
                        zone: i,
                        facade,
                        at: at_i,
                        lo,
                        hi,
                    };
                    let b = WallSegment {
                        zone: j,
                        facade: facade.opposite(),
                        at: at_j,
                        lo,
                        hi,
                    };
                    adj.shared.push(SharedWall { a, b });
                }
            }
        }
    }
    for (i, z) in zones.iter().enumerate() {
        for facade in Facade::ALL {
            let (at, lo, hi) = facade.edge(z);
            let mut taken: Vec<(f64, f64)> = adj
                .shared_of(i, facade)
                .iter()
                .map(|(s, _)| (s.lo, s.hi))
                .collect();
            taken.sort_by(|p, q| p.0.total_cmp(&q.0));
            let mut cursor = lo;
            for (t_lo, t_hi) in taken.into_iter().chain([(hi, hi)]) {
                if t_lo - cursor > MIN_LENGTH {
                    adj.exterior.push(WallSegment {
                        zone: i,
                        facade,
                        at,
                        lo: cursor,
                        hi: t_lo,
                    });
                }
                cursor = cursor.max(t_hi);
            }
        }
    }
    adj
}

/// A window placed on one wall segment: `offset` from the segment's counter-clockwise start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Strip {
    /// Distance from the segment's start point to the window's near edge, m.
    pub offset: f64,
    /// Window width, m.
    pub width: f64,
    /// Sill height above the floor, m.
    pub sill: f64,
    /// Head height above the floor, m.
    pub head: f64,
}

/// Sizes one centred window strip per exterior segment of a facade, strictly inside each wall.
/// Errors are (field suffix such as `.area`, message).
pub(crate) fn window_strips(
    plan: &FloorPlan,
    w: &Window,
    segments: &[&WallSegment],
    height: f64,
) -> Result<Vec<Strip>, (String, String)> {
    let sill = w.sill.unwrap_or(plan.window_sill);
    let head = w.head.unwrap_or(plan.window_head);
    let sill_key = if w.sill.is_some() {
        ".sill"
    } else {
        " (window_sill)"
    };
    let head_key = if w.head.is_some() {
        ".head"
    } else {
        " (window_head)"
    };
    if !(sill.is_finite() && sill >= MIN_LENGTH) {
        return Err((
            sill_key.into(),
            format!("sill height ({sill}) must be above the floor (> 0 m)"),
        ));
    }
    if !(head.is_finite() && head <= height - MIN_LENGTH) {
        return Err((
            head_key.into(),
            format!("head height ({head}) must be below the ceiling ({height} m)"),
        ));
    }
    if head - sill < MIN_LENGTH {
        return Err((
            head_key.into(),
            format!("head height ({head}) must be above the sill ({sill})"),
        ));
    }
    let total: f64 = segments.iter().map(|s| s.length()).sum();
    let (key, value, width_of): (&str, f64, Box<dyn Fn(f64) -> f64>) = match (w.fraction, w.area) {
        (Some(f), None) => {
            if !(f.is_finite() && f > 0.0 && f < 1.0) {
                return Err((
                    ".fraction".into(),
                    format!("({f}) must be strictly between 0 and 1"),
                ));
            }
            (
                ".fraction",
                f,
                Box::new(move |len| len * f * height / (head - sill)),
            )
        }
        (None, Some(a)) => {
            if !(a.is_finite() && a > 0.0) {
                return Err((
                    ".area".into(),
                    format!("({a}) must be a positive area in m²"),
                ));
            }
            (
                ".area",
                a,
                Box::new(move |len| a * len / total / (head - sill)),
            )
        }
        (Some(_), Some(_)) => {
            return Err(("".into(), "gives both fraction and area; keep one".into()));
        }
        (None, None) => {
            return Err((
                "".into(),
                "needs fraction (window-to-wall ratio) or area (m²)".into(),
            ));
        }
    };
    segments
        .iter()
        .map(|s| {
            let len = s.length();
            let width = width_of(len);
            let offset = (len - width) / 2.0;
            if offset < MIN_LENGTH {
                return Err((
                    key.into(),
                    format!(
                        "({value}) needs a {width:.3} m wide window between {sill} m and {head} m \
                         on a {len:.3} m wall; use less glazing or a taller window"
                    ),
                ));
            }
            Ok(Strip {
                offset,
                width,
                sill,
                head,
            })
        })
        .collect()
}
