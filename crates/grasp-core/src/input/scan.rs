//! The scanner: the plain native line read into a [`FrameRecord`] in one pass, the
//! first way a JSON line is read. It takes only the keys `frame`, `t`, `objects` and
//! `relations` and the keys of objects and relations, each once; no null, no escape,
//! no other key, a box of four numbers. It declines (`None`) anything else, which
//! serde_json then reads into the record, so it changes nothing but speed: on the
//! lines it takes it must fill the record serde_json fills (the fuzz check compares
//! the two). Numbers are held as serde_json holds them (a non-negative integer as
//! `U64`, a negative one as `I64`, `-0` and any other number as a float); floats are
//! the correctly rounded value of the text, as serde_json's `float_roundtrip` parse
//! reads it.
//!
//! It stays because it pays: on the stream bench's lines serde_json's generic
//! deserialization costs about twice the instructions of the whole scanner (the
//! module docs of [`input`](super) give the figures).

use super::record::{
    BoxRecord, FrameRecord, ObjectRecord, Raw, RelationRecord, ScoresRecord, Text,
};

struct Cur<'a> {
    text: &'a str,
    b: &'a [u8],
    i: usize,
}

impl<'a> Cur<'a> {
    /// Skips white space. Every byte after it is above `b' '` (the usual case: one
    /// compare), or is one of the four, or a control character that ends the skip.
    #[inline(always)]
    fn ws(&mut self) {
        while let Some(&c) = self.b.get(self.i) {
            if c > b' ' || !matches!(c, b' ' | b'\t' | b'\n' | b'\r') {
                break;
            }
            self.i += 1;
        }
    }
    fn peek(&mut self) -> Option<u8> {
        self.ws();
        self.b.get(self.i).copied()
    }
    fn eat(&mut self, c: u8) -> Option<()> {
        (self.peek()? == c).then(|| self.i += 1)
    }
    /// `,` (true) or the closing `end` (false).
    fn next(&mut self, end: u8) -> Option<bool> {
        match self.peek()? {
            b',' => {
                self.i += 1;
                Some(true)
            }
            c if c == end => {
                self.i += 1;
                Some(false)
            }
            _ => None,
        }
    }
    /// Whether the container just opened closes at once with `end` (eaten then).
    fn empty(&mut self, end: u8) -> Option<bool> {
        let e = self.peek()? == end;
        if e {
            self.i += 1;
        }
        Some(e)
    }
    /// Which of `names` the key is (its bytes compared in place, closing quote
    /// included), and its colon; `None` for any other key. The first byte rules out
    /// most names, so a key costs a compare per name before the one it is.
    #[inline(always)]
    fn key(&mut self, names: &[&str]) -> Option<usize> {
        self.eat(b'"')?;
        let rest = &self.b[self.i..];
        let first = *rest.first()?;
        let k = names.iter().position(|n| {
            let n = n.as_bytes();
            n[0] == first && rest.len() > n.len() && rest[n.len()] == b'"' && rest.starts_with(n)
        })?;
        self.i += names[k].len() + 1;
        self.eat(b':')?;
        Some(k)
    }
    /// A JSON number, read in one pass: where its text is, and what the pass learned
    /// of its value ([`Num`]).
    #[inline(always)]
    fn num(&mut self) -> Option<Num> {
        self.ws();
        let (b, s) = (self.b, self.i);
        // The digits, integer and fraction, as one integer (it wraps past 19 digits,
        // and is then not used).
        let mut m = 0u64;
        // (An eight-byte window for the digits, as `grasp track` reads its columns,
        // cost more instructions than this loop on the short numbers of a line, and
        // no time that showed.)
        let mut digits = |i: &mut usize| {
            let from = *i;
            while let Some(&c @ b'0'..=b'9') = b.get(*i) {
                m = m.wrapping_mul(10).wrapping_add(u64::from(c - b'0'));
                *i += 1;
            }
            *i - from
        };
        let mut i = s;
        let neg = b.get(i) == Some(&b'-');
        if neg {
            i += 1;
        }
        let mut count = match b.get(i)? {
            b'0' => {
                i += 1;
                1
            }
            b'1'..=b'9' => digits(&mut i),
            _ => return None,
        };
        let integer = !matches!(b.get(i), Some(b'.' | b'e' | b'E'));
        let plain = !neg && integer;
        let mut frac = 0;
        if b.get(i) == Some(&b'.') {
            i += 1;
            frac = digits(&mut i);
            if frac == 0 {
                return None;
            }
            count += frac;
        }
        // The exponent, when it has at most three digits.
        let mut exp = Some(0i32);
        if let Some(b'e' | b'E') = b.get(i) {
            i += 1;
            let neg_exp = match b.get(i) {
                Some(b'-') => {
                    i += 1;
                    true
                }
                Some(b'+') => {
                    i += 1;
                    false
                }
                _ => false,
            };
            let from = i;
            let mut x = 0i32;
            while let Some(&c @ b'0'..=b'9') = b.get(i) {
                if i - from < 3 {
                    x = x * 10 + i32::from(c - b'0');
                }
                i += 1;
            }
            if i == from {
                return None;
            }
            exp = (i - from <= 3).then_some(if neg_exp { -x } else { x });
        }
        self.i = i;
        Some(Num {
            span: s..i,
            plain,
            integer,
            neg,
            // 19 digits are below 2^64, so the integer did not wrap.
            digits: (count <= 19).then_some(m),
            exp: exp.map(|x| i64::from(x) - frac as i64),
        })
    }
    /// A finite float, as serde_json's parse gives it.
    #[cfg(test)]
    fn f64(&mut self) -> Option<f64> {
        let n = self.num()?;
        let x = match n.exact() {
            Some(x) => x,
            None => self.text[n.span].parse().ok()?,
        };
        x.is_finite().then_some(x)
    }

    /// A number as serde_json holds it: `U64` for a non-negative integer that fits,
    /// `I64` for a negative one, a float for the rest (`-0`, integers past the range,
    /// fractions, exponents). `None` for what serde_json refuses (out of range).
    #[inline(always)]
    fn raw(&mut self) -> Option<Raw> {
        let n = self.num()?;
        if n.plain {
            if let Some(u) = n.int() {
                return Some(Raw::U64(u));
            }
        }
        if n.integer {
            let text = &self.text[n.span.clone()];
            // serde_json: digits gathered into a u64, a float past it; a negative
            // integer is an i64 unless that would be `-0` or wrap.
            let digits = if n.neg { &text[1..] } else { text };
            return Some(match (digits.parse::<u64>(), n.neg) {
                (Ok(u), false) => Raw::U64(u),
                (Ok(u), true) => {
                    let neg = (u as i64).wrapping_neg();
                    if neg >= 0 {
                        Raw::F64(-(u as f64))
                    } else {
                        Raw::I64(neg)
                    }
                }
                (Err(_), _) => Raw::float(text.parse().ok()?),
            })
            .filter(|r| *r != Raw::Null);
        }
        let x = match n.exact() {
            Some(x) => x,
            None => self.text[n.span].parse().ok()?,
        };
        x.is_finite().then_some(Raw::F64(x))
    }

    /// A string as a record field: where it lies in the line, which becomes the
    /// record's text.
    fn text(&mut self) -> Option<Text> {
        self.eat(b'"')?;
        let start = self.i;
        let n = self.b[start..]
            .iter()
            .position(|&c| c == b'"' || c == b'\\' || c < 0x20)?;
        if self.b[start + n] != b'"' {
            return None;
        }
        self.i = start + n + 1;
        // The line is below 4 GiB (checked once), and the quotes are ASCII: the range
        // is on character boundaries.
        Some(Text::at(start, start + n))
    }
}

/// A JSON number's place in the line and what [`Cur::num`] learned of it on the way:
/// its value is `digits · 10^exp`, negated when `neg`.
struct Num {
    /// Its text (ASCII, so on character boundaries).
    span: std::ops::Range<usize>,
    /// A non-negative integer: no sign, point or exponent.
    plain: bool,
    /// An integer: no point or exponent.
    integer: bool,
    /// A minus sign.
    neg: bool,
    /// Its digits, integer and fraction, as one integer, when there are at most 19.
    digits: Option<u64>,
    /// The power of ten of `digits`, when the exponent has at most three digits.
    exp: Option<i64>,
}

impl Num {
    /// Its value when it is plain and has at most 19 digits (so below 2^64).
    fn int(&self) -> Option<u64> {
        self.digits.filter(|_| self.plain)
    }

    /// Its value when Clinger's fast path gives it ([`exact_f64`]); worked out only
    /// for a float, not for the ids and counts read as integers.
    fn exact(&self) -> Option<f64> {
        exact_f64(self.neg, self.digits?, self.exp?)
    }
}

/// The double nearest to `m · 10^e` (negated when `neg`) when `m` is at most 2^53
/// and `e` within ±22: then both are exact doubles and one multiplication or
/// division rounds correctly (Clinger's fast path), the value `str::parse` gives at
/// several times the cost. `None` for the other numbers.
fn exact_f64(neg: bool, m: u64, e: i64) -> Option<f64> {
    const POW10: [f64; 23] = [
        1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
        1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
    ];
    if m > 1 << 53 || !(-22..=22).contains(&e) {
        return None;
    }
    let x = m as f64;
    let x = if e < 0 {
        x / POW10[e.unsigned_abs() as usize]
    } else {
        x * POW10[e as usize]
    };
    Some(if neg { -x } else { x })
}

/// Reads the plain JSON at `start..end` of `line` into `rec` (cleared first), its
/// strings as ranges of `line`, which is to become the record's text
/// ([`FrameRecord::set_text`]); `None` declines it, and `rec` is then to be cleared
/// and read another way.
pub(super) fn line(line: &str, start: usize, end: usize, rec: &mut FrameRecord) -> Option<()> {
    rec.clear();
    // Ranges of the line are `u32`s.
    if end > u32::MAX as usize {
        return None;
    }
    let text = line.get(..end)?;
    let mut c = Cur {
        text,
        b: text.as_bytes(),
        i: start,
    };
    let mut seen = 0u32;
    c.eat(b'{')?;
    rec.kind = Raw::Object;
    if !c.empty(b'}')? {
        loop {
            match c.key(&["frame", "t", "objects", "relations"])? {
                0 => {
                    once(&mut seen, 0)?;
                    rec.frame = c.raw()?;
                }
                1 => {
                    once(&mut seen, 1)?;
                    rec.t = c.raw()?;
                }
                2 => {
                    once(&mut seen, 2)?;
                    objects(&mut c, rec)?;
                    rec.objects = Raw::Array;
                }
                3 => {
                    once(&mut seen, 3)?;
                    relations(&mut c, rec)?;
                    rec.relations = Raw::Array;
                }
                _ => return None,
            }
            if !c.next(b'}')? {
                break;
            }
        }
    }
    c.ws();
    (c.i == c.b.len()).then_some(())
}

/// `None` for a key seen before.
fn once(seen: &mut u32, k: u32) -> Option<()> {
    let first = *seen & (1 << k) == 0;
    *seen |= 1 << k;
    first.then_some(())
}

fn objects(c: &mut Cur, rec: &mut FrameRecord) -> Option<()> {
    c.eat(b'[')?;
    if c.empty(b']')? {
        return Some(());
    }
    loop {
        let mut o = ObjectRecord {
            kind: Raw::Object,
            ..ObjectRecord::default()
        };
        let mut seen = 0;
        c.eat(b'{')?;
        if !c.empty(b'}')? {
            loop {
                match c.key(&["id", "label", "box", "score"])? {
                    0 => {
                        once(&mut seen, 0)?;
                        o.id = c.raw()?;
                    }
                    1 => {
                        once(&mut seen, 1)?;
                        o.label = Raw::Str(c.text()?);
                    }
                    2 => {
                        once(&mut seen, 2)?;
                        c.eat(b'[')?;
                        let x1 = c.raw()?;
                        c.eat(b',')?;
                        let y1 = c.raw()?;
                        c.eat(b',')?;
                        let x2 = c.raw()?;
                        c.eat(b',')?;
                        let y2 = c.raw()?;
                        c.eat(b']')?;
                        o.bbox = BoxRecord::corners([x1, y1, x2, y2]);
                    }
                    3 => {
                        once(&mut seen, 3)?;
                        o.score = c.raw()?;
                    }
                    _ => return None,
                }
                if !c.next(b'}')? {
                    break;
                }
            }
        }
        rec.objs.push(o);
        if !c.next(b']')? {
            return Some(());
        }
    }
}

fn relations(c: &mut Cur, rec: &mut FrameRecord) -> Option<()> {
    c.eat(b'[')?;
    if c.empty(b']')? {
        return Some(());
    }
    loop {
        let mut r = RelationRecord {
            kind: Raw::Object,
            ..RelationRecord::default()
        };
        let mut seen = 0;
        c.eat(b'{')?;
        if !c.empty(b'}')? {
            loop {
                let keys = ["subject", "object", "scores", "predicate", "score", "layer"];
                match c.key(&keys)? {
                    0 => {
                        once(&mut seen, 0)?;
                        r.subject = c.raw()?;
                    }
                    1 => {
                        once(&mut seen, 1)?;
                        r.object = c.raw()?;
                    }
                    2 => {
                        once(&mut seen, 2)?;
                        r.scores = scores(c, rec)?;
                    }
                    3 => {
                        once(&mut seen, 3)?;
                        r.predicate = Raw::Str(c.text()?);
                    }
                    4 => {
                        once(&mut seen, 4)?;
                        r.score = c.raw()?;
                    }
                    5 => {
                        once(&mut seen, 5)?;
                        r.layer = Raw::Str(c.text()?);
                    }
                    _ => return None,
                }
                if !c.next(b'}')? {
                    break;
                }
            }
        }
        rec.rels.push(r);
        if !c.next(b']')? {
            return Some(());
        }
    }
}

/// A distribution: name to score, or an array of scores.
fn scores(c: &mut Cur, rec: &mut FrameRecord) -> Option<ScoresRecord> {
    match c.peek()? {
        b'{' => {
            c.i += 1;
            let start = rec.dist.len() as u32;
            if !c.empty(b'}')? {
                loop {
                    let k = c.text()?;
                    c.eat(b':')?;
                    let x = c.raw()?;
                    rec.dist.push((k, x));
                    if !c.next(b'}')? {
                        break;
                    }
                }
            }
            Some(ScoresRecord::Map(start, rec.dist.len() as u32))
        }
        b'[' => {
            c.i += 1;
            let start = rec.arr.len() as u32;
            if !c.empty(b']')? {
                loop {
                    let x = c.raw()?;
                    rec.arr.push(x);
                    if !c.next(b']')? {
                        break;
                    }
                }
            }
            Some(ScoresRecord::Array(start, rec.arr.len() as u32))
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::{Cur, Raw};
    use crate::input::FrameRecord;

    const HEADER: &str = r#"{"header": {"fps": 10, "predicates": ["on", "near"]}}"#;

    /// Where a line's JSON is, white space trimmed.
    fn trimmed(line: &str) -> (usize, usize) {
        let t = line.trim();
        let start = t.as_ptr() as usize - line.as_ptr() as usize;
        (start, start + t.len())
    }

    /// The scanner takes plain lines, numbers written every JSON way among them, and
    /// fills the record serde_json fills (the fuzz check compares the frames read both
    /// ways); it declines the rest.
    #[test]
    fn scanner_fills_what_serde_json_fills() {
        let taken = [
            r#"{"frame": 1, "t": 0.1, "objects": [{"id": 1, "label": "cup", "box": [-0, 1e2, 1E+2, 1.5e300], "score": 0.30000000000000004}, {"id": 18446744073709551615, "label": "b", "box": [0.1, 0.2, 12345678901234567890123, 3e22]}], "relations": [{"subject": 1, "object": 18446744073709551615, "scores": {"on": 1e-400, "near": 1, "in": 0.0}}, {"subject": 1, "object": 18446744073709551615, "scores": [0.25, 5e-1]}]}"#,
            r#"{"frame":2.0,"objects":[{"id":-0,"label":"a","box":[0,0,1,1]},{"id":3.0,"label":"b","box":[0,0,1,1],"score":1}],"relations":[{"subject":3e0,"object":0,"predicate":"on","layer":"part-whole","score":0}]}"#,
            " {\t\"frame\" : 18446744073709551616 , \"objects\" : [ ] , \"relations\" : [ ] } ",
            r#"{"frame": 9007199254740993, "t": 123456789012345678901234567890, "objects": [{"label": "x", "box": [1, 2, 3, 4]}], "relations": [{"subject": 0, "object": 0.0, "predicate": "on"}]}"#,
            r#"{"objects": [{"label": "x", "box": [1, 2, 3, 4]}], "frame": 4}"#,
            r#"{"frame": -5, "objects": [{"id": -9223372036854775808, "label": "x", "box": [1, 2, 3, 4]}, {"id": -9223372036854775809, "label": "", "box": [-1, -2, -3, -4]}]}"#,
            r#"{"frame": 1, "objects": [{"label": "a", "box": [0, 0, 1, 1]}], "relations": [{"subject": 0, "object": 1, "scores": {"on": 2, "on": 0.5}}]}"#,
        ];
        for line in taken {
            let mut scanned = FrameRecord::default();
            let (start, end) = trimmed(line);
            assert!(
                super::line(line, start, end, &mut scanned).is_some(),
                "declined: {line}"
            );
            scanned.set_text(line.to_owned());
            let mut de = serde_json::Deserializer::from_str(line);
            let mut filled = FrameRecord::default();
            filled.fill(&mut de).unwrap();
            de.end().unwrap();
            assert_eq!(scanned.resolved(), filled.resolved(), "{line}");
            let input = format!("{HEADER}\n{line}\n");
            crate::fuzzing::frames(&[&[1u8][..], input.as_bytes()].concat());
        }
        let declined = [
            r#"{"frame": 1, "objects": [], "extra": 1}"#,
            r#"{"frame": 1, "objects": [{"label": "c\u0075p", "box": [0, 0, 1, 1]}]}"#,
            r#"{"frame": 1, "objects": [{"label": "cup", "box": [0, 0, 1, 1], "score": null}]}"#,
            r#"{"frame": 1, "objects": [{"label": "cup", "box": [0, 0, 1, 1, 2]}]}"#,
            r#"{"frame": 1, "objects": [{"label": "cup", "box": [01, 0, 1, 1]}]}"#,
            r#"{"frame": 1, "objects": [{"label": "cup", "box": [1., 0, 1, 1]}]}"#,
            r#"{"frame": 1, "objects": [{"label": "cup", "box": [0, 0, 1, 1e999]}]}"#,
            r#"{"frame": 1e999, "objects": []}"#,
            r#"{"frame": 1, "objects": [], }"#,
            r#"{"frame": 1, "frame": 2, "objects": []}"#,
            r#"{"frame": 1, "objects": []} x"#,
            "{\"frame\": 1, \"objects\": [{\"label\": \"a\u{1}b\", \"box\": [0, 0, 1, 1]}]}",
        ];
        for line in declined {
            let (start, end) = trimmed(line);
            assert!(
                super::line(line, start, end, &mut FrameRecord::default()).is_none(),
                "taken: {line}"
            );
            let input = format!("{HEADER}\n{line}\n");
            crate::fuzzing::frames(&[&[1u8][..], input.as_bytes()].concat());
        }
    }

    /// The number serde_json reads from `text` as a record holds it (`None`: refused).
    fn serde_raw(text: &str) -> Option<Raw> {
        let v: serde_json::Value = serde_json::from_str(text).ok()?;
        let n = v.as_number()?;
        Some(match (n.as_u64(), n.as_i64()) {
            (Some(u), _) => Raw::U64(u),
            (None, Some(i)) => Raw::I64(i),
            _ => Raw::F64(n.as_f64()?),
        })
    }

    /// Bit-for-bit equality of two fields (a float's sign of zero included).
    fn same(a: Option<Raw>, b: Option<Raw>) -> bool {
        match (a, b) {
            (Some(Raw::F64(x)), Some(Raw::F64(y))) => x.to_bits() == y.to_bits(),
            (a, b) => a == b,
        }
    }

    /// Where a JSON number's text ends and whether it is plain, as the scanner read it
    /// before it learned the value on the way (two passes: this, then `str::parse`).
    fn reference_end(b: &[u8]) -> Option<(usize, bool)> {
        let digits = |mut i: usize| {
            while let Some(b'0'..=b'9') = b.get(i) {
                i += 1;
            }
            i
        };
        let mut i = 0;
        if b.first() == Some(&b'-') {
            i += 1;
        }
        match b.get(i)? {
            b'0' => i += 1,
            b'1'..=b'9' => i = digits(i + 1),
            _ => return None,
        }
        let plain = b[0] != b'-' && !matches!(b.get(i), Some(b'.' | b'e' | b'E'));
        if b.get(i) == Some(&b'.') {
            let d = digits(i + 1);
            if d == i + 1 {
                return None;
            }
            i = d;
        }
        if let Some(b'e' | b'E') = b.get(i) {
            i += 1;
            if let Some(b'+' | b'-') = b.get(i) {
                i += 1;
            }
            let d = digits(i);
            if d == i {
                return None;
            }
            i = d;
        }
        Some((i, plain))
    }

    fn cur(t: &str) -> Cur<'_> {
        Cur {
            text: t,
            b: t.as_bytes(),
            i: 0,
        }
    }

    /// The one-pass number reader against the two-pass one: the same end, the same
    /// plainness, the value `str::parse` gives (bit for bit) as a float, and the field
    /// serde_json's parse gives (`U64`, `I64` or `F64`, bit for bit), on numbers and on
    /// text that is almost one.
    #[test]
    fn numbers_read_as_parse_reads_them() {
        let mut texts: Vec<String> = [
            "0",
            "-0",
            "-0.0",
            "0.1",
            "0.3",
            "1e22",
            "1e23",
            "9007199254740992",
            "9007199254740993",
            "123.456",
            "1.5e-22",
            "4.9e-324",
            "1E+2",
            "12345678.9e-5",
            "0.000000000000000000001",
            "-17.25",
            "184.4",
            "271.8",
            "0.95",
            "1e0001",
            "1e999",
            "1e-999",
            "18446744073709551615",
            "18446744073709551616",
            "9999999999999999999",
            "99999999999999999999",
            "1234567890123456789.5",
            "012",
            "1.",
            ".5",
            "-",
            "1e",
            "1e+",
            "--1",
            "",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        for i in 0..20_000u32 {
            texts.push(format!("{}.{}", i / 10, i % 10));
            texts.push(format!("{}", f64::from(i) * 0.37 + 0.013));
            texts.push(format!("{}e-{}", i, i % 30));
        }
        // Random strings over the characters of a number, and its neighbours.
        let alphabet = b"0123456789.-+eE, x";
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..100_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let len = (x % 28) as usize;
            let t: String = (0..len)
                .map(|k| {
                    let r = x.rotate_left(k as u32 * 5) ^ (k as u64).wrapping_mul(0x2545_f491);
                    alphabet[(r % alphabet.len() as u64) as usize] as char
                })
                .collect();
            texts.push(t);
        }
        // Digit runs of every length to 25 with a point, an exponent or other bytes
        // after them.
        for len in 0..=25usize {
            for k in 0..40u64 {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                let run: String = (0..len)
                    .map(|j| char::from(b'0' + ((x >> (j % 60)) % 10) as u8))
                    .collect();
                let tail =
                    ["", ".5", "e7", ",", "}", ".25e-3", "x", " ", "/", ":"][(k % 10) as usize];
                // Bare, and with the rest of a line after it.
                for rest in ["", ", \"score\": 0.8}]}"] {
                    texts.push(format!("{run}{tail}{rest}"));
                    texts.push(format!("1.{run}{tail}{rest}"));
                    texts.push(format!("-{run}{tail}{rest}"));
                }
            }
        }
        let mut exact = 0;
        for t in &texts {
            // The scanner skips white space before a value.
            let ws = t.len() - t.trim_start_matches([' ', '\t', '\n', '\r']).len();
            let want = reference_end(&t.as_bytes()[ws..]);
            let got = cur(t).num();
            assert_eq!(
                got.as_ref().map(|n| (n.span.len(), n.plain)),
                want,
                "end and plainness of {t:?}"
            );
            let Some((end, plain)) = want else {
                assert!(cur(t).f64().is_none() && cur(t).raw().is_none(), "{t:?}");
                continue;
            };
            let text = &t[ws..ws + end];
            let n = got.unwrap();
            if let Some(v) = n.exact() {
                assert_eq!(v.to_bits(), text.parse::<f64>().unwrap().to_bits(), "{t:?}");
                exact += 1;
            }
            if let Some(u) = n.int() {
                assert_eq!(Some(u), text.parse::<u64>().ok(), "{t:?}");
            }
            let f = text.parse::<f64>().ok().filter(|v| v.is_finite());
            assert_eq!(cur(t).f64().map(f64::to_bits), f.map(f64::to_bits), "{t:?}");
            let _ = plain;
            let (got, want) = (cur(t).raw(), serde_raw(text));
            assert!(same(got, want), "{t:?}: {got:?}, serde_json {want:?}");
        }
        // The fast path answers the usual numbers.
        assert!(exact > 60_000, "{exact} numbers by the fast path");
        assert!(cur("184.4").num().unwrap().exact().is_some());
        assert!(cur("9007199254740993").num().unwrap().exact().is_none());
        assert!(cur("1e23").num().unwrap().exact().is_none());
    }
}
