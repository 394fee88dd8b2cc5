//! qi type signatures: `b c C w W i I l L f d s v m [T] {KV} (T...)`, tuple annotations
//! `<Name,field,...>` skipped.

use super::error::SignatureError;
use std::fmt;

/// The deepest nesting a signature may have by default.
pub const MAX_DEPTH: usize = 32;

/// A qi type.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Type {
    /// `v`: no bytes.
    Void,
    /// `b`: one byte, 0 or 1.
    Bool,
    /// `c`.
    Int8,
    /// `C`.
    UInt8,
    /// `w`.
    Int16,
    /// `W`.
    UInt16,
    /// `i`.
    Int32,
    /// `I`.
    UInt32,
    /// `l`.
    Int64,
    /// `L`.
    UInt64,
    /// `f`: f32.
    Float,
    /// `d`: f64.
    Double,
    /// `s`: u32 length, UTF-8 bytes.
    String,
    /// `m`: a signature string, then a value of that signature.
    Dynamic,
    /// `[T]`: u32 count, elements.
    List(Box<Type>),
    /// `{KV}`: u32 count, key/value pairs.
    Map(Box<Type>, Box<Type>),
    /// `(T...)`: fields back to back.
    Tuple(Vec<Type>),
}

impl Type {
    /// Parses one complete signature, nested at most `max_depth` deep.
    pub fn parse_with_depth(signature: &str, max_depth: usize) -> Result<Type, SignatureError> {
        let mut parser = Parser {
            text: signature,
            bytes: signature.as_bytes(),
            at: 0,
            max_depth,
        };
        if signature.is_empty() {
            return Err(SignatureError::Empty);
        }
        let ty = parser.one(0)?;
        if parser.at < parser.bytes.len() {
            return Err(SignatureError::Trailing {
                signature: signature.to_owned(),
                offset: parser.at,
                trailing: signature[parser.at..].to_owned(),
            });
        }
        Ok(ty)
    }

    /// Parses one complete signature, nested at most [`MAX_DEPTH`] deep.
    pub fn parse(signature: &str) -> Result<Type, SignatureError> {
        Type::parse_with_depth(signature, MAX_DEPTH)
    }

    /// The fewest bytes a value of this type takes: what lets a decoder refuse a count that
    /// the remaining bytes cannot hold before allocating for it.
    pub fn min_size(&self) -> usize {
        match self {
            Type::Void => 0,
            Type::Bool | Type::Int8 | Type::UInt8 => 1,
            Type::Int16 | Type::UInt16 => 2,
            Type::Int32 | Type::UInt32 | Type::Float => 4,
            Type::Int64 | Type::UInt64 | Type::Double => 8,
            Type::String | Type::List(_) | Type::Map(..) => 4,
            // A signature string (4 + 1 bytes at least) and its value.
            Type::Dynamic => 5,
            Type::Tuple(fields) => fields.iter().map(Type::min_size).sum(),
        }
    }
}

impl fmt::Display for Type {
    /// The canonical signature (no annotations).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let c = match self {
            Type::Void => "v",
            Type::Bool => "b",
            Type::Int8 => "c",
            Type::UInt8 => "C",
            Type::Int16 => "w",
            Type::UInt16 => "W",
            Type::Int32 => "i",
            Type::UInt32 => "I",
            Type::Int64 => "l",
            Type::UInt64 => "L",
            Type::Float => "f",
            Type::Double => "d",
            Type::String => "s",
            Type::Dynamic => "m",
            Type::List(t) => return write!(f, "[{t}]"),
            Type::Map(k, v) => return write!(f, "{{{k}{v}}}"),
            Type::Tuple(fields) => {
                f.write_str("(")?;
                for t in fields {
                    write!(f, "{t}")?;
                }
                return f.write_str(")");
            }
        };
        f.write_str(c)
    }
}

struct Parser<'a> {
    text: &'a str,
    bytes: &'a [u8],
    at: usize,
    max_depth: usize,
}

impl Parser<'_> {
    fn unclosed(&self, expected: char) -> SignatureError {
        SignatureError::Unclosed {
            signature: self.text.to_owned(),
            offset: self.at,
            expected,
        }
    }

    /// One type starting at `self.at`, at nesting `depth`.
    fn one(&mut self, depth: usize) -> Result<Type, SignatureError> {
        if depth > self.max_depth {
            return Err(SignatureError::TooDeep {
                signature: self.text.to_owned(),
                offset: self.at,
                max: self.max_depth,
            });
        }
        let Some(&c) = self.bytes.get(self.at) else {
            return Err(SignatureError::Unclosed {
                signature: self.text.to_owned(),
                offset: self.at,
                expected: ')',
            });
        };
        self.at += 1;
        let ty = match c {
            b'v' => Type::Void,
            b'b' => Type::Bool,
            b'c' => Type::Int8,
            b'C' => Type::UInt8,
            b'w' => Type::Int16,
            b'W' => Type::UInt16,
            b'i' => Type::Int32,
            b'I' => Type::UInt32,
            b'l' => Type::Int64,
            b'L' => Type::UInt64,
            b'f' => Type::Float,
            b'd' => Type::Double,
            b's' => Type::String,
            b'm' => Type::Dynamic,
            b'[' => {
                let element = self.one(depth + 1)?;
                self.close(b']')?;
                Type::List(Box::new(element))
            }
            b'{' => {
                let key = self.one(depth + 1)?;
                let value = self.one(depth + 1)?;
                self.close(b'}')?;
                Type::Map(Box::new(key), Box::new(value))
            }
            b'(' => {
                let mut fields = Vec::new();
                loop {
                    match self.bytes.get(self.at) {
                        Some(b')') => {
                            self.at += 1;
                            break;
                        }
                        Some(_) => fields.push(self.one(depth + 1)?),
                        None => return Err(self.unclosed(')')),
                    }
                }
                self.skip_annotation()?;
                Type::Tuple(fields)
            }
            _ => {
                let offset = self.at - 1;
                let found = self.text[offset..].chars().next().unwrap_or('?');
                return Err(SignatureError::Unknown {
                    signature: self.text.to_owned(),
                    offset,
                    found,
                });
            }
        };
        Ok(ty)
    }

    fn close(&mut self, expected: u8) -> Result<(), SignatureError> {
        if self.bytes.get(self.at) == Some(&expected) {
            self.at += 1;
            Ok(())
        } else if self.at >= self.bytes.len() {
            Err(self.unclosed(char::from(expected)))
        } else {
            let found = self.text[self.at..].chars().next().unwrap_or('?');
            Err(SignatureError::Unknown {
                signature: self.text.to_owned(),
                offset: self.at,
                found,
            })
        }
    }

    /// Skips `<...>` (nested `<>` allowed) after a tuple.
    fn skip_annotation(&mut self) -> Result<(), SignatureError> {
        if self.bytes.get(self.at) != Some(&b'<') {
            return Ok(());
        }
        let mut open = 0usize;
        while let Some(&c) = self.bytes.get(self.at) {
            self.at += 1;
            match c {
                b'<' => open += 1,
                b'>' => {
                    open -= 1;
                    if open == 0 {
                        return Ok(());
                    }
                }
                _ => {}
            }
        }
        Err(self.unclosed('>'))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn naoqi_signatures_parse_and_print_canonically() {
        for (text, canonical) in [
            ("(mmmb)", "(mmmb)"),
            ("{sm}", "{sm}"),
            ("(sIsI[s]ss)", "(sIsI[s]ss)"),
            (
                "({I(Issss[(ss)<MetaMethodParameter,name,description>]s)<MetaMethod,uid,returnSignature,name,parametersSignature,description,parameters,returnDescription>}{I(Iss)<MetaSignal,uid,name,signature>}{I(Iss)<MetaProperty,uid,name,signature>}s)<MetaObject,methods,signals,properties,description>",
                "({I(Issss[(ss)]s)}{I(Iss)}{I(Iss)}s)",
            ),
            ("[f]", "[f]"),
            ("v", "v"),
            ("()", "()"),
        ] {
            let ty = Type::parse(text).unwrap_or_else(|e| panic!("{text}: {e}"));
            assert_eq!(ty.to_string(), canonical);
        }
    }

    #[test]
    fn bad_signatures_name_the_offset() {
        let cases = [
            ("(mmx)", "'x' at offset 3"),
            ("[i", "ends before ']' at offset 2"),
            ("(ii", "ends before ')' at offset 3"),
            ("ii", "\"i\" after the type at offset 1"),
            ("{s}", "'}' at offset 2"),
            ("(i)<a,b", "ends before '>'"),
        ];
        for (text, expected) in cases {
            let err = Type::parse(text).unwrap_err().to_string();
            assert!(err.contains(expected), "{text}: {err}");
        }
        assert_eq!(Type::parse(""), Err(SignatureError::Empty));
        let deep = "[".repeat(40) + "i" + &"]".repeat(40);
        assert!(matches!(
            Type::parse(&deep),
            Err(SignatureError::TooDeep { .. })
        ));
    }
}
