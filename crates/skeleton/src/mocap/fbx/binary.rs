//! The node tree of a binary FBX 7.x file, and nothing of what the nodes mean.
//!
//! Layout (little-endian throughout): the 23-byte magic `Kaydara FBX Binary  \0\x1a\0`, a `u32`
//! version (7400 = 7.4), then node records until a null record. A node record is
//! `end_offset, property_count, property_bytes` (`u32` each before 7.5, `u64` from 7.5 on), a
//! `u8` name length, the name, the properties, and, when `end_offset` lies beyond them, child
//! records closed by a null record (a header of zeros).
//!
//! Why a reader of our own rather than a crate: `fbxcel` 0.9.0, the FBX parser on crates.io,
//! reads 7.4 and 7.5 and zlib arrays, but it reserves a string's or a raw blob's declared
//! length before reading it (`with_capacity` of a `u32` from the file: 4 GiB from one damaged
//! length), brings `libflate` 1 and `log` beside the `miniz_oxide` this workspace already
//! builds, and needs its `tree` feature (`indextree`, `string-interner`) for a node tree. The
//! format is small enough that a reader checking every length against the bytes left is about
//! as short as an adapter around the crate would be.

use std::path::Path;

use super::super::MocapError;

/// The 21-byte magic plus the two bytes (0x1a, 0x00) that always follow it.
const MAGIC: &[u8; 23] = b"Kaydara FBX Binary  \0\x1a\0";

/// Deeper nesting than any real file has (they stay under 10): a bound so a crafted file cannot
/// overflow the stack through recursion.
const MAX_DEPTH: usize = 64;

/// Deflate cannot expand by more than 1032:1 (a 258-byte match per 2 bits), so a zlib array
/// that declares more decoded bytes than that is damaged; checking it first keeps a huge
/// declared count from becoming a huge allocation.
const MAX_INFLATE_RATIO: u64 = 1032;

/// One property (an FBX "attribute") of a node.
#[derive(Debug, Clone, PartialEq)]
pub enum Property {
    /// `C`: one byte, non-zero = true.
    Bool(bool),
    /// `Y`.
    I16(i16),
    /// `I`.
    I32(i32),
    /// `L`.
    I64(i64),
    /// `F`.
    F32(f32),
    /// `D`.
    F64(f64),
    /// `b`.
    BoolArray(Vec<bool>),
    /// `i`.
    I32Array(Vec<i32>),
    /// `l`.
    I64Array(Vec<i64>),
    /// `f`.
    F32Array(Vec<f32>),
    /// `d`.
    F64Array(Vec<f64>),
    /// `S`: text, invalid UTF-8 replaced. Object names hold `name\0\x01class`.
    String(String),
    /// `R`: raw bytes.
    Raw(Vec<u8>),
}

impl Property {
    /// A scalar number as `f64` (any integer or float type), else `None`.
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Property::I16(v) => Some(f64::from(v)),
            Property::I32(v) => Some(f64::from(v)),
            // Object ids and tick times are i64; as f64 they keep 53 bits, which is all a
            // caller asking for a float wants.
            Property::I64(v) => Some(v as f64),
            Property::F32(v) => Some(f64::from(v)),
            Property::F64(v) => Some(v),
            Property::Bool(v) => Some(f64::from(u8::from(v))),
            _ => None,
        }
    }

    /// An integer property (`Y`, `I` or `L`) as `i64`.
    pub fn as_i64(&self) -> Option<i64> {
        match *self {
            Property::I16(v) => Some(i64::from(v)),
            Property::I32(v) => Some(i64::from(v)),
            Property::I64(v) => Some(v),
            _ => None,
        }
    }

    /// A string property.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Property::String(s) => Some(s),
            _ => None,
        }
    }
}

/// One node record.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// The record's name (`Objects`, `Model`, `P`, …).
    pub name: String,
    /// Its properties in file order.
    pub properties: Vec<Property>,
    /// Its child records in file order.
    pub children: Vec<Node>,
    /// Byte offset of the record's start in the file, for error messages.
    pub offset: usize,
}

impl Node {
    /// The first child named `name`.
    pub fn child(&self, name: &str) -> Option<&Node> {
        self.children.iter().find(|c| c.name == name)
    }

    /// Every child named `name`.
    pub fn children_named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Node> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }
}

/// A parsed file: its version and top-level records.
#[derive(Debug, Clone, PartialEq)]
pub struct Document {
    /// The header's version: 7400 for FBX 7.4, 7500 for 7.5.
    pub version: u32,
    /// Top-level records (`FBXHeaderExtension`, `GlobalSettings`, `Objects`, `Connections`, …).
    pub nodes: Vec<Node>,
}

impl Document {
    /// The first top-level record named `name`.
    pub fn node(&self, name: &str) -> Option<&Node> {
        self.nodes.iter().find(|c| c.name == name)
    }
}

/// Parses a binary FBX 7.x file; `path` only names it in errors, which give the byte offset of
/// the damage.
pub fn parse(path: &Path, bytes: &[u8]) -> Result<Document, MocapError> {
    let mut r = Reader {
        path,
        bytes,
        pos: 0,
        wide: false,
    };
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        let text = bytes.starts_with(b"; FBX");
        return Err(r.err(
            0,
            if text {
                "an ASCII FBX file; only binary FBX is read (re-export it as binary)"
            } else {
                "not a binary FBX file (no \"Kaydara FBX Binary\" header)"
            },
        ));
    }
    r.pos = MAGIC.len();
    let version = r.u32("version")?;
    if !(7000..8000).contains(&version) {
        return Err(r.err(
            MAGIC.len(),
            format!("FBX version {version}: only 7.x (7000–7999) is read"),
        ));
    }
    // 7.5 widened the three offsets of a node header to 64 bits for files over 4 GiB.
    r.wide = version >= 7500;
    let mut nodes = Vec::new();
    while let Some(node) = r.node(bytes.len(), 0)? {
        nodes.push(node);
    }
    // What follows the top-level null record is the footer (padding, version, a fixed magic);
    // nothing there changes the tree, so it is not checked.
    Ok(Document { version, nodes })
}

struct Reader<'a> {
    path: &'a Path,
    bytes: &'a [u8],
    pos: usize,
    wide: bool,
}

impl<'a> Reader<'a> {
    fn err(&self, at: usize, message: impl std::fmt::Display) -> MocapError {
        MocapError::new(self.path, None, format!("byte {at}: {message}"))
    }

    /// The next `n` bytes, which must end at or before `limit`.
    fn take(&mut self, n: u64, limit: usize, what: &str) -> Result<&'a [u8], MocapError> {
        let left = limit.saturating_sub(self.pos);
        if n > left as u64 {
            return Err(self.err(
                self.pos,
                format!("{what}: {n} bytes needed, {left} left in its record"),
            ));
        }
        let s = &self.bytes[self.pos..self.pos + n as usize];
        self.pos += n as usize;
        Ok(s)
    }

    fn array<const N: usize>(&mut self, limit: usize, what: &str) -> Result<[u8; N], MocapError> {
        let s = self.take(N as u64, limit, what)?;
        let mut a = [0; N];
        a.copy_from_slice(s);
        Ok(a)
    }

    fn u32(&mut self, what: &str) -> Result<u32, MocapError> {
        Ok(u32::from_le_bytes(self.array(self.bytes.len(), what)?))
    }

    /// A node-header field: `u32` before 7.5, `u64` from 7.5.
    fn offset(&mut self, limit: usize) -> Result<u64, MocapError> {
        if self.wide {
            Ok(u64::from_le_bytes(self.array(limit, "node header")?))
        } else {
            Ok(u64::from(u32::from_le_bytes(
                self.array(limit, "node header")?,
            )))
        }
    }

    /// One node record, which must end at or before `limit`; `None` for a null record.
    fn node(&mut self, limit: usize, depth: usize) -> Result<Option<Node>, MocapError> {
        let start = self.pos;
        if depth > MAX_DEPTH {
            return Err(self.err(start, format!("nodes nested deeper than {MAX_DEPTH}")));
        }
        let end = self.offset(limit)?;
        let count = self.offset(limit)?;
        let prop_bytes = self.offset(limit)?;
        let name_len = self.array::<1>(limit, "node header")?[0];
        if end == 0 && count == 0 && prop_bytes == 0 && name_len == 0 {
            return Ok(None);
        }
        if end < self.pos as u64 || end > limit as u64 {
            return Err(self.err(
                start,
                format!(
                    "node record says it ends at byte {end}, outside {}..={limit}",
                    self.pos
                ),
            ));
        }
        let end = end as usize;
        let name =
            String::from_utf8_lossy(self.take(u64::from(name_len), end, "node name")?).into_owned();
        let props_start = self.pos;
        if prop_bytes > (end - props_start) as u64 {
            return Err(self.err(
                start,
                format!(
                    "node {name:?}: {prop_bytes} property bytes declared, {} left in the record",
                    end - props_start
                ),
            ));
        }
        let props_end = props_start + prop_bytes as usize;
        // No reservation from `count`: every property takes at least two bytes, so the vector
        // grows only as far as the bytes really there.
        let mut properties = Vec::new();
        for i in 0..count {
            if self.pos >= props_end {
                return Err(self.err(
                    self.pos,
                    format!("node {name:?}: {count} properties declared, the list ends after {i}"),
                ));
            }
            properties.push(self.property(props_end)?);
        }
        if self.pos != props_end {
            return Err(self.err(
                self.pos,
                format!(
                    "node {name:?}: its properties end here, {} bytes before the declared end",
                    props_end - self.pos
                ),
            ));
        }
        let mut children = Vec::new();
        while self.pos < end {
            match self.node(end, depth + 1)? {
                Some(child) => children.push(child),
                None => break,
            }
        }
        if self.pos != end {
            return Err(self.err(
                self.pos,
                format!("node {name:?}: its children end here, before its declared end {end}"),
            ));
        }
        Ok(Some(Node {
            name,
            properties,
            children,
            offset: start,
        }))
    }

    fn property(&mut self, limit: usize) -> Result<Property, MocapError> {
        let at = self.pos;
        let code = self.array::<1>(limit, "property type")?[0];
        Ok(match code {
            b'C' => Property::Bool(self.array::<1>(limit, "bool")?[0] != 0),
            b'Y' => Property::I16(i16::from_le_bytes(self.array(limit, "i16")?)),
            b'I' => Property::I32(i32::from_le_bytes(self.array(limit, "i32")?)),
            b'L' => Property::I64(i64::from_le_bytes(self.array(limit, "i64")?)),
            b'F' => Property::F32(f32::from_le_bytes(self.array(limit, "f32")?)),
            b'D' => Property::F64(f64::from_le_bytes(self.array(limit, "f64")?)),
            b'S' | b'R' => {
                let len = u32::from_le_bytes(self.array(limit, "string length")?);
                let data = self.take(u64::from(len), limit, "string")?;
                if code == b'S' {
                    Property::String(String::from_utf8_lossy(data).into_owned())
                } else {
                    Property::Raw(data.to_vec())
                }
            }
            b'f' => Property::F32Array(
                self.array_values::<4>(limit)?
                    .map(f32::from_le_bytes)
                    .collect(),
            ),
            b'd' => Property::F64Array(
                self.array_values::<8>(limit)?
                    .map(f64::from_le_bytes)
                    .collect(),
            ),
            b'i' => Property::I32Array(
                self.array_values::<4>(limit)?
                    .map(i32::from_le_bytes)
                    .collect(),
            ),
            b'l' => Property::I64Array(
                self.array_values::<8>(limit)?
                    .map(i64::from_le_bytes)
                    .collect(),
            ),
            b'b' => Property::BoolArray(self.array_values::<1>(limit)?.map(|[b]| b != 0).collect()),
            other => {
                return Err(self.err(
                    at,
                    format!("unknown property type {:?} (0x{other:02x})", other as char),
                ))
            }
        })
    }

    /// An array property's elements of `N` bytes each: `u32` count, `u32` encoding (0 = plain,
    /// 1 = zlib), `u32` stored length, then the data.
    fn array_values<const N: usize>(
        &mut self,
        limit: usize,
    ) -> Result<impl Iterator<Item = [u8; N]>, MocapError> {
        let at = self.pos - 1;
        let count = u32::from_le_bytes(self.array(limit, "array header")?);
        let encoding = u32::from_le_bytes(self.array(limit, "array header")?);
        let stored = u32::from_le_bytes(self.array(limit, "array header")?);
        let data_at = self.pos;
        let data = self.take(u64::from(stored), limit, "array data")?;
        let want = u64::from(count) * N as u64;
        let decoded = match encoding {
            0 => {
                if u64::from(stored) != want {
                    return Err(self.err(
                        at,
                        format!("array of {count} × {N} bytes stores {stored} bytes"),
                    ));
                }
                data.to_vec()
            }
            1 => {
                if want > u64::from(stored) * MAX_INFLATE_RATIO + 64 {
                    return Err(self.err(
                        at,
                        format!(
                            "zlib array declares {count} elements ({want} bytes) from {stored} \
                             compressed bytes, more than deflate can expand"
                        ),
                    ));
                }
                let out =
                    miniz_oxide::inflate::decompress_to_vec_zlib_with_limit(data, want as usize)
                        .map_err(|e| {
                            self.err(
                                data_at,
                                format!(
                                    "zlib array of {count} elements: bad compressed data ({e})"
                                ),
                            )
                        })?;
                if out.len() as u64 != want {
                    return Err(self.err(
                        data_at,
                        format!(
                            "zlib array declares {count} × {N} bytes, decompresses to {}",
                            out.len()
                        ),
                    ));
                }
                out
            }
            e => return Err(self.err(at, format!("array encoding {e}: expected 0 or 1"))),
        };
        Ok(ArrayIter {
            bytes: decoded,
            at: 0,
        })
    }
}

/// Elements of a decoded array, `N` bytes at a time.
struct ArrayIter<const N: usize> {
    bytes: Vec<u8>,
    at: usize,
}

impl<const N: usize> Iterator for ArrayIter<N> {
    type Item = [u8; N];

    fn next(&mut self) -> Option<[u8; N]> {
        let s = self.bytes.get(self.at..self.at + N)?;
        self.at += N;
        let mut a = [0; N];
        a.copy_from_slice(s);
        Some(a)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = (self.bytes.len() - self.at) / N;
        (n, Some(n))
    }
}
