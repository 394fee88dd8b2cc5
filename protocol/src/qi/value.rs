//! qi values: decoded from bytes by a signature, encoded back.
//!
//! Every count and length is checked against the bytes that remain before anything is
//! allocated for it, and the whole decode shares one element budget and one depth limit, so
//! neither a hostile 4-byte count nor nested empty lists can make the decoder allocate or loop
//! without bound.

use super::error::ValueError;
use super::signature::Type;

/// Bounds of a decode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Deepest nesting of values, dynamic values included.
    pub max_depth: usize,
    /// Most list, map and tuple elements in one decoded value, all levels together.
    pub max_elements: usize,
}

impl Default for Limits {
    fn default() -> Limits {
        Limits {
            max_depth: super::signature::MAX_DEPTH,
            max_elements: 1 << 20,
        }
    }
}

/// A qi value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `v`.
    Void,
    /// `b`.
    Bool(bool),
    /// `c`.
    Int8(i8),
    /// `C`.
    UInt8(u8),
    /// `w`.
    Int16(i16),
    /// `W`.
    UInt16(u16),
    /// `i`.
    Int32(i32),
    /// `I`.
    UInt32(u32),
    /// `l`.
    Int64(i64),
    /// `L`.
    UInt64(u64),
    /// `f`.
    Float(f32),
    /// `d`.
    Double(f64),
    /// `s`: bytes, usually UTF-8 text (libqi strings are byte strings: an object's uid is
    /// 20 raw bytes).
    String(Vec<u8>),
    /// `[T]`: the element type and the elements.
    List(Type, Vec<Value>),
    /// `{KV}`: key type, value type, pairs.
    Map(Type, Type, Vec<(Value, Value)>),
    /// `(T...)`.
    Tuple(Vec<Value>),
    /// `m`: a value that carries its own signature.
    Dynamic(Box<Value>),
}

impl Value {
    /// A string value.
    pub fn string(s: impl Into<String>) -> Value {
        Value::String(s.into().into_bytes())
    }

    /// A dynamic value holding `inner`.
    pub fn dynamic(inner: Value) -> Value {
        Value::Dynamic(Box::new(inner))
    }

    /// The value's own type.
    pub fn signature(&self) -> Type {
        match self {
            Value::Void => Type::Void,
            Value::Bool(_) => Type::Bool,
            Value::Int8(_) => Type::Int8,
            Value::UInt8(_) => Type::UInt8,
            Value::Int16(_) => Type::Int16,
            Value::UInt16(_) => Type::UInt16,
            Value::Int32(_) => Type::Int32,
            Value::UInt32(_) => Type::UInt32,
            Value::Int64(_) => Type::Int64,
            Value::UInt64(_) => Type::UInt64,
            Value::Float(_) => Type::Float,
            Value::Double(_) => Type::Double,
            Value::String(_) => Type::String,
            Value::List(t, _) => Type::List(Box::new(t.clone())),
            Value::Map(k, v, _) => Type::Map(Box::new(k.clone()), Box::new(v.clone())),
            Value::Tuple(fields) => Type::Tuple(fields.iter().map(Value::signature).collect()),
            Value::Dynamic(_) => Type::Dynamic,
        }
    }

    /// Whether the value can be encoded as `ty` (its elements included).
    pub fn conforms(&self, ty: &Type) -> bool {
        match (self, ty) {
            (Value::List(t, items), Type::List(want)) => {
                t == want.as_ref() && items.iter().all(|v| v.conforms(want))
            }
            (Value::Map(k, v, pairs), Type::Map(wk, wv)) => {
                k == wk.as_ref()
                    && v == wv.as_ref()
                    && pairs.iter().all(|(a, b)| a.conforms(wk) && b.conforms(wv))
            }
            (Value::Tuple(fields), Type::Tuple(want)) => {
                fields.len() == want.len() && fields.iter().zip(want).all(|(f, t)| f.conforms(t))
            }
            (Value::Dynamic(_), Type::Dynamic) => true,
            (v, t) => {
                !matches!(t, Type::List(_) | Type::Map(..) | Type::Tuple(_)) && &v.signature() == t
            }
        }
    }

    /// Decodes a whole payload as one value of type `ty`.
    pub fn decode(ty: &Type, bytes: &[u8], limits: &Limits) -> Result<Value, ValueError> {
        let (value, used) = Value::decode_prefix(ty, bytes, limits)?;
        if used < bytes.len() {
            return Err(ValueError::Trailing {
                offset: used,
                extra: bytes.len() - used,
            });
        }
        Ok(value)
    }

    /// Decodes one value of type `ty` from the start of `bytes`; returns it and the bytes it
    /// took.
    pub fn decode_prefix(
        ty: &Type,
        bytes: &[u8],
        limits: &Limits,
    ) -> Result<(Value, usize), ValueError> {
        let mut reader = Reader {
            bytes,
            at: 0,
            elements_left: limits.max_elements,
            max_depth: limits.max_depth,
        };
        let value = reader.value(ty, 0)?;
        Ok((value, reader.at))
    }

    /// Appends the value's encoding to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        match self {
            Value::Void => {}
            Value::Bool(b) => out.push(u8::from(*b)),
            Value::Int8(v) => out.extend_from_slice(&v.to_le_bytes()),
            Value::UInt8(v) => out.push(*v),
            Value::Int16(v) => out.extend_from_slice(&v.to_le_bytes()),
            Value::UInt16(v) => out.extend_from_slice(&v.to_le_bytes()),
            Value::Int32(v) => out.extend_from_slice(&v.to_le_bytes()),
            Value::UInt32(v) => out.extend_from_slice(&v.to_le_bytes()),
            Value::Int64(v) => out.extend_from_slice(&v.to_le_bytes()),
            Value::UInt64(v) => out.extend_from_slice(&v.to_le_bytes()),
            Value::Float(v) => out.extend_from_slice(&v.to_le_bytes()),
            Value::Double(v) => out.extend_from_slice(&v.to_le_bytes()),
            Value::String(s) => encode_bytes(s, out),
            Value::List(_, items) => {
                encode_count(items.len(), out);
                for v in items {
                    v.encode(out);
                }
            }
            Value::Map(_, _, pairs) => {
                encode_count(pairs.len(), out);
                for (k, v) in pairs {
                    k.encode(out);
                    v.encode(out);
                }
            }
            Value::Tuple(fields) => {
                for v in fields {
                    v.encode(out);
                }
            }
            Value::Dynamic(inner) => {
                encode_bytes(inner.signature().to_string().as_bytes(), out);
                inner.encode(out);
            }
        }
    }

    /// Appends the encoding of the value as type `ty`, refusing a value of another type.
    pub fn encode_as(&self, ty: &Type, out: &mut Vec<u8>) -> Result<(), ValueError> {
        if !self.conforms(ty) {
            return Err(ValueError::Mismatch {
                expected: ty.to_string(),
                found: self.signature().to_string(),
            });
        }
        self.encode(out);
        Ok(())
    }

    /// The value's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        self.encode(&mut out);
        out
    }

    /// The string, if this is a UTF-8 one (through a dynamic value too).
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::String(s) => std::str::from_utf8(s).ok(),
            Value::Dynamic(inner) => inner.as_str(),
            _ => None,
        }
    }

    /// The number, if this is a numeric value (through a dynamic value too).
    pub fn as_f64(&self) -> Option<f64> {
        Some(match self {
            Value::Int8(v) => f64::from(*v),
            Value::UInt8(v) => f64::from(*v),
            Value::Int16(v) => f64::from(*v),
            Value::UInt16(v) => f64::from(*v),
            Value::Int32(v) => f64::from(*v),
            Value::UInt32(v) => f64::from(*v),
            Value::Int64(v) => *v as f64,
            Value::UInt64(v) => *v as f64,
            Value::Float(v) => f64::from(*v),
            Value::Double(v) => *v,
            Value::Dynamic(inner) => return inner.as_f64(),
            _ => return None,
        })
    }

    /// The elements, if this is a list (through a dynamic value too).
    pub fn as_list(&self) -> Option<&[Value]> {
        match self {
            Value::List(_, items) => Some(items),
            Value::Dynamic(inner) => inner.as_list(),
            _ => None,
        }
    }

    /// The fields, if this is a tuple (through a dynamic value too).
    pub fn as_tuple(&self) -> Option<&[Value]> {
        match self {
            Value::Tuple(fields) => Some(fields),
            Value::Dynamic(inner) => inner.as_tuple(),
            _ => None,
        }
    }

    /// The pairs, if this is a map (through a dynamic value too).
    pub fn as_map(&self) -> Option<&[(Value, Value)]> {
        match self {
            Value::Map(_, _, pairs) => Some(pairs),
            Value::Dynamic(inner) => inner.as_map(),
            _ => None,
        }
    }
}

impl std::fmt::Display for Value {
    /// A compact, readable form: numbers, `"text"` (bytes that are not UTF-8 as `<N bytes>`),
    /// `[..]` lists, `{k: v}` maps, `(..)` tuples; dynamic values show their content.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        fn join<T>(
            f: &mut std::fmt::Formatter<'_>,
            items: impl Iterator<Item = T>,
            mut one: impl FnMut(&mut std::fmt::Formatter<'_>, T) -> std::fmt::Result,
        ) -> std::fmt::Result {
            for (i, item) in items.enumerate() {
                if i > 0 {
                    f.write_str(", ")?;
                }
                one(f, item)?;
            }
            Ok(())
        }
        match self {
            Value::Void => f.write_str("()"),
            Value::Bool(b) => write!(f, "{b}"),
            Value::Int8(v) => write!(f, "{v}"),
            Value::UInt8(v) => write!(f, "{v}"),
            Value::Int16(v) => write!(f, "{v}"),
            Value::UInt16(v) => write!(f, "{v}"),
            Value::Int32(v) => write!(f, "{v}"),
            Value::UInt32(v) => write!(f, "{v}"),
            Value::Int64(v) => write!(f, "{v}"),
            Value::UInt64(v) => write!(f, "{v}"),
            Value::Float(v) => write!(f, "{v}"),
            Value::Double(v) => write!(f, "{v}"),
            Value::String(bytes) => match std::str::from_utf8(bytes) {
                Ok(s) => write!(f, "{s:?}"),
                Err(_) => write!(f, "<{} bytes>", bytes.len()),
            },
            Value::List(_, items) => {
                f.write_str("[")?;
                join(f, items.iter(), |f, v| write!(f, "{v}"))?;
                f.write_str("]")
            }
            Value::Map(_, _, pairs) => {
                f.write_str("{")?;
                join(f, pairs.iter(), |f, (k, v)| write!(f, "{k}: {v}"))?;
                f.write_str("}")
            }
            Value::Tuple(fields) => {
                f.write_str("(")?;
                join(f, fields.iter(), |f, v| write!(f, "{v}"))?;
                f.write_str(")")
            }
            Value::Dynamic(inner) => write!(f, "{inner}"),
        }
    }
}

fn encode_count(n: usize, out: &mut Vec<u8>) {
    out.extend_from_slice(&u32::try_from(n).unwrap_or(u32::MAX).to_le_bytes());
}

fn encode_bytes(s: &[u8], out: &mut Vec<u8>) {
    encode_count(s.len(), out);
    out.extend_from_slice(s);
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
    elements_left: usize,
    max_depth: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], ValueError> {
        let have = self.bytes.len() - self.at;
        if n > have {
            return Err(ValueError::Truncated {
                offset: self.at,
                what,
                need: n,
                have,
            });
        }
        let out = &self.bytes[self.at..self.at + n];
        self.at += n;
        Ok(out)
    }

    fn array<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], ValueError> {
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N, what)?);
        Ok(out)
    }

    /// A count of elements at least `min_size` bytes each, checked against the remaining
    /// bytes and the element budget.
    fn count(&mut self, what: &'static str, min_size: usize) -> Result<usize, ValueError> {
        let offset = self.at;
        let count = u32::from_le_bytes(self.array::<4>(what)?);
        let remaining = self.bytes.len() - self.at;
        let by_bytes = remaining.checked_div(min_size).unwrap_or(usize::MAX);
        let max = by_bytes.min(self.elements_left);
        let n = count as usize;
        if n > max {
            return Err(ValueError::Count {
                offset,
                what,
                count,
                max,
            });
        }
        self.elements_left -= n;
        Ok(n)
    }

    fn string(&mut self) -> Result<&'a [u8], ValueError> {
        let n = self.count("string", 1)?;
        // Bytes are not elements: give the budget back.
        self.elements_left += n;
        self.take(n, "string")
    }

    fn value(&mut self, ty: &Type, depth: usize) -> Result<Value, ValueError> {
        if depth > self.max_depth {
            return Err(ValueError::TooDeep {
                offset: self.at,
                max: self.max_depth,
            });
        }
        Ok(match ty {
            Type::Void => Value::Void,
            Type::Bool => {
                let offset = self.at;
                match self.array::<1>("bool")?[0] {
                    0 => Value::Bool(false),
                    1 => Value::Bool(true),
                    byte => return Err(ValueError::Bool { offset, byte }),
                }
            }
            Type::Int8 => Value::Int8(i8::from_le_bytes(self.array("int8")?)),
            Type::UInt8 => Value::UInt8(self.array::<1>("uint8")?[0]),
            Type::Int16 => Value::Int16(i16::from_le_bytes(self.array("int16")?)),
            Type::UInt16 => Value::UInt16(u16::from_le_bytes(self.array("uint16")?)),
            Type::Int32 => Value::Int32(i32::from_le_bytes(self.array("int32")?)),
            Type::UInt32 => Value::UInt32(u32::from_le_bytes(self.array("uint32")?)),
            Type::Int64 => Value::Int64(i64::from_le_bytes(self.array("int64")?)),
            Type::UInt64 => Value::UInt64(u64::from_le_bytes(self.array("uint64")?)),
            Type::Float => Value::Float(f32::from_le_bytes(self.array("float")?)),
            Type::Double => Value::Double(f64::from_le_bytes(self.array("double")?)),
            Type::String => Value::String(self.string()?.to_vec()),
            Type::List(element) => {
                let n = self.count("list", element.min_size())?;
                let mut items = Vec::with_capacity(n);
                for _ in 0..n {
                    items.push(self.value(element, depth + 1)?);
                }
                Value::List((**element).clone(), items)
            }
            Type::Map(key, value) => {
                let n = self.count("map", key.min_size() + value.min_size())?;
                let mut pairs = Vec::with_capacity(n);
                for _ in 0..n {
                    let k = self.value(key, depth + 1)?;
                    let v = self.value(value, depth + 1)?;
                    pairs.push((k, v));
                }
                Value::Map((**key).clone(), (**value).clone(), pairs)
            }
            Type::Tuple(fields) => {
                let mut values = Vec::with_capacity(fields.len());
                for t in fields {
                    values.push(self.value(t, depth + 1)?);
                }
                Value::Tuple(values)
            }
            Type::Dynamic => {
                let offset = self.at;
                let text = self.string()?;
                let text = std::str::from_utf8(text).map_err(|_| ValueError::Utf8 { offset })?;
                let inner_ty = Type::parse_with_depth(text, self.max_depth.saturating_sub(depth))
                    .map_err(|error| ValueError::Signature { offset, error })?;
                Value::Dynamic(Box::new(self.value(&inner_ty, depth + 1)?))
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sig(s: &str) -> Type {
        Type::parse(s).unwrap()
    }

    #[test]
    fn the_captured_authenticate_payload_decodes_as_a_capability_map() {
        // naoqi.md: the capability map a client sends (qiloop's capture).
        let mut bytes = 4u32.to_le_bytes().to_vec();
        for name in [
            "ClientServerSocket",
            "MessageFlags",
            "MetaObjectCache",
            "RemoteCancelableCalls",
        ] {
            bytes.extend_from_slice(&(name.len() as u32).to_le_bytes());
            bytes.extend_from_slice(name.as_bytes());
            bytes.extend_from_slice(&[1, 0, 0, 0, b'b', 1]);
        }
        let v = Value::decode(&sig("{sm}"), &bytes, &Limits::default()).unwrap();
        let pairs = v.as_map().unwrap();
        assert_eq!(pairs.len(), 4);
        assert_eq!(pairs[3].0.as_str(), Some("RemoteCancelableCalls"));
        assert_eq!(pairs[3].1, Value::dynamic(Value::Bool(true)));
        assert_eq!(v.to_bytes(), bytes);
    }

    #[test]
    fn a_hostile_count_is_refused_before_allocating() {
        let bytes = [0xff, 0xff, 0xff, 0xff, 1, 2, 3];
        let err = Value::decode(&sig("[i]"), &bytes, &Limits::default()).unwrap_err();
        assert_eq!(
            err,
            ValueError::Count {
                offset: 0,
                what: "list",
                count: u32::MAX,
                max: 0
            }
        );
        // Zero-size elements are bounded by the element budget.
        let err = Value::decode(&sig("[v]"), &bytes[..4], &Limits::default()).unwrap_err();
        assert!(
            matches!(err, ValueError::Count { max: 1_048_576, .. }),
            "{err}"
        );
        // Nested lists share one budget.
        let mut nested = 1000u32.to_le_bytes().to_vec();
        for _ in 0..1000 {
            nested.extend_from_slice(&2000u32.to_le_bytes());
        }
        let limits = Limits {
            max_elements: 100_000,
            ..Limits::default()
        };
        assert!(Value::decode(&sig("[[v]]"), &nested, &limits).is_err());
    }

    #[test]
    fn errors_name_the_byte_offset() {
        let err = Value::decode(&sig("(ib)"), &[1, 0, 0, 0, 7], &Limits::default()).unwrap_err();
        assert_eq!(err, ValueError::Bool { offset: 4, byte: 7 });
        let err = Value::decode(&sig("(id)"), &[1, 0, 0, 0, 7], &Limits::default()).unwrap_err();
        assert!(
            err.to_string()
                .contains("at byte 4: double needs 8 bytes, 1 remain"),
            "{err}"
        );
        let err = Value::decode(&sig("i"), &[1, 0, 0, 0, 7], &Limits::default()).unwrap_err();
        assert_eq!(
            err,
            ValueError::Trailing {
                offset: 4,
                extra: 1
            }
        );
        let mut bad_dynamic = 1u32.to_le_bytes().to_vec();
        bad_dynamic.push(b'x');
        let err = Value::decode(&sig("m"), &bad_dynamic, &Limits::default()).unwrap_err();
        assert!(err.to_string().contains("dynamic value"), "{err}");
    }

    #[test]
    fn values_print_compactly() {
        let v = Value::Tuple(vec![
            Value::dynamic(Value::List(
                Type::Dynamic,
                vec![Value::dynamic(Value::string("RKneePitch"))],
            )),
            Value::List(Type::Float, vec![Value::Float(1.5), Value::Float(0.0)]),
            Value::Bool(true),
            Value::String(vec![0xff]),
        ]);
        assert_eq!(
            v.to_string(),
            "([\"RKneePitch\"], [1.5, 0], true, <1 bytes>)"
        );
    }

    #[test]
    fn encode_as_refuses_a_value_of_another_type() {
        let names = Value::List(Type::String, vec![Value::string("RKneePitch")]);
        let mut out = Vec::new();
        assert!(names.encode_as(&sig("[s]"), &mut out).is_ok());
        let err = names.encode_as(&sig("[f]"), &mut out).unwrap_err();
        assert_eq!(err.to_string(), "value of type [s] where [f] is expected");
    }
}
