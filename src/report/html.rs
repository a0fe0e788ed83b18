//! `index.html`: the summary table as an HTML table and every plot, embedded as SVG by relative
//! path with a link to its PNG. Plain HTML and a few lines of CSS, no script.

use std::path::Path;

use super::plots::PlotFiles;
use super::summary::{HEADER, LEGEND, Summary};

/// The page for `summary` and `plots`; plot paths are written relative to `out_dir`.
pub fn index_html(
    summary: &Summary,
    plots: &[PlotFiles],
    inputs: &[String],
    out_dir: &Path,
) -> String {
    let mut page = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>geoloop sweep report</title>\n<style>\n\
         body { font-family: sans-serif; margin: 2em; }\n\
         table { border-collapse: collapse; font-size: 0.9em; }\n\
         th, td { border: 1px solid #bbb; padding: 0.3em 0.6em; }\n\
         td.number { text-align: right; white-space: nowrap; }\n\
         figure { display: inline-block; margin: 1em; }\n\
         img { max-width: 100%; }\n\
         </style>\n</head>\n<body>\n<h1>geoloop sweep report</h1>\n",
    );
    page.push_str(&format!(
        "<p>Results: {}.</p>\n<p>{}</p>\n",
        escape(&inputs.join(", ")),
        escape(LEGEND)
    ));
    page.push_str("<table>\n<thead>\n<tr>");
    for header in HEADER {
        page.push_str(&format!("<th>{}</th>", escape(header)));
    }
    page.push_str("</tr>\n</thead>\n<tbody>\n");
    for group in &summary.groups {
        page.push_str("<tr>");
        for (column, cell) in group.cells().iter().enumerate() {
            // scene, strategy and the failure are text; the rest are figures.
            let class = if matches!(column, 0 | 1 | 4) {
                ""
            } else {
                " class=\"number\""
            };
            page.push_str(&format!("<td{class}>{}</td>", escape(cell)));
        }
        page.push_str("</tr>\n");
    }
    page.push_str("</tbody>\n</table>\n<h2>Plots</h2>\n");
    for plot in plots {
        let svg = relative(&plot.svg, out_dir);
        let png = relative(&plot.png, out_dir);
        page.push_str(&format!(
            "<figure>\n<img src=\"{}\" alt=\"{}\">\n<figcaption>{} (<a href=\"{}\">PNG</a>)</figcaption>\n</figure>\n",
            escape(&svg),
            escape(&plot.title),
            escape(&plot.title),
            escape(&png),
        ));
    }
    page.push_str("</body>\n</html>\n");
    page
}

/// `path` relative to `base` with forward slashes (as a URL wants), or as it is when outside.
fn relative(path: &Path, base: &Path) -> String {
    let relative = path.strip_prefix(base).unwrap_or(path);
    relative
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/")
}

/// Text safe inside an element or a quoted attribute.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markup_in_messages_is_escaped() {
        assert_eq!(
            escape("<b>a & \"b\"</b>"),
            "&lt;b&gt;a &amp; &quot;b&quot;&lt;/b&gt;"
        );
    }

    #[test]
    fn plot_paths_are_relative_to_the_page() {
        let out = Path::new("/tmp/report");
        assert_eq!(
            relative(&out.join("plots").join("a.svg"), out),
            "plots/a.svg"
        );
    }
}
