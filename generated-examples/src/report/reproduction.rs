//! The side-by-side report: for each thesis table, figure and claim, the
//! thesis's value, ours and the verdict, with the reason where they differ.
//!
//! Each scenario binary writes its part as `REPORT.md` in its output folder
//! ([`Fragment::write`]); `docs/reproduce.sh` runs them all into
//! `docs/reproduction/` and joins the parts into `docs/REPRODUCTION.md`.
//! A part's figure links are relative to its folder's parent (`s5/...`);
//! the script prefixes them for `docs/`.

use std::error::Error;
use std::fmt::Write as _;
use std::path::Path;

/// How our result compares with the thesis's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// The same value, or the same claim shown.
    Reproduced,
    /// Ours is better by the thesis's own measure.
    Beaten,
    /// A different value, with the reason shown.
    Differs,
    /// The claim does not hold here, with the evidence.
    NotReproduced,
}

impl Verdict {
    fn label(self) -> &'static str {
        match self {
            Verdict::Reproduced => "reproduced",
            Verdict::Beaten => "beaten",
            Verdict::Differs => "differs (explained)",
            Verdict::NotReproduced => "not reproduced (explained)",
        }
    }
}

/// The CPU's model name from `/proc/cpuinfo`, to name the machine a
/// timing comes from; "unknown CPU" where that file is not there.
pub fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("model name")).and_then(|l| l.split(':').nth(1)).map(|n| n.trim().to_string()))
        .unwrap_or_else(|| "unknown CPU".into())
}

/// One line of the report.
#[derive(Clone, Debug)]
pub struct Row {
    /// The thesis's table, figure or claim.
    pub item: String,
    /// The thesis's value.
    pub thesis: String,
    /// Ours.
    pub ours: String,
    /// The verdict.
    pub verdict: Verdict,
    /// Why ours differs, or how the claim was checked.
    pub why: String,
}

/// Builds a [`Row`].
pub fn row(item: impl Into<String>, thesis: impl Into<String>, ours: impl Into<String>, verdict: Verdict, why: impl Into<String>) -> Row {
    Row { item: item.into(), thesis: thesis.into(), ours: ours.into(), verdict, why: why.into() }
}

/// One scenario's part of the report.
#[derive(Clone, Debug, Default)]
pub struct Fragment {
    /// Section heading.
    pub title: String,
    /// The command that regenerates it.
    pub command: String,
    /// The rows.
    pub rows: Vec<Row>,
    /// Figures `(caption, file name in the output folder)`.
    pub figures: Vec<(String, String)>,
}

fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

impl Fragment {
    /// Renders the fragment as Markdown, figure links prefixed by `folder`.
    pub fn markdown(&self, folder: &str) -> String {
        let mut md = String::new();
        let _ = writeln!(md, "## {}\n\n`{}`\n", self.title, self.command);
        let _ = writeln!(md, "| item | thesis | ours | verdict | why |\n|---|---|---|---|---|");
        for r in &self.rows {
            let _ =
                writeln!(md, "| {} | {} | {} | {} | {} |", cell(&r.item), cell(&r.thesis), cell(&r.ours), r.verdict.label(), cell(&r.why));
        }
        for (caption, file) in &self.figures {
            let _ = writeln!(md, "\n**{caption}**\n\n![{caption}]({folder}/{file})");
        }
        md
    }

    /// Writes `REPORT.md` into `out`, its figure links relative to `out`'s
    /// parent.
    pub fn write(&self, out: &Path) -> Result<(), Box<dyn Error>> {
        std::fs::create_dir_all(out)?;
        let folder = out.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
        std::fs::write(out.join("REPORT.md"), self.markdown(&folder))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_and_figures_render_as_a_table_and_links() {
        let f = Fragment {
            title: "S5".into(),
            command: "s5".into(),
            rows: vec![row("Table 3.1 | d = 1", "12", "12", Verdict::Reproduced, "")],
            figures: vec![("Fig. 3.6".into(), "a.svg".into())],
        };
        let md = f.markdown("s5");
        assert!(md.contains("| Table 3.1 \\| d = 1 | 12 | 12 | reproduced |  |"), "{md}");
        assert!(md.contains("![Fig. 3.6](s5/a.svg)"), "{md}");
    }
}
