//! The pickle machine: opcodes run into an arena of nodes, then the nodes built into a
//! [`Value`] tree.
//!
//! Two passes because pickle mutates what it has already shared: a list is memoized while
//! still empty and filled by later APPENDS, an object gets its state by BUILD after it was
//! memoized. Nodes in an arena, referred to by index from the stack and the memo, see those
//! mutations the way Python's objects do; the tree is built from them only at STOP.
//!
//! Nothing the stream declares is trusted: every length is checked against the bytes that
//! remain before anything is read or allocated, every pop against the stack, every GET against
//! the memo. The arena holds at most one node per opcode, so its size is bounded by the
//! stream's; copying shared nodes out is bounded by [`REPEAT_BUDGET_FACTOR`].

use std::collections::HashMap;

use crate::error::{Error, ErrorKind};
use crate::value::{Object, Value};

/// Containers nested deeper than this are refused: real data nests a few levels, and the tree
/// is built (and dropped) recursively.
pub(crate) const MAX_DEPTH: usize = 200;

/// Building the tree copies a memo-shared node into every place it appears, so a short stream
/// of GETs can ask for an exponentially large tree. Copies after the first are charged by
/// their size; more than this many bytes per stream byte (plus [`REPEAT_BUDGET_FLOOR`]) is
/// refused. Real pickles share small things (dict keys, dtypes) and stay far below it.
pub(crate) const REPEAT_BUDGET_FACTOR: u64 = 64;
/// See [`REPEAT_BUDGET_FACTOR`].
pub(crate) const REPEAT_BUDGET_FLOOR: u64 = 16 << 20;

/// What a loader adds to plain reading: resolving persistent ids and recognising calls.
pub(crate) trait Hooks {
    /// The value a persistent id (PERSID, BINPERSID) stands for.
    fn persistent_load(&mut self, pid: Value) -> Result<Value, ErrorKind>;
    /// The value of a call (REDUCE, NEWOBJ, ...): a reconstruction, or the object kept as it is.
    fn call(&mut self, object: Object) -> Result<Value, ErrorKind>;
}

/// Reads one pickle from `data` (trailing bytes after STOP are ignored, as Python does).
pub(crate) fn unpickle(data: &[u8], hooks: &mut dyn Hooks) -> Result<Value, Error> {
    let mut machine = Machine {
        data,
        pos: 0,
        op: 0,
        nodes: Vec::new(),
        offsets: Vec::new(),
        stack: Vec::new(),
        marks: Vec::new(),
        memo: HashMap::new(),
    };
    let root = machine.run()?;
    let budget =
        REPEAT_BUDGET_FLOOR.saturating_add(REPEAT_BUDGET_FACTOR.saturating_mul(data.len() as u64));
    let mut builder = Builder {
        nodes: &machine.nodes,
        offsets: &machine.offsets,
        on_path: vec![false; machine.nodes.len()],
        seen: vec![false; machine.nodes.len()],
        spent: 0,
        budget,
    };
    builder.build(root, 0, hooks)
}

/// A value under construction; children are arena indices.
enum Node {
    /// Anything without children: scalars, strings, bytes, globals.
    Leaf(Value),
    List(Vec<usize>),
    Tuple(Vec<usize>),
    Dict(Vec<(usize, usize)>),
    Set(Vec<usize>),
    FrozenSet(Vec<usize>),
    Object(Box<ObjectNode>),
    PersistentId(usize),
}

struct ObjectNode {
    /// The opcode that made it, for messages.
    opcode: &'static str,
    callable: usize,
    args: usize,
    kwargs: Option<usize>,
    state: Option<usize>,
    list_items: Vec<usize>,
    dict_items: Vec<(usize, usize)>,
}

impl Node {
    fn kind(&self) -> &'static str {
        match self {
            Node::Leaf(v) => v.kind(),
            Node::List(_) => "list",
            Node::Tuple(_) => "tuple",
            Node::Dict(_) => "dict",
            Node::Set(_) => "set",
            Node::FrozenSet(_) => "frozenset",
            Node::Object(_) => "object",
            Node::PersistentId(_) => "persistent id",
        }
    }
}

struct Machine<'a> {
    data: &'a [u8],
    /// The next byte to read.
    pos: usize,
    /// Where the opcode being run starts (the offset errors name).
    op: usize,
    nodes: Vec<Node>,
    /// The offset of the opcode that created each node.
    offsets: Vec<u64>,
    stack: Vec<usize>,
    /// Stack heights at each open MARK (Python's metastack).
    marks: Vec<usize>,
    memo: HashMap<u64, usize>,
}

/// Python 2 module names that Python 3's unpickler maps to their new names (`fix_imports`),
/// restricted to the ones pickles of data use.
fn python3_module(module: &str) -> &str {
    match module {
        "__builtin__" => "builtins",
        "copy_reg" => "copyreg",
        other => other,
    }
}

impl<'a> Machine<'a> {
    fn err(&self, kind: ErrorKind) -> Error {
        Error::at(self.op as u64, kind)
    }

    fn take(&mut self, n: u64, what: &'static str) -> Result<&'a [u8], Error> {
        let available = (self.data.len() - self.pos) as u64;
        if n > available {
            return Err(self.err(ErrorKind::Truncated {
                what,
                needed: n,
                available,
            }));
        }
        // n <= available, which fits in usize.
        let start = self.pos;
        self.pos += n as usize;
        Ok(&self.data[start..self.pos])
    }

    fn array<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], Error> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N as u64, what)?);
        Ok(a)
    }

    fn u8(&mut self, what: &'static str) -> Result<u8, Error> {
        Ok(self.array::<1>(what)?[0])
    }

    fn u32(&mut self, what: &'static str) -> Result<u32, Error> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }

    fn u64(&mut self, what: &'static str) -> Result<u64, Error> {
        Ok(u64::from_le_bytes(self.array(what)?))
    }

    /// A signed 4-byte length (BINSTRING, LONG4): negative is malformed.
    fn len_i32(&mut self, what: &'static str) -> Result<u64, Error> {
        let n = i32::from_le_bytes(self.array(what)?);
        u64::try_from(n).map_err(|_| {
            self.err(ErrorKind::Malformed(format!(
                "{what} declares a negative length {n}"
            )))
        })
    }

    /// A text argument up to its newline (protocol 0 opcodes, GLOBAL), without the newline.
    fn line(&mut self, what: &'static str) -> Result<&'a [u8], Error> {
        let rest = &self.data[self.pos..];
        match rest.iter().position(|&b| b == b'\n') {
            Some(n) => {
                self.pos += n + 1;
                Ok(&rest[..n])
            }
            None => Err(self.err(ErrorKind::Truncated {
                what,
                needed: rest.len() as u64 + 1,
                available: rest.len() as u64,
            })),
        }
    }

    fn text_line(&mut self, what: &'static str) -> Result<&'a str, Error> {
        let line = self.line(what)?;
        std::str::from_utf8(line)
            .map_err(|_| self.err(ErrorKind::Malformed(format!("{what} is not valid UTF-8"))))
    }

    fn utf8(&self, bytes: &[u8], what: &'static str) -> Result<String, Error> {
        String::from_utf8(bytes.to_vec()).map_err(|_| {
            self.err(ErrorKind::Malformed(format!(
                "{what} payload is not valid UTF-8"
            )))
        })
    }

    fn node(&mut self, node: Node) -> usize {
        self.nodes.push(node);
        self.offsets.push(self.op as u64);
        self.nodes.len() - 1
    }

    fn push(&mut self, node: Node) {
        let id = self.node(node);
        self.stack.push(id);
    }

    fn push_leaf(&mut self, value: Value) {
        self.push(Node::Leaf(value));
    }

    /// The stack height below which the current MARK's opcodes may not reach.
    fn floor(&self) -> usize {
        self.marks.last().copied().unwrap_or(0)
    }

    fn pop(&mut self, opcode: &'static str) -> Result<usize, Error> {
        if self.stack.len() <= self.floor() {
            return Err(self.err(ErrorKind::StackUnderflow { opcode }));
        }
        Ok(self.stack.pop().expect("the stack is above its floor"))
    }

    fn top(&self, opcode: &'static str) -> Result<usize, Error> {
        if self.stack.len() <= self.floor() {
            return Err(self.err(ErrorKind::StackUnderflow { opcode }));
        }
        Ok(*self.stack.last().expect("the stack is above its floor"))
    }

    /// The values pushed since the last MARK, and the MARK closed.
    fn pop_mark(&mut self, opcode: &'static str) -> Result<Vec<usize>, Error> {
        let Some(mark) = self.marks.pop() else {
            return Err(self.err(ErrorKind::NoMark { opcode }));
        };
        Ok(self.stack.split_off(mark))
    }

    fn pairs(&self, items: Vec<usize>, opcode: &'static str) -> Result<Vec<(usize, usize)>, Error> {
        if items.len() % 2 != 0 {
            return Err(self.err(ErrorKind::Malformed(format!(
                "{opcode} has {} values after its MARK, not key/value pairs",
                items.len()
            ))));
        }
        Ok(items.chunks_exact(2).map(|p| (p[0], p[1])).collect())
    }

    fn memo_get(&mut self, key: u64) -> Result<(), Error> {
        let id = *self
            .memo
            .get(&key)
            .ok_or_else(|| self.err(ErrorKind::MemoMissing(key)))?;
        self.stack.push(id);
        Ok(())
    }

    fn memo_put(&mut self, key: u64, opcode: &'static str) -> Result<(), Error> {
        let id = self.top(opcode)?;
        self.memo.insert(key, id);
        Ok(())
    }

    fn text_int(&mut self, what: &'static str) -> Result<u64, Error> {
        let line = self.text_line(what)?;
        line.trim().parse::<u64>().map_err(|_| {
            self.err(ErrorKind::Malformed(format!(
                "{what} argument {line:?} is not an index"
            )))
        })
    }

    fn global(&mut self, module: &str, name: &str) -> Value {
        Value::Global {
            module: python3_module(module).to_owned(),
            name: name.to_owned(),
        }
    }

    fn object(
        &mut self,
        opcode: &'static str,
        callable: usize,
        args: usize,
        kwargs: Option<usize>,
    ) {
        self.push(Node::Object(Box::new(ObjectNode {
            opcode,
            callable,
            args,
            kwargs,
            state: None,
            list_items: Vec::new(),
            dict_items: Vec::new(),
        })));
    }

    fn wrong(&self, opcode: &'static str, expected: &'static str, id: usize) -> Error {
        self.err(ErrorKind::WrongType {
            opcode,
            expected,
            found: self.nodes[id].kind(),
        })
    }

    fn append(&mut self, items: Vec<usize>, opcode: &'static str) -> Result<(), Error> {
        let target = self.top(opcode)?;
        match &mut self.nodes[target] {
            Node::List(v) => v.extend(items),
            Node::Object(o) => o.list_items.extend(items),
            _ => return Err(self.wrong(opcode, "a list", target)),
        }
        Ok(())
    }

    fn set_items(&mut self, pairs: Vec<(usize, usize)>, opcode: &'static str) -> Result<(), Error> {
        let target = self.top(opcode)?;
        match &mut self.nodes[target] {
            Node::Dict(v) => v.extend(pairs),
            Node::Object(o) => o.dict_items.extend(pairs),
            _ => return Err(self.wrong(opcode, "a dict", target)),
        }
        Ok(())
    }

    fn str_leaf(&self, id: usize, opcode: &'static str) -> Result<String, Error> {
        match &self.nodes[id] {
            Node::Leaf(Value::Str(s)) => Ok(s.clone()),
            _ => Err(self.wrong(opcode, "a str", id)),
        }
    }

    /// Runs opcodes up to STOP; the index of the node STOP pops.
    fn run(&mut self) -> Result<usize, Error> {
        loop {
            self.op = self.pos;
            let Some(&code) = self.data.get(self.pos) else {
                return Err(self.err(ErrorKind::NoStop));
            };
            self.pos += 1;
            match code {
                // PROTO
                0x80 => {
                    let version = self.u8("PROTO")?;
                    if version > 5 {
                        return Err(self.err(ErrorKind::UnsupportedProtocol(version)));
                    }
                }
                // FRAME: only a buffering hint, but a frame longer than the stream is a lie.
                0x95 => {
                    let n = self.u64("FRAME")?;
                    let available = (self.data.len() - self.pos) as u64;
                    if n > available {
                        return Err(self.err(ErrorKind::Truncated {
                            what: "FRAME",
                            needed: n,
                            available,
                        }));
                    }
                }
                // STOP
                b'.' => return self.pop("STOP"),
                // MARK
                b'(' => self.marks.push(self.stack.len()),
                b'N' => self.push_leaf(Value::None),
                0x88 => self.push_leaf(Value::Bool(true)),
                0x89 => self.push_leaf(Value::Bool(false)),
                // BININT, BININT1, BININT2
                b'J' => {
                    let v = i32::from_le_bytes(self.array("BININT")?);
                    self.push_leaf(Value::Int(v.into()));
                }
                b'K' => {
                    let v = self.u8("BININT1")?;
                    self.push_leaf(Value::Int(v.into()));
                }
                b'M' => {
                    let v = u16::from_le_bytes(self.array("BININT2")?);
                    self.push_leaf(Value::Int(v.into()));
                }
                // INT (text; protocol 0 writes True/False as 01/00)
                b'I' => {
                    let line = self.text_line("INT")?;
                    let v = match line {
                        "01" => Value::Bool(true),
                        "00" => Value::Bool(false),
                        _ => Value::Int(line.trim().parse().map_err(|_| {
                            self.err(ErrorKind::Malformed(format!("INT argument {line:?} is not a 64-bit integer")))
                        })?),
                    };
                    self.push_leaf(v);
                }
                // LONG (text)
                b'L' => {
                    let line = self.text_line("LONG")?;
                    let digits = line.trim().trim_end_matches('L');
                    let v = digits.parse().map_err(|_| {
                        self.err(ErrorKind::Malformed(format!("LONG argument {line:?} is not a 64-bit integer")))
                    })?;
                    self.push_leaf(Value::Int(v));
                }
                // LONG1, LONG4
                0x8a => {
                    let n = self.u8("LONG1")?;
                    let bytes = self.take(n.into(), "LONG1")?;
                    self.push_leaf(long(bytes));
                }
                0x8b => {
                    let n = self.len_i32("LONG4")?;
                    let bytes = self.take(n, "LONG4")?;
                    self.push_leaf(long(bytes));
                }
                // BINFLOAT (big-endian), FLOAT (text)
                b'G' => {
                    let v = f64::from_be_bytes(self.array("BINFLOAT")?);
                    self.push_leaf(Value::Float(v));
                }
                b'F' => {
                    let line = self.text_line("FLOAT")?;
                    let v = line
                        .trim()
                        .parse()
                        .map_err(|_| self.err(ErrorKind::Malformed(format!("FLOAT argument {line:?} is not a number"))))?;
                    self.push_leaf(Value::Float(v));
                }
                // BINUNICODE, SHORT_BINUNICODE, BINUNICODE8
                b'X' | 0x8c | 0x8d => {
                    let (what, n) = match code {
                        b'X' => ("BINUNICODE", u64::from(self.u32("BINUNICODE")?)),
                        0x8c => ("SHORT_BINUNICODE", u64::from(self.u8("SHORT_BINUNICODE")?)),
                        _ => ("BINUNICODE8", self.u64("BINUNICODE8")?),
                    };
                    let bytes = self.take(n, what)?;
                    let s = self.utf8(bytes, what)?;
                    self.push_leaf(Value::Str(s));
                }
                // BINBYTES, SHORT_BINBYTES, BINBYTES8, BYTEARRAY8, BINSTRING, SHORT_BINSTRING
                b'B' | b'C' | 0x8e | 0x96 | b'T' | b'U' => {
                    let (what, n) = match code {
                        b'B' => ("BINBYTES", u64::from(self.u32("BINBYTES")?)),
                        b'C' => ("SHORT_BINBYTES", u64::from(self.u8("SHORT_BINBYTES")?)),
                        0x8e => ("BINBYTES8", self.u64("BINBYTES8")?),
                        0x96 => ("BYTEARRAY8", self.u64("BYTEARRAY8")?),
                        b'T' => ("BINSTRING", self.len_i32("BINSTRING")?),
                        _ => ("SHORT_BINSTRING", u64::from(self.u8("SHORT_BINSTRING")?)),
                    };
                    let bytes = self.take(n, what)?.to_vec();
                    self.push_leaf(Value::Bytes(bytes));
                }
                b'S' | b'V' => {
                    return Err(self.err(ErrorKind::UnsupportedOpcode {
                        opcode: if code == b'S' { "STRING" } else { "UNICODE" },
                        why: "protocol 0 text strings are not read (Python has written binary strings since protocol 1)",
                    }))
                }
                // EMPTY_TUPLE, TUPLE1-3, TUPLE
                b')' => self.push(Node::Tuple(Vec::new())),
                0x85..=0x87 => {
                    let (what, n) = match code {
                        0x85 => ("TUPLE1", 1),
                        0x86 => ("TUPLE2", 2),
                        _ => ("TUPLE3", 3),
                    };
                    if self.stack.len() < self.floor() + n {
                        return Err(self.err(ErrorKind::StackUnderflow { opcode: what }));
                    }
                    let items = self.stack.split_off(self.stack.len() - n);
                    self.push(Node::Tuple(items));
                }
                b't' => {
                    let items = self.pop_mark("TUPLE")?;
                    self.push(Node::Tuple(items));
                }
                // EMPTY_LIST, LIST, APPEND, APPENDS
                b']' => self.push(Node::List(Vec::new())),
                b'l' => {
                    let items = self.pop_mark("LIST")?;
                    self.push(Node::List(items));
                }
                b'a' => {
                    let v = self.pop("APPEND")?;
                    self.append(vec![v], "APPEND")?;
                }
                b'e' => {
                    let items = self.pop_mark("APPENDS")?;
                    self.append(items, "APPENDS")?;
                }
                // EMPTY_DICT, DICT, SETITEM, SETITEMS
                b'}' => self.push(Node::Dict(Vec::new())),
                b'd' => {
                    let items = self.pop_mark("DICT")?;
                    let pairs = self.pairs(items, "DICT")?;
                    self.push(Node::Dict(pairs));
                }
                b's' => {
                    let v = self.pop("SETITEM")?;
                    let k = self.pop("SETITEM")?;
                    self.set_items(vec![(k, v)], "SETITEM")?;
                }
                b'u' => {
                    let items = self.pop_mark("SETITEMS")?;
                    let pairs = self.pairs(items, "SETITEMS")?;
                    self.set_items(pairs, "SETITEMS")?;
                }
                // EMPTY_SET, ADDITEMS, FROZENSET
                0x8f => self.push(Node::Set(Vec::new())),
                0x90 => {
                    let items = self.pop_mark("ADDITEMS")?;
                    let target = self.top("ADDITEMS")?;
                    match &mut self.nodes[target] {
                        Node::Set(v) => v.extend(items),
                        // A set subclass: Python calls its add() for each item.
                        Node::Object(o) => o.list_items.extend(items),
                        _ => return Err(self.wrong("ADDITEMS", "a set", target)),
                    }
                }
                0x91 => {
                    let items = self.pop_mark("FROZENSET")?;
                    self.push(Node::FrozenSet(items));
                }
                // POP, DUP, POP_MARK
                b'0' => {
                    // Python pops the MARK itself when nothing was pushed after it.
                    if self.stack.len() > self.floor() {
                        self.stack.pop();
                    } else {
                        self.pop_mark("POP")?;
                    }
                }
                b'2' => {
                    let top = self.top("DUP")?;
                    self.stack.push(top);
                }
                b'1' => {
                    self.pop_mark("POP_MARK")?;
                }
                // PUT, BINPUT, LONG_BINPUT, MEMOIZE
                b'p' => {
                    let key = self.text_int("PUT")?;
                    self.memo_put(key, "PUT")?;
                }
                b'q' => {
                    let key = self.u8("BINPUT")?;
                    self.memo_put(key.into(), "BINPUT")?;
                }
                b'r' => {
                    let key = self.u32("LONG_BINPUT")?;
                    self.memo_put(key.into(), "LONG_BINPUT")?;
                }
                0x94 => {
                    let key = self.memo.len() as u64;
                    self.memo_put(key, "MEMOIZE")?;
                }
                // GET, BINGET, LONG_BINGET
                b'g' => {
                    let key = self.text_int("GET")?;
                    self.memo_get(key)?;
                }
                b'h' => {
                    let key = self.u8("BINGET")?;
                    self.memo_get(key.into())?;
                }
                b'j' => {
                    let key = self.u32("LONG_BINGET")?;
                    self.memo_get(key.into())?;
                }
                // GLOBAL, STACK_GLOBAL: a name only; nothing is imported or looked up.
                b'c' => {
                    let module = self.text_line("GLOBAL")?;
                    let name = self.text_line("GLOBAL")?;
                    let v = self.global(module, name);
                    self.push_leaf(v);
                }
                0x93 => {
                    let name = self.pop("STACK_GLOBAL")?;
                    let module = self.pop("STACK_GLOBAL")?;
                    let (module, name) = (self.str_leaf(module, "STACK_GLOBAL")?, self.str_leaf(name, "STACK_GLOBAL")?);
                    let v = self.global(&module, &name);
                    self.push_leaf(v);
                }
                // REDUCE, NEWOBJ, NEWOBJ_EX, INST, OBJ: recorded, never called.
                b'R' => {
                    let args = self.pop("REDUCE")?;
                    let callable = self.pop("REDUCE")?;
                    self.object("REDUCE", callable, args, None);
                }
                0x81 => {
                    let args = self.pop("NEWOBJ")?;
                    let class = self.pop("NEWOBJ")?;
                    self.object("NEWOBJ", class, args, None);
                }
                0x92 => {
                    let kwargs = self.pop("NEWOBJ_EX")?;
                    let args = self.pop("NEWOBJ_EX")?;
                    let class = self.pop("NEWOBJ_EX")?;
                    self.object("NEWOBJ_EX", class, args, Some(kwargs));
                }
                b'i' => {
                    let module = self.text_line("INST")?;
                    let name = self.text_line("INST")?;
                    let class = self.global(module, name);
                    let items = self.pop_mark("INST")?;
                    let class = self.node(Node::Leaf(class));
                    let args = self.node(Node::Tuple(items));
                    self.object("INST", class, args, None);
                }
                b'o' => {
                    let mut items = self.pop_mark("OBJ")?;
                    if items.is_empty() {
                        return Err(self.err(ErrorKind::StackUnderflow { opcode: "OBJ" }));
                    }
                    let class = items.remove(0);
                    let args = self.node(Node::Tuple(items));
                    self.object("OBJ", class, args, None);
                }
                // BUILD
                b'b' => {
                    let state = self.pop("BUILD")?;
                    let target = self.top("BUILD")?;
                    let op = self.op;
                    match &mut self.nodes[target] {
                        Node::Object(o) if o.state.is_none() => o.state = Some(state),
                        Node::Object(_) => {
                            return Err(Error::at(
                                op as u64,
                                ErrorKind::Malformed("a second BUILD on the same object".into()),
                            ))
                        }
                        _ => return Err(self.wrong("BUILD", "an object", target)),
                    }
                }
                // PERSID, BINPERSID
                b'P' => {
                    let pid = self.text_line("PERSID")?.to_owned();
                    let pid = self.node(Node::Leaf(Value::Str(pid)));
                    self.push(Node::PersistentId(pid));
                }
                b'Q' => {
                    let pid = self.pop("BINPERSID")?;
                    self.push(Node::PersistentId(pid));
                }
                // READONLY_BUFFER only marks the buffer on the stack read-only.
                0x98 => {
                    self.top("READONLY_BUFFER")?;
                }
                0x97 => {
                    return Err(self.err(ErrorKind::UnsupportedOpcode {
                        opcode: "NEXT_BUFFER",
                        why: "out-of-band buffers live outside the stream",
                    }))
                }
                0x82..=0x84 => {
                    return Err(self.err(ErrorKind::UnsupportedOpcode {
                        opcode: "EXT",
                        why: "extension codes need the writer's copyreg registry",
                    }))
                }
                other => return Err(self.err(ErrorKind::UnknownOpcode(other))),
            }
        }
    }
}

/// An integer from LONG1/LONG4's little-endian two's-complement bytes.
fn long(bytes: &[u8]) -> Value {
    let negative = bytes.last().is_some_and(|&b| b & 0x80 != 0);
    let fill = if negative { 0xff } else { 0 };
    // Fits in i64 when everything past byte 8 is sign extension of byte 8's top bit.
    let (low, high) = bytes.split_at(bytes.len().min(8));
    let low_negative = low.last().is_some_and(|&b| b & 0x80 != 0);
    if high.iter().all(|&b| b == fill) && (high.is_empty() || low_negative == negative) {
        let mut a = [fill; 8];
        a[..low.len()].copy_from_slice(low);
        Value::Int(i64::from_le_bytes(a))
    } else {
        Value::BigInt(bytes.to_vec())
    }
}

struct Builder<'n> {
    nodes: &'n [Node],
    offsets: &'n [u64],
    /// Nodes being built above the current one: meeting one again is a cycle.
    on_path: Vec<bool>,
    /// Nodes built at least once: building them again is a copy, charged to the budget.
    seen: Vec<bool>,
    spent: u64,
    budget: u64,
}

impl Builder<'_> {
    fn build(&mut self, id: usize, depth: usize, hooks: &mut dyn Hooks) -> Result<Value, Error> {
        let at = self.offsets[id];
        if depth > MAX_DEPTH {
            return Err(Error::at(at, ErrorKind::TooDeep(MAX_DEPTH)));
        }
        if self.on_path[id] {
            return Err(Error::at(at, ErrorKind::Cyclic(at)));
        }
        // Through a copy of the slice reference, so `node` borrows the arena, not `self`.
        let nodes = self.nodes;
        let node = &nodes[id];
        if self.seen[id] {
            let payload = match node {
                Node::Leaf(Value::Str(s)) => s.len(),
                Node::Leaf(Value::Bytes(b) | Value::BigInt(b)) => b.len(),
                _ => 0,
            };
            self.spent += (std::mem::size_of::<Value>() + payload) as u64;
            if self.spent > self.budget {
                return Err(Error::at(
                    at,
                    ErrorKind::TooLarge {
                        what: "the values shared through the memo, copied out",
                        limit: self.budget,
                    },
                ));
            }
        }
        self.seen[id] = true;
        self.on_path[id] = true;
        let depth = depth + 1;
        let value = match node {
            Node::Leaf(v) => v.clone(),
            Node::List(items) => Value::List(self.all(items, depth, hooks)?),
            Node::Tuple(items) => Value::Tuple(self.all(items, depth, hooks)?),
            Node::Set(items) => Value::Set(self.all(items, depth, hooks)?),
            Node::FrozenSet(items) => Value::FrozenSet(self.all(items, depth, hooks)?),
            Node::Dict(pairs) => Value::Dict(self.all_pairs(pairs, depth, hooks)?),
            Node::PersistentId(pid) => {
                let pid = self.build(*pid, depth, hooks)?;
                hooks.persistent_load(pid).map_err(|k| Error::at(at, k))?
            }
            Node::Object(o) => {
                let callable = self.build(o.callable, depth, hooks)?;
                let args = match self.build(o.args, depth, hooks)? {
                    Value::Tuple(args) => args,
                    other => {
                        return Err(Error::at(
                            at,
                            ErrorKind::WrongType {
                                opcode: o.opcode,
                                expected: "an argument tuple",
                                found: other.kind(),
                            },
                        ))
                    }
                };
                let kwargs = match o.kwargs {
                    None => Vec::new(),
                    Some(k) => match self.build(k, depth, hooks)? {
                        Value::Dict(pairs) => pairs,
                        other => {
                            return Err(Error::at(
                                at,
                                ErrorKind::WrongType {
                                    opcode: o.opcode,
                                    expected: "a keyword-argument dict",
                                    found: other.kind(),
                                },
                            ))
                        }
                    },
                };
                let state = match o.state {
                    Some(s) => Some(self.build(s, depth, hooks)?),
                    None => None,
                };
                let object = Object {
                    callable,
                    args,
                    kwargs,
                    state,
                    list_items: self.all(&o.list_items, depth, hooks)?,
                    dict_items: self.all_pairs(&o.dict_items, depth, hooks)?,
                    offset: at,
                };
                hooks.call(object).map_err(|k| Error::at(at, k))?
            }
        };
        self.on_path[id] = false;
        Ok(value)
    }

    fn all(
        &mut self,
        ids: &[usize],
        depth: usize,
        hooks: &mut dyn Hooks,
    ) -> Result<Vec<Value>, Error> {
        ids.iter().map(|&i| self.build(i, depth, hooks)).collect()
    }

    fn all_pairs(
        &mut self,
        pairs: &[(usize, usize)],
        depth: usize,
        hooks: &mut dyn Hooks,
    ) -> Result<Vec<(Value, Value)>, Error> {
        pairs
            .iter()
            .map(|&(k, v)| Ok((self.build(k, depth, hooks)?, self.build(v, depth, hooks)?)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_keeps_64_bit_values_as_ints_and_larger_ones_as_bytes() {
        assert_eq!(long(&[]), Value::Int(0));
        assert_eq!(long(&[0xff]), Value::Int(-1));
        assert_eq!(long(&[0x80, 0x00]), Value::Int(128));
        assert_eq!(
            long(&[0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x7f]),
            Value::Int(i64::MAX)
        );
        assert_eq!(long(&[0, 0, 0, 0, 0, 0, 0, 0x80]), Value::Int(i64::MIN));
        // A non-minimal encoding of -1 still fits.
        assert_eq!(long(&[0xff; 10]), Value::Int(-1));
        // 2^63 needs a ninth byte to stay positive.
        let two_63 = [0, 0, 0, 0, 0, 0, 0, 0x80, 0];
        assert_eq!(long(&two_63), Value::BigInt(two_63.to_vec()));
        // -2^63 - 1 needs a ninth byte to stay negative.
        let below_min = [0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x7f, 0xff];
        assert_eq!(long(&below_min), Value::BigInt(below_min.to_vec()));
    }
}
