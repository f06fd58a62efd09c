//! The tokenizer: strings, numbers, words and brackets, each with its line.

use super::{SceneError, cut_message};

#[derive(Clone, Debug, PartialEq)]
pub(super) enum Tok {
    Word(String),
    Str(String),
    Num(f64),
    Open,
    Close,
}

#[derive(Clone, Debug)]
pub(super) struct Token {
    pub(super) tok: Tok,
    pub(super) line: usize,
}

pub(super) fn tokenize(text: &str, file: &str) -> Result<Vec<Token>, SceneError> {
    let mut out = Vec::new();
    let bytes = text.as_bytes();
    let (mut i, mut line) = (0usize, 1usize);
    while i < bytes.len() {
        let c = bytes[i];
        match c {
            b'\n' => {
                line += 1;
                i += 1;
            }
            c if c.is_ascii_whitespace() => i += 1,
            b'#' => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            b'[' => {
                out.push(Token { tok: Tok::Open, line });
                i += 1;
            }
            b']' => {
                out.push(Token { tok: Tok::Close, line });
                i += 1;
            }
            b'"' => {
                let start = i + 1;
                let mut j = start;
                while j < bytes.len() && bytes[j] != b'"' {
                    if bytes[j] == b'\n' {
                        return Err(SceneError { file: file.into(), line, message: "unterminated string".into() });
                    }
                    j += 1;
                }
                if j >= bytes.len() {
                    return Err(SceneError { file: file.into(), line, message: "unterminated string".into() });
                }
                out.push(Token { tok: Tok::Str(text[start..j].to_string()), line });
                i = j + 1;
            }
            _ => {
                let start = i;
                while i < bytes.len()
                    && !bytes[i].is_ascii_whitespace()
                    && !matches!(bytes[i], b'[' | b']' | b'"' | b'#')
                {
                    i += 1;
                }
                let word = &text[start..i];
                let first = word.as_bytes()[0];
                if first.is_ascii_digit() || matches!(first, b'-' | b'+' | b'.') {
                    let v: f64 = word.parse().map_err(|_| SceneError {
                        file: file.into(),
                        line,
                        message: cut_message(format!("malformed number '{word}'")),
                    })?;
                    out.push(Token { tok: Tok::Num(v), line });
                } else {
                    out.push(Token { tok: Tok::Word(word.to_string()), line });
                }
            }
        }
    }
    Ok(out)
}

pub(super) fn describe(t: &Tok) -> String {
    match t {
        Tok::Word(w) => format!("'{w}'"),
        Tok::Str(s) => format!("string \"{s}\""),
        Tok::Num(n) => format!("number {n}"),
        Tok::Open => "'['".into(),
        Tok::Close => "']'".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toks(text: &str) -> Vec<(Tok, usize)> {
        tokenize(text, "t.pbrt").unwrap().into_iter().map(|t| (t.tok, t.line)).collect()
    }

    #[test]
    fn tokens_carry_their_lines_and_comments_vanish() {
        let t = toks("Shape \"sphere\" # a comment [ 9 ]\n  \"float radius\" [ 1.5 -2e3 ]\n\n.5");
        let word = |s: &str| Tok::Word(s.into());
        let string = |s: &str| Tok::Str(s.into());
        assert_eq!(
            t,
            vec![
                (word("Shape"), 1),
                (string("sphere"), 1),
                (string("float radius"), 2),
                (Tok::Open, 2),
                (Tok::Num(1.5), 2),
                (Tok::Num(-2e3), 2),
                (Tok::Close, 2),
                (Tok::Num(0.5), 4),
            ]
        );
    }

    #[test]
    fn bad_tokens_fail_with_their_line() {
        for (text, line) in [("\n\"open", 2), ("a\nb\n1.2.3", 3), ("\n\n-x1", 3)] {
            let e = tokenize(text, "t.pbrt").err().unwrap_or_else(|| panic!("accepted {text:?}"));
            assert_eq!(e.line, line, "{text:?}: {e}");
        }
    }
}
