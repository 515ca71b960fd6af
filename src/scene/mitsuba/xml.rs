//! The XML layer: roxmltree documents become an owned tree of [`El`], with `<include>`
//! expanded, `<default>` collected and `$name` substituted, every element remembering its
//! file and line for messages.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use crate::error::{Error, Result};

/// Deepest `<include>` nesting (a cycle is caught before this; the cap bounds a long chain).
pub const MAX_INCLUDE_DEPTH: usize = 16;
/// Largest XML file read, bytes (64 MiB, as for TOML scenes: meshes live in their own files).
pub const MAX_XML_BYTES: u64 = 64 << 20;
/// Most elements in one scene, includes counted (a guard against a quadratic include fan-out).
pub const MAX_ELEMENTS: usize = 1 << 20;

/// One element, owned.
#[derive(Debug, Clone)]
pub struct El {
    pub tag: String,
    pub attrs: Vec<(String, String)>,
    pub children: Vec<El>,
    pub file: Rc<PathBuf>,
    pub line: u32,
}

impl El {
    #[must_use]
    pub fn attr(&self, name: &str) -> Option<&str> {
        self.attrs.iter().find(|(k, _)| k == name).map(|(_, v)| v.as_str())
    }

    /// `<tag type="…">` as written, for messages.
    #[must_use]
    pub fn label(&self) -> String {
        match (self.attr("type"), self.attr("name")) {
            (Some(t), _) => format!("<{} type=\"{t}\">", self.tag),
            (None, Some(n)) => format!("<{} name=\"{n}\">", self.tag),
            (None, None) => format!("<{}>", self.tag),
        }
    }

    /// An input error naming this element's file, line and label.
    #[must_use]
    pub fn err(&self, detail: impl std::fmt::Display) -> Error {
        Error::input(&self.file, format!("line {}: {}", self.line, self.label()), detail)
    }

    /// A warning naming this element's file, line and label.
    #[must_use]
    pub fn warning(&self, detail: impl std::fmt::Display) -> String {
        format!(
            "{}: line {}: {}: {detail}",
            self.file.display(),
            self.line,
            self.label()
        )
    }

    /// A required attribute.
    pub fn need(&self, name: &str) -> Result<&str> {
        self.attr(name)
            .ok_or_else(|| self.err(format!("the attribute \"{name}\" is required")))
    }
}

/// Reads a Mitsuba file and everything it includes.
pub struct Reader {
    params: HashMap<String, String>,
    stack: Vec<PathBuf>,
    count: usize,
    /// Every file read, in order.
    pub inputs: Vec<PathBuf>,
}

impl Reader {
    #[must_use]
    pub fn new() -> Self {
        Self {
            params: HashMap::new(),
            stack: Vec::new(),
            count: 0,
            inputs: Vec::new(),
        }
    }

    /// Reads `path` from disk (bounded, regular files only).
    pub fn read_file(&mut self, path: &Path, at: Option<&El>) -> Result<El> {
        let fail = |detail: String| match at {
            Some(el) => el.err(detail),
            None => Error::io(path, detail),
        };
        let meta = std::fs::metadata(path).map_err(|e| fail(format!("cannot read {}: {e}", path.display())))?;
        if !meta.is_file() {
            return Err(fail(format!("{}: not a regular file", path.display())));
        }
        let bytes = crate::scene::mesh::read_at_most(path, MAX_XML_BYTES)
            .map_err(|e| fail(format!("cannot read {}", e.message)))?;
        let text = String::from_utf8(bytes).map_err(|_| fail(format!("{}: not UTF-8 text", path.display())))?;
        self.parse(&text, path)
    }

    /// Parses `text` as the file `path` (includes resolve against its directory).
    pub fn parse(&mut self, text: &str, path: &Path) -> Result<El> {
        if self.stack.iter().any(|p| p == path) {
            return Err(Error::input(path, "include", "includes itself (an include cycle)"));
        }
        if self.stack.len() >= MAX_INCLUDE_DEPTH {
            return Err(Error::input(
                path,
                "include",
                format!("includes nested deeper than {MAX_INCLUDE_DEPTH}"),
            ));
        }
        self.inputs.push(path.to_path_buf());
        // roxmltree refuses DTDs with entities that expand beyond its limits (no "billion
        // laughs"); a parse error carries its position.
        let doc = roxmltree::Document::parse(text).map_err(|e| {
            let p = e.pos();
            Error::input(path, format!("line {}", p.row), format!("not well-formed XML: {e}"))
        })?;
        let root = doc.root_element();
        let file = Rc::new(path.to_path_buf());
        if root.tag_name().name() != "scene" {
            return Err(Error::input(
                path,
                format!("line {}", doc.text_pos_at(root.range().start).row),
                format!("the root element is <{}>, expected <scene>", root.tag_name().name()),
            ));
        }
        self.stack.push(path.to_path_buf());
        let out = self.convert(&doc, root, &file);
        self.stack.pop();
        out
    }

    fn convert(
        &mut self,
        doc: &roxmltree::Document<'_>,
        node: roxmltree::Node<'_, '_>,
        file: &Rc<PathBuf>,
    ) -> Result<El> {
        self.count += 1;
        let line = doc.text_pos_at(node.range().start).row;
        if self.count > MAX_ELEMENTS {
            return Err(Error::input(
                file,
                format!("line {line}"),
                format!("more than {MAX_ELEMENTS} elements"),
            ));
        }
        let mut el = El {
            tag: node.tag_name().name().to_string(),
            attrs: Vec::new(),
            children: Vec::new(),
            file: file.clone(),
            line,
        };
        for a in node.attributes() {
            let v = self.substitute(a.value()).map_err(|d| el.err(d))?;
            el.attrs.push((a.name().to_string(), v));
        }
        for child in node.children().filter(roxmltree::Node::is_element) {
            match child.tag_name().name() {
                "default" => {
                    let c = self.convert(doc, child, file)?;
                    let name = c.need("name")?.to_string();
                    let value = c.need("value")?.to_string();
                    // A default never overrides a value already given (Mitsuba's rule).
                    self.params.entry(name).or_insert(value);
                }
                "include" => {
                    let c = self.convert(doc, child, file)?;
                    let name = c.need("filename")?;
                    let dir = file.parent().unwrap_or(Path::new(""));
                    let included = self.read_file(&dir.join(name), Some(&c))?;
                    el.children.extend(included.children);
                }
                _ => el.children.push(self.convert(doc, child, file)?),
            }
        }
        Ok(el)
    }

    /// Replaces every `$name` by its `<default>` value.
    fn substitute(&self, v: &str) -> std::result::Result<String, String> {
        if !v.contains('$') {
            return Ok(v.to_string());
        }
        let mut out = String::new();
        let mut rest = v;
        while let Some(i) = rest.find('$') {
            out.push_str(&rest[..i]);
            let after = &rest[i + 1..];
            let n = after
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .unwrap_or(after.len());
            let name = &after[..n];
            if name.is_empty() {
                return Err(format!("\"{v}\": a $ not followed by a parameter name"));
            }
            let value = self
                .params
                .get(name)
                .ok_or_else(|| format!("\"${name}\" has no <default name=\"{name}\"> above it"))?;
            out.push_str(value);
            rest = &after[n..];
        }
        out.push_str(rest);
        Ok(out)
    }
}

impl Default for Reader {
    fn default() -> Self {
        Self::new()
    }
}
