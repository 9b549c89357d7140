//! Who may drive the server: an optional shared token that a client's `hello` must
//! present before anything else it sends is accepted.

use std::fmt;

use subtle::ConstantTimeEq;

/// A shared secret. Compared in constant time (the time taken does not tell how much of
/// a guess was right), and never printed.
#[derive(Clone, PartialEq, Eq)]
pub struct Token(String);

/// Why a token was not accepted.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TokenError {
    /// Nothing but line ends.
    #[error("the token is empty")]
    Empty,
    /// Longer than 1024 bytes.
    #[error("the token is longer than {MAX_TOKEN} bytes")]
    TooLong,
    /// A control character or white space.
    #[error("the token holds a control character or a space")]
    Control,
}

/// Longest token, bytes.
pub(crate) const MAX_TOKEN: usize = 1024;

impl Token {
    /// A token from its text (a file's trailing newline removed); printable, no spaces.
    pub fn new(text: &str) -> Result<Token, TokenError> {
        let text = text.trim_end_matches(['\n', '\r']);
        if text.is_empty() {
            return Err(TokenError::Empty);
        }
        if text.len() > MAX_TOKEN {
            return Err(TokenError::TooLong);
        }
        if text.chars().any(|c| c.is_control() || c.is_whitespace()) {
            return Err(TokenError::Control);
        }
        Ok(Token(text.to_owned()))
    }

    /// Whether `presented` is this token.
    pub fn accepts(&self, presented: &str) -> bool {
        self.0.as_bytes().ct_eq(presented.as_bytes()).into()
    }
}

impl fmt::Debug for Token {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Token(…)")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_accept_only_themselves_and_never_print() {
        let t = Token::new("s3cret\n").unwrap();
        assert!(t.accepts("s3cret"));
        for wrong in ["", "s3cre", "s3cret ", "s3cret\n", "S3cret", "s3cretx"] {
            assert!(!t.accepts(wrong), "{wrong:?}");
        }
        assert!(!format!("{t:?}").contains("s3cret"));
        assert_eq!(Token::new("\n"), Err(TokenError::Empty));
        assert_eq!(Token::new("a b"), Err(TokenError::Control));
        assert_eq!(Token::new(&"x".repeat(2000)), Err(TokenError::TooLong));
    }
}
