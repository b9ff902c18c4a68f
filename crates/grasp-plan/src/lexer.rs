//! Tokenizer for PDDL text.
//!
//! PDDL is a parenthesised language whose names are case-insensitive, so every word is
//! lower-cased here once and the rest of the crate compares plain strings. Positions
//! (1-based line and column, counted in characters) travel with every token so that parse
//! and check errors can point at the offending text.

use crate::error::ParseError;
use std::fmt;

/// A 1-based line/column position in the source text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Pos {
    pub line: u32,
    pub col: u32,
}

impl fmt::Display for Pos {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.col)
    }
}

/// What a token is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TokenKind {
    Open,
    Close,
    /// Any other run of characters up to whitespace, a parenthesis or a comment,
    /// lower-cased (names, `?variables`, `:keywords`, `-`, numbers).
    Word(String),
}

/// A token with the position of its first character.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Token {
    pub kind: TokenKind,
    pub pos: Pos,
}

/// Splits `text` into tokens, dropping whitespace and `;` comments.
///
/// Only printable ASCII is accepted inside words: PDDL names are ASCII, and refusing other
/// characters early gives a precise position instead of a confusing error later on.
pub fn tokenize(text: &str) -> Result<Vec<Token>, ParseError> {
    let mut tokens = Vec::new();
    let mut line = 1u32;
    let mut col = 1u32;
    let mut chars = text.chars().peekable();
    let mut word = String::new();
    let mut word_pos = Pos::default();

    fn flush(word: &mut String, pos: Pos, tokens: &mut Vec<Token>) {
        if !word.is_empty() {
            tokens.push(Token {
                kind: TokenKind::Word(std::mem::take(word)),
                pos,
            });
        }
    }

    while let Some(c) = chars.next() {
        let pos = Pos { line, col };
        match c {
            '\n' => {
                flush(&mut word, word_pos, &mut tokens);
                line += 1;
                col = 0;
            }
            ';' => {
                flush(&mut word, word_pos, &mut tokens);
                // A comment runs to the end of the line; the newline itself is handled above.
                while let Some(&n) = chars.peek() {
                    if n == '\n' {
                        break;
                    }
                    chars.next();
                    col += 1;
                }
            }
            '(' | ')' => {
                flush(&mut word, word_pos, &mut tokens);
                tokens.push(Token {
                    kind: if c == '(' {
                        TokenKind::Open
                    } else {
                        TokenKind::Close
                    },
                    pos,
                });
            }
            c if c.is_whitespace() => flush(&mut word, word_pos, &mut tokens),
            c if c.is_ascii_graphic() => {
                if word.is_empty() {
                    word_pos = pos;
                }
                word.push(c.to_ascii_lowercase());
            }
            other => {
                return Err(ParseError::new(
                    pos,
                    format!("unexpected character {other:?} (PDDL text must be ASCII)"),
                ));
            }
        }
        col += 1;
    }
    flush(&mut word, word_pos, &mut tokens);
    Ok(tokens)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn words(text: &str) -> Vec<String> {
        tokenize(text)
            .unwrap()
            .into_iter()
            .map(|t| match t.kind {
                TokenKind::Open => "(".into(),
                TokenKind::Close => ")".into(),
                TokenKind::Word(w) => w,
            })
            .collect()
    }

    #[test]
    fn splits_and_lowercases() {
        assert_eq!(
            words("(Define (DOMAIN x-Y) ; comment (\n :Types a b - T)"),
            ["(", "define", "(", "domain", "x-y", ")", ":types", "a", "b", "-", "t", ")"]
        );
    }

    #[test]
    fn positions_are_one_based() {
        let t = tokenize("(a\n  ?b)").unwrap();
        assert_eq!(t[0].pos, Pos { line: 1, col: 1 });
        assert_eq!(t[1].pos, Pos { line: 1, col: 2 });
        assert_eq!(t[2].pos, Pos { line: 2, col: 3 });
        assert_eq!(t[3].pos, Pos { line: 2, col: 5 });
    }

    #[test]
    fn rejects_non_ascii() {
        let e = tokenize("(a\n é)").unwrap_err();
        assert_eq!(e.pos, Pos { line: 2, col: 2 });
    }
}
