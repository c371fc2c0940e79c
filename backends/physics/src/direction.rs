//! The eight push directions of the reference environment and the standard push.

use std::fmt;
use std::str::FromStr;

use nalgebra::{Point2, Point3, Vector2};

use crate::spec::Push;

/// Distance, in units of the direction vector, between the pushed object's
/// centre and the pusher's start in the reference push (`p_k − 0.15·d`).
pub const STANDARD_PUSH_OFFSET: f64 = 0.15;

/// Duration of the reference push, in seconds of simulated time.
pub const STANDARD_PUSH_DURATION: f64 = 0.4;

/// One of the eight push directions of the reference CLEVR-Robot environment.
///
/// The order (`E, N, W, S, NE, NW, SE, SW`) and the vectors are the reference's:
/// `(1,0), (0,1), (−1,0), (0,−1), (0.8,0.8), (−0.8,0.8), (0.8,−0.8), (−0.8,−0.8)`.
/// **The diagonals are not normalised**: their length is `0.8·√2 ≈ 1.131`, so a
/// diagonal push starts a little further back and travels a little further.
///
/// Frame: E = +x ("right"), W = −x ("left"), N = +y ("front" in the relation
/// frame of the language), S = −y ("behind").
///
/// ```
/// use hal_physics::Direction;
/// let d: Direction = "NE".parse().unwrap();
/// assert_eq!(d.index(), 4);
/// assert_eq!(d.vector(), nalgebra::Vector2::new(0.8, 0.8));
/// assert_eq!(d.to_string(), "NE");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Direction {
    /// +x, `(1, 0)`.
    E,
    /// +y, `(0, 1)`.
    N,
    /// −x, `(−1, 0)`.
    W,
    /// −y, `(0, −1)`.
    S,
    /// `(0.8, 0.8)`.
    NE,
    /// `(−0.8, 0.8)`.
    NW,
    /// `(0.8, −0.8)`.
    SE,
    /// `(−0.8, −0.8)`.
    SW,
}

impl Direction {
    /// All eight directions in the reference order (index = action index).
    pub const ALL: [Direction; 8] = [
        Direction::E,
        Direction::N,
        Direction::W,
        Direction::S,
        Direction::NE,
        Direction::NW,
        Direction::SE,
        Direction::SW,
    ];

    /// Position of this direction in [`Direction::ALL`] (the reference action index).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The direction with reference index `i`, or `None` if `i >= 8`.
    pub fn from_index(i: usize) -> Option<Direction> {
        Self::ALL.get(i).copied()
    }

    /// The reference direction vector (diagonals have components ±0.8, not normalised).
    pub fn vector(self) -> Vector2<f64> {
        let (x, y) = match self {
            Direction::E => (1.0, 0.0),
            Direction::N => (0.0, 1.0),
            Direction::W => (-1.0, 0.0),
            Direction::S => (0.0, -1.0),
            Direction::NE => (0.8, 0.8),
            Direction::NW => (-0.8, 0.8),
            Direction::SE => (0.8, -0.8),
            Direction::SW => (-0.8, -0.8),
        };
        Vector2::new(x, y)
    }

    /// The abbreviation, e.g. `"NE"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::E => "E",
            Direction::N => "N",
            Direction::W => "W",
            Direction::S => "S",
            Direction::NE => "NE",
            Direction::NW => "NW",
            Direction::SE => "SE",
            Direction::SW => "SW",
        }
    }
}

impl From<Direction> for Vector2<f64> {
    fn from(d: Direction) -> Self {
        d.vector()
    }
}

impl fmt::Display for Direction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Error returned when a string names no [`Direction`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown direction {0:?}: expected one of E, N, W, S, NE, NW, SE, SW (or east, north-east, …)")]
pub struct ParseDirectionError(pub String);

impl FromStr for Direction {
    type Err = ParseDirectionError;

    /// Accepts the abbreviations (`"NE"`, case-insensitive) and the full names
    /// (`"east"`, `"north-east"`, `"northeast"`, `"north_east"`).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let norm: String =
            s.trim().chars().filter(|c| !matches!(c, '-' | '_' | ' ')).flat_map(char::to_lowercase).collect();
        Ok(match norm.as_str() {
            "e" | "east" => Direction::E,
            "n" | "north" => Direction::N,
            "w" | "west" => Direction::W,
            "s" | "south" => Direction::S,
            "ne" | "northeast" => Direction::NE,
            "nw" | "northwest" => Direction::NW,
            "se" | "southeast" => Direction::SE,
            "sw" | "southwest" => Direction::SW,
            _ => return Err(ParseDirectionError(s.to_owned())),
        })
    }
}

/// The reference ("perfect") push of the object centred at `object_center`
/// along `direction`: the pusher starts at `p_k − 0.15·d` and is driven along
/// `d` for 0.4 s. `direction` is used as given (not normalised), so passing a
/// [`Direction`] reproduces the reference exactly.
///
/// ```
/// use hal_physics::{standard_push, Direction};
/// use nalgebra::Point3;
/// let p = standard_push(Point3::new(0.1, 0.2, 0.13), Direction::E);
/// assert!((p.start.x - (-0.05)).abs() < 1e-12 && p.start.y == 0.2);
/// assert_eq!(p.duration, 0.4);
/// ```
pub fn standard_push(object_center: Point3<f64>, direction: impl Into<Vector2<f64>>) -> Push {
    let d = direction.into();
    let c = Point2::new(object_center.x, object_center.y);
    Push { start: c - STANDARD_PUSH_OFFSET * d, direction: d, duration: STANDARD_PUSH_DURATION }
}
