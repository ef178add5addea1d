//! Reads a Rust type's wire structure through serde alone: a probe `Deserializer` records what
//! the type's `Deserialize` impl asks for (field names in order, primitive kinds, sequences,
//! fixed arrays), without trusting any generated metadata.

use serde::de::{self, DeserializeOwned, DeserializeSeed, SeqAccess, Visitor};
use std::fmt;

/// The structure of a type as CDR sees it.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A primitive, by Rust type name (`"u8"`, `"f64"`, `"bool"`, ...).
    Prim(&'static str),
    Str,
    Seq(Box<Shape>),
    Array(usize, Box<Shape>),
    /// A struct: serde's name for it and its fields in order.
    Struct(&'static str, Vec<(&'static str, Shape)>),
}

pub fn shape_of<T: DeserializeOwned>() -> Shape {
    let mut slot = None;
    T::deserialize(Probe { out: &mut slot }).expect("probe deserialisation");
    slot.expect("probe recorded nothing")
}

#[derive(Debug)]
pub struct ProbeError(String);

impl fmt::Display for ProbeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for ProbeError {}
impl de::Error for ProbeError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        Self(msg.to_string())
    }
}

struct Probe<'a> {
    out: &'a mut Option<Shape>,
}

/// Yields `remaining` probe elements, recording each one's shape.
struct SeqProbe<'b> {
    remaining: usize,
    shapes: &'b mut Vec<Shape>,
}

impl<'de> SeqAccess<'de> for SeqProbe<'_> {
    type Error = ProbeError;
    fn next_element_seed<S: DeserializeSeed<'de>>(&mut self, seed: S) -> Result<Option<S::Value>, ProbeError> {
        if self.remaining == 0 {
            return Ok(None);
        }
        self.remaining -= 1;
        let mut slot = None;
        let value = seed.deserialize(Probe { out: &mut slot })?;
        self.shapes.push(slot.ok_or_else(|| ProbeError("element recorded nothing".into()))?);
        Ok(Some(value))
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.remaining)
    }
}

macro_rules! prim {
    ($($method:ident => $visit:ident($value:expr), $name:literal;)*) => {
        $(
            fn $method<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
                *self.out = Some(Shape::Prim($name));
                visitor.$visit($value)
            }
        )*
    };
}

macro_rules! unsupported {
    ($($method:ident),*) => {
        $(
            fn $method<V: Visitor<'de>>(self, _visitor: V) -> Result<V::Value, ProbeError> {
                Err(ProbeError(concat!(stringify!($method), " is not a ROS message shape").into()))
            }
        )*
    };
}

impl<'de> de::Deserializer<'de> for Probe<'_> {
    type Error = ProbeError;

    prim! {
        deserialize_bool => visit_bool(false), "bool";
        deserialize_i8 => visit_i8(0), "i8";
        deserialize_u8 => visit_u8(0), "u8";
        deserialize_i16 => visit_i16(0), "i16";
        deserialize_u16 => visit_u16(0), "u16";
        deserialize_i32 => visit_i32(0), "i32";
        deserialize_u32 => visit_u32(0), "u32";
        deserialize_i64 => visit_i64(0), "i64";
        deserialize_u64 => visit_u64(0), "u64";
        deserialize_f32 => visit_f32(0.0), "f32";
        deserialize_f64 => visit_f64(0.0), "f64";
    }

    unsupported!(
        deserialize_any,
        deserialize_char,
        deserialize_bytes,
        deserialize_byte_buf,
        deserialize_option,
        deserialize_unit,
        deserialize_map,
        deserialize_identifier,
        deserialize_ignored_any
    );

    fn deserialize_str<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        *self.out = Some(Shape::Str);
        visitor.visit_str("")
    }
    fn deserialize_string<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        self.deserialize_str(visitor)
    }

    fn deserialize_seq<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        let mut shapes = Vec::new();
        let value = visitor.visit_seq(SeqProbe { remaining: 1, shapes: &mut shapes })?;
        let elem = shapes.pop().ok_or_else(|| ProbeError("sequence element not read".into()))?;
        *self.out = Some(Shape::Seq(Box::new(elem)));
        Ok(value)
    }

    fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, visitor: V) -> Result<V::Value, ProbeError> {
        let mut shapes = Vec::new();
        let value = visitor.visit_seq(SeqProbe { remaining: len, shapes: &mut shapes })?;
        let first = shapes.first().cloned().ok_or_else(|| ProbeError("empty array".into()))?;
        if shapes.len() != len || shapes.iter().any(|s| *s != first) {
            return Err(ProbeError("array elements differ in shape".into()));
        }
        *self.out = Some(Shape::Array(len, Box::new(first)));
        Ok(value)
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, ProbeError> {
        let mut shapes = Vec::new();
        let value = visitor.visit_seq(SeqProbe { remaining: fields.len(), shapes: &mut shapes })?;
        *self.out = Some(Shape::Struct(name, fields.iter().copied().zip(shapes).collect()));
        Ok(value)
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _visitor: V,
    ) -> Result<V::Value, ProbeError> {
        Err(ProbeError("unit structs are not ROS messages".into()))
    }
    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _visitor: V,
    ) -> Result<V::Value, ProbeError> {
        Err(ProbeError("newtype structs are not ROS messages".into()))
    }
    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _len: usize,
        _visitor: V,
    ) -> Result<V::Value, ProbeError> {
        Err(ProbeError("tuple structs are not ROS messages".into()))
    }
    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        _visitor: V,
    ) -> Result<V::Value, ProbeError> {
        Err(ProbeError("enums are not ROS messages".into()))
    }
}
