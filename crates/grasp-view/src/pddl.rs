//! PDDL as highlighted HTML: comments, parentheses, `:keywords`, `?variables`, and
//! each action schema's name as a link the page uses to find the actions it came
//! from.

/// Escapes `&`, `<`, `>` and `"` for HTML text and attributes.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            _ => out.push(c),
        }
    }
    out
}

/// `text` (a domain or problem) as HTML spans: `c` comment, `p` parenthesis, `k`
/// keyword, `v` variable; the word after `:action` becomes
/// `<a class="schema" data-schema="NAME" id="schema-NAME">`.
pub fn highlight(text: &str) -> String {
    let mut out = String::with_capacity(text.len() * 2);
    let mut after_action = false;
    let mut rest = text;
    while let Some(c) = rest.chars().next() {
        if c == ';' {
            let end = rest.find('\n').unwrap_or(rest.len());
            out.push_str(&format!(
                "<span class=\"c\">{}</span>",
                escape(&rest[..end])
            ));
            rest = &rest[end..];
        } else if c == '(' || c == ')' {
            out.push_str(&format!("<span class=\"p\">{c}</span>"));
            rest = &rest[1..];
        } else if c.is_whitespace() {
            out.push(c);
            rest = &rest[c.len_utf8()..];
        } else {
            let end = rest
                .find(|c: char| c.is_whitespace() || c == '(' || c == ')' || c == ';')
                .unwrap_or(rest.len());
            let word = &rest[..end];
            let w = escape(word);
            if after_action {
                out.push_str(&format!(
                    "<a class=\"schema\" href=\"#schema-{w}\" data-schema=\"{w}\" id=\"schema-{w}\">{w}</a>"
                ));
                after_action = false;
            } else if word.starts_with(':') {
                out.push_str(&format!("<span class=\"k\">{w}</span>"));
                after_action = word.eq_ignore_ascii_case(":action");
            } else if word.starts_with('?') {
                out.push_str(&format!("<span class=\"v\">{w}</span>"));
            } else {
                out.push_str(&w);
            }
            rest = &rest[end..];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemas_become_links_and_text_is_escaped() {
        let h = highlight("(:action pick_up ; a <note>\n :parameters (?a - agent))");
        assert!(h.contains(r##"<a class="schema" href="#schema-pick_up" data-schema="pick_up" id="schema-pick_up">pick_up</a>"##), "{h}");
        assert!(
            h.contains(r#"<span class="c">; a &lt;note&gt;</span>"#),
            "{h}"
        );
        assert!(h.contains(r#"<span class="v">?a</span>"#), "{h}");
        assert!(h.contains(r#"<span class="k">:parameters</span>"#), "{h}");
        assert!(!h.contains("<note>"));
    }
}
