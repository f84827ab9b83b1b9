//! The page's template: text with `{{KIND ARG ...}}` placeholders, each replaced by what the
//! generator measured ([`super::Measured`]). Words are separated by spaces; the last argument of a
//! `figure` is the rest of the line up to `}}`. An unknown placeholder, a bad argument or an
//! unclosed `{{` is an error naming the template's line, so a page is never written half-filled.

use anyhow::{anyhow, Result};

/// What fills the placeholders.
pub trait Fill {
    /// The text of `{{kind args...}}`.
    fn fill(&mut self, kind: &str, args: &[&str]) -> Result<String>;
}

/// `text` with every placeholder filled; `name` labels errors (the template's path).
pub fn render(name: &str, text: &str, fill: &mut dyn Fill) -> Result<String> {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    let line_of = |offset: usize| text[..offset].matches('\n').count() + 1;
    while let Some(open) = rest.find("{{") {
        out.push_str(&rest[..open]);
        let at = text.len() - rest.len() + open;
        let after = &rest[open + 2..];
        let close = after
            .find("}}")
            .filter(|&c| !after[..c].contains('\n'))
            .ok_or_else(|| {
                anyhow!(
                    "{name}, line {}: {{{{ without }}}} on its line",
                    line_of(at)
                )
            })?;
        let words: Vec<&str> = after[..close].split_whitespace().collect();
        let (kind, args) = words
            .split_first()
            .ok_or_else(|| anyhow!("{name}, line {}: empty placeholder {{{{}}}}", line_of(at)))?;
        let filled = fill.fill(kind, args).map_err(|e| {
            anyhow!(
                "{name}, line {}: {{{{{}}}}}: {e:#}",
                line_of(at),
                words.join(" ")
            )
        })?;
        out.push_str(&filled);
        rest = &after[close + 2..];
    }
    out.push_str(rest);
    Ok(out)
}

/// `file` with the block between `<!-- begin results:NAME -->` and `<!-- end results:NAME -->`
/// replaced by `body` (the markers stay).
pub fn replace_block(file: &str, name: &str, body: &str) -> Result<String> {
    let begin = format!("<!-- begin results:{name} -->");
    let end = format!("<!-- end results:{name} -->");
    let b = file
        .find(&begin)
        .ok_or_else(|| anyhow!("no {begin} marker"))?;
    let e = file[b..]
        .find(&end)
        .map(|e| b + e)
        .ok_or_else(|| anyhow!("no {end} marker after {begin}"))?;
    Ok(format!(
        "{}{begin}\n{}\n{}",
        &file[..b],
        body.trim_end(),
        &file[e..]
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::bail;

    struct Echo;
    impl Fill for Echo {
        fn fill(&mut self, kind: &str, args: &[&str]) -> Result<String> {
            match kind {
                "up" => Ok(args.join("-").to_uppercase()),
                "bad" => bail!("no such thing"),
                other => bail!("unknown placeholder {other:?}"),
            }
        }
    }

    #[test]
    fn placeholders_are_filled_and_the_rest_kept() {
        let text = "a {{up x y}} b\n{{ up z }}{{up}}\n";
        assert_eq!(render("t", text, &mut Echo).unwrap(), "a X-Y b\nZ\n");
    }

    #[test]
    fn errors_name_the_line_and_the_placeholder() {
        let e = render("page.md.in", "x\ny {{bad 1}}\n", &mut Echo).unwrap_err();
        assert_eq!(
            format!("{e:#}"),
            "page.md.in, line 2: {{bad 1}}: no such thing"
        );
        let e = render("t", "x\n\nz {{up a\n}}", &mut Echo).unwrap_err();
        assert!(format!("{e}").contains("line 3"), "{e}");
        let e = render("t", "{{nope}}", &mut Echo).unwrap_err();
        assert!(
            format!("{e:#}").contains("unknown placeholder \"nope\""),
            "{e:#}"
        );
        assert!(render("t", "{{  }}", &mut Echo).is_err());
    }

    #[test]
    fn a_block_is_replaced_between_its_markers() {
        let file = "top\n<!-- begin results:h -->\nold\nold\n<!-- end results:h -->\nbottom\n";
        let new = replace_block(file, "h", "new\n").unwrap();
        assert_eq!(
            new,
            "top\n<!-- begin results:h -->\nnew\n<!-- end results:h -->\nbottom\n"
        );
        assert_eq!(replace_block(&new, "h", "new").unwrap(), new);
        assert!(replace_block(file, "x", "y").is_err());
        assert!(replace_block("<!-- begin results:h -->", "h", "y").is_err());
    }
}
