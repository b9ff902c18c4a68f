//! The fast path's first tier: a scanner of the plain native line only — the keys
//! `frame`, `t`, `objects` and `relations` and the keys of objects and relations,
//! each once; no null, no escape, no other key. It fills the same [`Scratch`] as the
//! serde seeds and declines (`None`) anything else, which then goes to the seeds, so
//! it changes nothing but speed: on the lines it takes, it must read what the seeds
//! read. Floats are Rust's correctly rounded parse of the JSON number's text, as
//! serde_json's `float_roundtrip` parse is; integers as serde_json reads them.

use super::{Line, Obj, Opt, Rel, Scores, Scratch, Span};
use serde_json::Number;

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
    /// A string without escapes or control characters.
    fn str(&mut self) -> Option<Span> {
        self.eat(b'"')?;
        let start = self.i;
        let n = self.b[start..]
            .iter()
            .position(|&c| c == b'"' || c == b'\\' || c < 0x20)?;
        if self.b[start + n] != b'"' {
            return None;
        }
        self.i = start + n + 1;
        Some(Span {
            start,
            end: start + n,
        })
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
        let plain = !neg && !matches!(b.get(i), Some(b'.' | b'e' | b'E'));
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
            neg,
            // 19 digits are below 2^64, so the integer did not wrap.
            digits: (count <= 19).then_some(m),
            exp: exp.map(|x| i64::from(x) - frac as i64),
        })
    }
    fn f64(&mut self) -> Option<f64> {
        let n = self.num()?;
        let x = match n.exact() {
            Some(x) => x,
            None => self.text[n.span].parse().ok()?,
        };
        x.is_finite().then_some(x)
    }
    /// A number as serde_json holds it: a u64 when it is a plain integer that fits,
    /// else a float (a negative integer's `I64` reads the same in `uint_of`).
    fn number(&mut self) -> Option<Number> {
        let n = self.num()?;
        if let Some(u) = n.int() {
            return Some(Number::from(u));
        }
        let text = &self.text[n.span];
        if n.plain {
            if let Ok(u) = text.parse::<u64>() {
                return Some(Number::from(u));
            }
        }
        Number::from_f64(text.parse().ok()?)
    }
}

/// A JSON number's place in the line and what [`Cur::num`] learned of it on the way:
/// its value is `digits · 10^exp`, negated when `neg`.
struct Num {
    /// Its text (ASCII, so on character boundaries).
    span: std::ops::Range<usize>,
    /// A non-negative integer: no sign, point or exponent.
    plain: bool,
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

/// Reads a plain line into `sc` (cleared by the caller); `None` declines it.
pub(super) fn line(text: &str, sc: &mut Scratch) -> Option<Line> {
    let mut c = Cur {
        text,
        b: text.as_bytes(),
        i: 0,
    };
    let mut line = Line::default();
    let mut seen = 0u32;
    c.eat(b'{')?;
    if !c.empty(b'}')? {
        loop {
            match c.key(&["frame", "t", "objects", "relations"])? {
                0 => {
                    once(&mut seen, 0)?;
                    line.frame = Opt::Val(c.number()?);
                }
                1 => {
                    once(&mut seen, 1)?;
                    line.t = Opt::Val(c.f64()?);
                }
                2 => {
                    once(&mut seen, 2)?;
                    objects(&mut c, sc)?;
                    line.objects = Opt::Val(());
                }
                3 => {
                    once(&mut seen, 3)?;
                    relations(&mut c, sc)?;
                    line.relations = Opt::Val(());
                }
                _ => return None,
            }
            if !c.next(b'}')? {
                break;
            }
        }
    }
    c.ws();
    (c.i == c.b.len()).then_some(line)
}

/// `None` for a key seen before.
fn once(seen: &mut u32, k: u32) -> Option<()> {
    let first = *seen & (1 << k) == 0;
    *seen |= 1 << k;
    first.then_some(())
}

fn objects(c: &mut Cur, sc: &mut Scratch) -> Option<()> {
    c.eat(b'[')?;
    if c.empty(b']')? {
        return Some(());
    }
    loop {
        let mut o = Obj::default();
        let mut seen = 0;
        c.eat(b'{')?;
        if !c.empty(b'}')? {
            loop {
                match c.key(&["id", "label", "box", "score"])? {
                    0 => {
                        once(&mut seen, 0)?;
                        o.id = Opt::Val(c.number()?);
                    }
                    1 => {
                        once(&mut seen, 1)?;
                        o.label = Opt::Val(c.str()?);
                    }
                    2 => {
                        once(&mut seen, 2)?;
                        c.eat(b'[')?;
                        let x1 = c.f64()?;
                        c.eat(b',')?;
                        let y1 = c.f64()?;
                        c.eat(b',')?;
                        let x2 = c.f64()?;
                        c.eat(b',')?;
                        let y2 = c.f64()?;
                        c.eat(b']')?;
                        o.bbox = Opt::Val([x1, y1, x2, y2]);
                    }
                    3 => {
                        once(&mut seen, 3)?;
                        o.score = Opt::Val(c.f64()?);
                    }
                    _ => return None,
                }
                if !c.next(b'}')? {
                    break;
                }
            }
        }
        sc.objs.push(o);
        if !c.next(b']')? {
            return Some(());
        }
    }
}

fn relations(c: &mut Cur, sc: &mut Scratch) -> Option<()> {
    c.eat(b'[')?;
    if c.empty(b']')? {
        return Some(());
    }
    loop {
        let mut r = Rel::default();
        let mut seen = 0;
        c.eat(b'{')?;
        if !c.empty(b'}')? {
            loop {
                let keys = ["subject", "object", "scores", "predicate", "score", "layer"];
                match c.key(&keys)? {
                    0 => {
                        once(&mut seen, 0)?;
                        r.subject = Opt::Val(c.number()?);
                    }
                    1 => {
                        once(&mut seen, 1)?;
                        r.object = Opt::Val(c.number()?);
                    }
                    2 => {
                        once(&mut seen, 2)?;
                        r.scores = Opt::Val(scores(c, sc)?);
                    }
                    3 => {
                        once(&mut seen, 3)?;
                        r.predicate = Opt::Val(c.str()?);
                    }
                    4 => {
                        once(&mut seen, 4)?;
                        r.score = Opt::Val(c.f64()?);
                    }
                    5 => {
                        once(&mut seen, 5)?;
                        r.layer = Opt::Val(c.str()?);
                    }
                    _ => return None,
                }
                if !c.next(b'}')? {
                    break;
                }
            }
        }
        sc.rels.push(r);
        if !c.next(b']')? {
            return Some(());
        }
    }
}

/// A distribution: name to score, or an array of scores.
fn scores(c: &mut Cur, sc: &mut Scratch) -> Option<Scores> {
    match c.peek()? {
        b'{' => {
            c.i += 1;
            let start = sc.dist.len();
            if !c.empty(b'}')? {
                loop {
                    let k = c.str()?;
                    c.eat(b':')?;
                    sc.dist.push((k, c.f64()?));
                    if !c.next(b'}')? {
                        break;
                    }
                }
            }
            Some(Scores::Map(start..sc.dist.len()))
        }
        b'[' => {
            c.i += 1;
            let start = sc.arr.len();
            if !c.empty(b']')? {
                loop {
                    sc.arr.push(c.f64()?);
                    if !c.next(b']')? {
                        break;
                    }
                }
            }
            Some(Scores::Array(start..sc.arr.len()))
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::Cur;
    use serde_json::Number;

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
    /// plainness, and the value `str::parse` gives (bit for bit), as a float and as
    /// serde_json's `Number`, on numbers and on text that is almost one.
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
                assert!(cur(t).f64().is_none() && cur(t).number().is_none(), "{t:?}");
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
            let number = match text.parse::<u64>() {
                Ok(u) if plain => Some(Number::from(u)),
                _ => text.parse().ok().and_then(Number::from_f64),
            };
            assert_eq!(cur(t).number(), number, "{t:?}");
        }
        // The fast path answers the usual numbers.
        assert!(exact > 60_000, "{exact} numbers by the fast path");
        assert!(cur("184.4").num().unwrap().exact().is_some());
        assert!(cur("9007199254740993").num().unwrap().exact().is_none());
        assert!(cur("1e23").num().unwrap().exact().is_none());
    }
}
