//! Text from other programs (a component's log tail in an error message), made plain: ANSI
//! escape sequences (colours, cursor moves) and other control characters removed.

/// `s` without ANSI escape sequences (CSI `ESC [ ... final`, OSC `ESC ] ... BEL|ESC \`, and
/// two-character `ESC x`) or control characters other than newline and tab.
pub fn plain_text(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut chars = s.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\u{1b}' => match chars.next() {
                // CSI: parameters and intermediates up to a final byte in @..~.
                Some('[') => {
                    for d in chars.by_ref() {
                        if ('@'..='~').contains(&d) {
                            break;
                        }
                    }
                }
                // OSC: up to BEL or ST (ESC \).
                Some(']') => {
                    while let Some(d) = chars.next() {
                        if d == '\u{7}' {
                            break;
                        }
                        if d == '\u{1b}' && chars.peek() == Some(&'\\') {
                            chars.next();
                            break;
                        }
                    }
                }
                _ => {}
            },
            // The 8-bit CSI.
            '\u{9b}' => {
                for d in chars.by_ref() {
                    if ('@'..='~').contains(&d) {
                        break;
                    }
                }
            }
            '\n' | '\t' => out.push(c),
            c if c.is_control() => {}
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::plain_text;

    #[test]
    fn colours_and_control_characters_are_removed_text_kept() {
        let coloured = "\u{1b}[2m2026-12-17T10:00:00Z\u{1b}[0m \u{1b}[31mERROR\u{1b}[0m solid: \u{1b}]0;title\u{7}step failed\r\n\tat t = 1.5 s";
        assert_eq!(
            plain_text(coloured),
            "2026-12-17T10:00:00Z ERROR solid: step failed\n\tat t = 1.5 s"
        );
        assert_eq!(plain_text("plain é ü"), "plain é ü");
        // A sequence cut short at the end loses only itself.
        assert_eq!(plain_text("ok \u{1b}[3"), "ok ");
    }
}
