//! The words of an instruction text, as the learned encoders read them:
//! lower-cased, split on white space, with `;` `,` `?` `.` `!` as tokens of
//! their own ("There is a red ball; are …" → `there is a red ball ; are …`).
//! Not the parser's tokenizer ([`super::token`]), which keeps positions for
//! diagnostics; this one feeds vocabularies (`hal::learn::encoder`, the
//! sentence generator, the Python package's token ids).

/// Splits an instruction into words (see the module docs).
pub fn tokenize(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for word in text.split_whitespace() {
        let mut cur = String::new();
        for c in word.chars() {
            if matches!(c, ';' | ',' | '?' | '.' | '!') {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
                out.push(c.to_string());
            } else {
                cur.extend(c.to_lowercase());
            }
        }
        if !cur.is_empty() {
            out.push(cur);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn punctuation_is_a_token_and_case_is_folded() {
        assert_eq!(
            super::tokenize("There is a Red ball; are there any  cubes?"),
            ["there", "is", "a", "red", "ball", ";", "are", "there", "any", "cubes", "?"]
        );
        assert!(super::tokenize("   ").is_empty());
    }
}
