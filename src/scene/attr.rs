//! Object attributes: the closed vocabularies of CLEVR v1.0 as enums.
//!
//! Every attribute is an enum with a canonical lowercase name (`Display`,
//! `FromStr`). Synonyms ("ball" for sphere, "matte" for rubber) are not known
//! here: they live in the lexicon of a family file (see [`crate::lang::Lexicon`]).
//!
//! ```
//! use hal::scene::{Color, Shape};
//! assert_eq!("cyan".parse::<Color>().unwrap(), Color::Cyan);
//! assert_eq!(Shape::Cylinder.to_string(), "cylinder");
//! ```

use std::fmt;
use std::str::FromStr;

/// Error for a name that is not one of an attribute's values.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {kind} `{word}`{}", suggestion_suffix(.suggestion))]
pub struct UnknownValue {
    /// Which vocabulary was searched ("color", "shape", …).
    pub kind: &'static str,
    /// The offending word.
    pub word: String,
    /// The nearest known value, when one is close.
    pub suggestion: Option<&'static str>,
}

fn suggestion_suffix(s: &Option<&'static str>) -> String {
    match s {
        Some(s) => format!(" (did you mean `{s}`?)"),
        None => String::new(),
    }
}

/// The known value nearest to `word` (normalised Levenshtein), if close enough.
pub(crate) fn nearest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let mut best: Option<(f64, &str)> = None;
    for c in candidates {
        let d = strsim::normalized_levenshtein(word, c);
        if d > best.map_or(0.0, |b| b.0) {
            best = Some((d, c));
        }
    }
    best.filter(|(d, _)| *d >= 0.5).map(|(_, c)| c)
}

macro_rules! attribute_enum {
    ($(#[$meta:meta])* $name:ident, $kind:literal, { $($(#[$vmeta:meta])* $variant:ident => $text:literal),+ $(,)? }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum $name {
            $($(#[$vmeta])* $variant),+
        }

        impl $name {
            /// Every value, in canonical order (the order of [`Self::index`]).
            pub const ALL: &'static [$name] = &[$($name::$variant),+];
            /// The name of this attribute kind, as used in messages and programs.
            pub const KIND: &'static str = $kind;

            /// Canonical lowercase name.
            pub fn name(self) -> &'static str {
                match self { $($name::$variant => $text),+ }
            }

            /// Position in [`Self::ALL`].
            pub fn index(self) -> usize {
                self as usize
            }

            /// The value at position `i` of [`Self::ALL`].
            pub fn from_index(i: usize) -> Option<Self> {
                Self::ALL.get(i).copied()
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }

        impl FromStr for $name {
            type Err = UnknownValue;
            fn from_str(s: &str) -> Result<Self, UnknownValue> {
                let lower = s.to_ascii_lowercase();
                Self::ALL.iter().copied().find(|v| v.name() == lower).ok_or_else(|| UnknownValue {
                    kind: $kind,
                    word: s.to_string(),
                    suggestion: nearest(&lower, Self::ALL.iter().map(|v| v.name())),
                })
            }
        }

        impl serde::Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.name())
            }
        }

        impl<'de> serde::Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let s = <std::borrow::Cow<'de, str>>::deserialize(d)?;
                s.parse().map_err(serde::de::Error::custom)
            }
        }
    };
}

attribute_enum!(
    /// Object colour (CLEVR v1.0's eight).
    Color, "color", {
        /// gray
        Gray => "gray",
        /// red
        Red => "red",
        /// blue
        Blue => "blue",
        /// green
        Green => "green",
        /// brown
        Brown => "brown",
        /// purple
        Purple => "purple",
        /// cyan
        Cyan => "cyan",
        /// yellow
        Yellow => "yellow",
    }
);

attribute_enum!(
    /// Object shape.
    Shape, "shape", {
        /// cube ("block")
        Cube => "cube",
        /// sphere ("ball")
        Sphere => "sphere",
        /// cylinder
        Cylinder => "cylinder",
    }
);

attribute_enum!(
    /// Object size.
    Size, "size", {
        /// small ("tiny")
        Small => "small",
        /// large ("big")
        Large => "large",
    }
);

attribute_enum!(
    /// Object material.
    Material, "material", {
        /// rubber ("matte")
        Rubber => "rubber",
        /// metal ("metallic", "shiny")
        Metal => "metal",
    }
);

attribute_enum!(
    /// A spatial relation between two objects, in the table frame:
    /// left = −x, right = +x, behind = −y, front = +y.
    Relation, "relation", {
        /// −x
        Left => "left",
        /// +x
        Right => "right",
        /// −y
        Behind => "behind",
        /// +y
        Front => "front",
    }
);

impl Relation {
    /// The converse relation: j is `r` of i ⇔ i is `r.converse()` of j.
    pub fn converse(self) -> Relation {
        match self {
            Relation::Left => Relation::Right,
            Relation::Right => Relation::Left,
            Relation::Behind => Relation::Front,
            Relation::Front => Relation::Behind,
        }
    }
}

attribute_enum!(
    /// An attribute kind (what `query_*`, `same_*` and `equal_*` range over).
    /// Canonical order follows CLEVR's filter order: size, color, material, shape.
    Attribute, "attribute", {
        /// size
        Size => "size",
        /// color
        Color => "color",
        /// material
        Material => "material",
        /// shape
        Shape => "shape",
    }
);

/// One value of one attribute: what `filter_*` keeps and `query_*` returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum AttrValue {
    /// a size
    Size(Size),
    /// a colour
    Color(Color),
    /// a material
    Material(Material),
    /// a shape
    Shape(Shape),
}

impl AttrValue {
    /// Which attribute this value belongs to.
    pub fn attribute(self) -> Attribute {
        match self {
            AttrValue::Size(_) => Attribute::Size,
            AttrValue::Color(_) => Attribute::Color,
            AttrValue::Material(_) => Attribute::Material,
            AttrValue::Shape(_) => Attribute::Shape,
        }
    }

    /// Index of the value inside its attribute's enum.
    pub fn value_index(self) -> usize {
        match self {
            AttrValue::Size(v) => v.index(),
            AttrValue::Color(v) => v.index(),
            AttrValue::Material(v) => v.index(),
            AttrValue::Shape(v) => v.index(),
        }
    }

    /// Canonical lowercase name of the value.
    pub fn name(self) -> &'static str {
        match self {
            AttrValue::Size(v) => v.name(),
            AttrValue::Color(v) => v.name(),
            AttrValue::Material(v) => v.name(),
            AttrValue::Shape(v) => v.name(),
        }
    }

    /// The value `i` of attribute `a`, if it exists.
    pub fn from_parts(a: Attribute, i: usize) -> Option<AttrValue> {
        Some(match a {
            Attribute::Size => AttrValue::Size(Size::from_index(i)?),
            Attribute::Color => AttrValue::Color(Color::from_index(i)?),
            Attribute::Material => AttrValue::Material(Material::from_index(i)?),
            Attribute::Shape => AttrValue::Shape(Shape::from_index(i)?),
        })
    }

    /// Parse a canonical value name of attribute `a`.
    pub fn parse_in(a: Attribute, s: &str) -> Result<AttrValue, UnknownValue> {
        Ok(match a {
            Attribute::Size => AttrValue::Size(s.parse()?),
            Attribute::Color => AttrValue::Color(s.parse()?),
            Attribute::Material => AttrValue::Material(s.parse()?),
            Attribute::Shape => AttrValue::Shape(s.parse()?),
        })
    }

    /// Every value of every attribute.
    pub fn all() -> impl Iterator<Item = AttrValue> {
        Attribute::ALL
            .iter()
            .flat_map(|&a| (0..a.cardinality()).map(move |i| AttrValue::from_parts(a, i).expect("in range")))
    }
}

impl Attribute {
    /// Number of values of this attribute.
    pub fn cardinality(self) -> usize {
        match self {
            Attribute::Size => Size::ALL.len(),
            Attribute::Color => Color::ALL.len(),
            Attribute::Material => Material::ALL.len(),
            Attribute::Shape => Shape::ALL.len(),
        }
    }
}

impl fmt::Display for AttrValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl serde::Serialize for AttrValue {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_names() {
        for v in AttrValue::all() {
            assert_eq!(AttrValue::parse_in(v.attribute(), v.name()).unwrap(), v);
            assert_eq!(AttrValue::from_parts(v.attribute(), v.value_index()), Some(v));
        }
        assert_eq!(AttrValue::all().count(), 8 + 3 + 2 + 2);
    }

    #[test]
    fn unknown_value_suggests() {
        let e = "reed".parse::<Color>().unwrap_err();
        assert_eq!(e.to_string(), "unknown color `reed` (did you mean `red`?)");
    }

    #[test]
    fn converse_is_involution() {
        for &r in Relation::ALL {
            assert_eq!(r.converse().converse(), r);
            assert_ne!(r.converse(), r);
        }
    }
}
