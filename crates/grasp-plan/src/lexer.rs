//! Tokenizer for PDDL text.
//!
//! PDDL is a parenthesised language whose names are case-insensitive, so every word is
//! lower-cased here once and the rest of the crate compares plain strings. Positions
//! (1-based line and column, counted in characters) travel with every token so that parse
//! and check errors can point at the offending text. Comments are dropped, or kept as
//! tokens on request: one kind of comment carries data (a schema's `; trigger:`).

use crate::error::ParseError;
use std::fmt;

/// A 1-based line/column position in the source text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Pos {
    /// The line, from 1.
    pub line: u32,
    /// The column in characters, from 1.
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
    /// `(`.
    Open,
    /// `)`.
    Close,
    /// Any other run of characters up to whitespace, a parenthesis or a comment,
    /// lower-cased (names, `?variables`, `:keywords`, `-`, numbers).
    Word(String),
    /// A `;` comment: the text after the `;` up to the end of the line, as written (any
    /// characters, case kept).
    Comment(String),
}

/// A token with the position of its first character.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Token {
    /// What it is.
    pub kind: TokenKind,
    /// Where it starts (for a comment, its `;`).
    pub pos: Pos,
}

/// Splits `text` into tokens, dropping whitespace and `;` comments.
///
/// Only printable ASCII is accepted inside words: PDDL names are ASCII, and refusing other
/// characters early gives a precise position instead of a confusing error later on.
///
/// # Errors
///
/// [`ParseError`] at the first character outside a comment that is neither whitespace, a
/// parenthesis nor printable ASCII.
pub fn tokenize(text: &str) -> Result<Vec<Token>, ParseError> {
    lex(text, Pos { line: 1, col: 1 }, false)
}

/// [`tokenize`], keeping each `;` comment as a [`TokenKind::Comment`] token.
///
/// # Errors
///
/// [`ParseError`] at the first character outside a comment that is neither whitespace, a
/// parenthesis nor printable ASCII.
pub fn tokenize_with_comments(text: &str) -> Result<Vec<Token>, ParseError> {
    lex(text, Pos { line: 1, col: 1 }, true)
}

/// [`tokenize`] for text that starts at `start` of a larger text (a comment's contents),
/// so that positions point into the larger text.
///
/// # Errors
///
/// [`ParseError`] at the first character outside a comment that is neither whitespace, a
/// parenthesis nor printable ASCII.
pub fn tokenize_at(text: &str, start: Pos) -> Result<Vec<Token>, ParseError> {
    lex(text, start, false)
}

fn lex(text: &str, start: Pos, keep_comments: bool) -> Result<Vec<Token>, ParseError> {
    let mut tokens = Vec::new();
    let mut line = start.line;
    let mut col = start.col;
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
                let mut comment = String::new();
                while let Some(&n) = chars.peek() {
                    if n == '\n' {
                        break;
                    }
                    if keep_comments {
                        comment.push(n);
                    }
                    chars.next();
                    col += 1;
                }
                if keep_comments {
                    tokens.push(Token {
                        kind: TokenKind::Comment(comment),
                        pos,
                    });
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
                TokenKind::Comment(c) => format!(";{c}"),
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
    fn comments_keep_their_text_and_position() {
        let t = tokenize_with_comments("(a ; trigger: (Holding ?x) é\n b)").unwrap();
        assert_eq!(
            t[2].kind,
            TokenKind::Comment(" trigger: (Holding ?x) é".into())
        );
        assert_eq!(t[2].pos, Pos { line: 1, col: 4 });
        assert_eq!(t[3].pos, Pos { line: 2, col: 2 });
        let t = tokenize_at("(p ?x)", Pos { line: 3, col: 14 }).unwrap();
        assert_eq!(t[2].pos, Pos { line: 3, col: 17 });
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
