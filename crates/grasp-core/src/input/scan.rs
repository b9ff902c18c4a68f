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
    fn ws(&mut self) {
        while let Some(b' ' | b'\t' | b'\n' | b'\r') = self.b.get(self.i) {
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
    /// included), and its colon; `None` for any other key.
    fn key(&mut self, names: &[&str]) -> Option<usize> {
        self.eat(b'"')?;
        let rest = &self.b[self.i..];
        let k = names.iter().position(|n| {
            rest.len() > n.len() && rest[n.len()] == b'"' && rest.starts_with(n.as_bytes())
        })?;
        self.i += names[k].len() + 1;
        self.eat(b':')?;
        Some(k)
    }
    /// A JSON number's text, and whether it is a plain non-negative integer.
    fn num(&mut self) -> Option<(&'a str, bool)> {
        self.ws();
        let (b, s) = (self.b, self.i);
        let digits = |mut i: usize| {
            while let Some(b'0'..=b'9') = b.get(i) {
                i += 1;
            }
            i
        };
        let mut i = s;
        if b.get(i) == Some(&b'-') {
            i += 1;
        }
        match b.get(i)? {
            b'0' => i += 1,
            b'1'..=b'9' => i = digits(i + 1),
            _ => return None,
        }
        let plain = b[s] != b'-' && !matches!(b.get(i), Some(b'.' | b'e' | b'E'));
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
        self.i = i;
        Some((&self.text[s..i], plain))
    }
    fn f64(&mut self) -> Option<f64> {
        let t = self.num()?.0;
        let x = exact_f64(t).or_else(|| t.parse().ok())?;
        x.is_finite().then_some(x)
    }
    /// A number as serde_json holds it: a u64 when it is a plain integer that fits,
    /// else a float (a negative integer's `I64` reads the same in `uint_of`).
    fn number(&mut self) -> Option<Number> {
        let (t, plain) = self.num()?;
        if plain {
            if let Ok(n) = t.parse::<u64>() {
                return Some(Number::from(n));
            }
        }
        Number::from_f64(t.parse().ok()?)
    }
}

/// The value of a JSON number's text when its digits make an integer of at most 2^53
/// and its decimal exponent is within ±22: then both are exact doubles and one
/// multiplication or division rounds correctly (Clinger's fast path), the value
/// `str::parse` gives at several times the cost. `None` for the other numbers.
fn exact_f64(t: &str) -> Option<f64> {
    const POW10: [f64; 23] = [
        1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
        1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
    ];
    let (neg, b) = match t.as_bytes().split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, t.as_bytes()),
    };
    let (mut m, mut e, mut frac, mut i) = (0u64, 0i32, false, 0);
    while let Some(&c) = b.get(i) {
        match c {
            b'0'..=b'9' => {
                m = m.checked_mul(10)?.checked_add(u64::from(c - b'0'))?;
                if frac {
                    e -= 1;
                }
            }
            b'.' => frac = true,
            _ => break,
        }
        i += 1;
    }
    if i < b.len() {
        // `e` or `E`, an optional sign, digits (a JSON number: checked by `num`).
        let (neg_exp, digits) = match &b[i + 1..] {
            [b'-', rest @ ..] => (true, rest),
            [b'+', rest @ ..] => (false, rest),
            rest => (false, rest),
        };
        if digits.len() > 3 {
            return None;
        }
        let x = digits
            .iter()
            .fold(0i32, |x, &d| x * 10 + i32::from(d - b'0'));
        e += if neg_exp { -x } else { x };
    }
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
    use super::exact_f64;

    /// Where the fast path answers, it answers `str::parse`'s value, bit for bit.
    #[test]
    fn exact_f64_is_parse() {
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
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        // The bench's boxes and scores, and a spread of short decimals.
        for i in 0..20_000u32 {
            texts.push(format!("{}.{}", i / 10, i % 10));
            texts.push(format!("{}", f64::from(i) * 0.37 + 0.013));
            texts.push(format!("{}e-{}", i, i % 30));
        }
        for t in &texts {
            let want: f64 = t.parse().unwrap();
            if let Some(x) = exact_f64(t) {
                assert_eq!(x.to_bits(), want.to_bits(), "{t}");
            }
        }
        assert!(exact_f64("9007199254740993").is_none());
        assert!(exact_f64("1e23").is_none());
        assert!(exact_f64("184.4").is_some());
    }
}
