//! The module layers of a crate, read from its source: which module uses which, and the
//! cycles among them.
//!
//! A crate's modules form a tree (`mod` declarations from `lib.rs` or `main.rs`). Module
//! `A` *uses* module `B` where a file of `A`'s subtree names an item of `B`'s subtree by a
//! path: a `use` tree (`use crate::a::{b, c::D}`), or a path in the code (`crate::a::f()`,
//! `super::b::C`, `child::g()`, or through a module brought in by `use`). A name re-exported
//! by `pub use` is followed to the module that defines it, so `crate::Model` is a use of
//! `model` when `lib.rs` says `pub use model::Model`.
//!
//! The layers are checked level by level: among the children of every module, together
//! with the module's own file (its items, not its `mod` and `pub use` lines), every child a
//! file or a whole folder. A *cycle* is a set of such siblings that use one another round a
//! loop; the invariant is that there is none, so that every crate reads bottom-up.
//!
//! The reader is lexical: comments, strings and character literals are skipped, a path is
//! the tokens `ident :: ident …`; macros' generated paths and `#[path]` attributes are not
//! followed. That is all the crates here need.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::{Path, PathBuf};

/// One module of a crate: its path from the crate root and the file that holds it.
#[derive(Debug, Clone)]
struct Module {
    path: Vec<String>,
    file: PathBuf,
    children: Vec<usize>,
}

/// A use of one module by a file: the target module and the name that was used.
#[derive(Debug, Clone)]
struct Use {
    from: usize,
    to: usize,
    name: String,
}

/// A cycle among the sibling modules of one parent.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Cycle {
    /// The crate's name (its folder, relative to the workspace root).
    pub krate: String,
    /// The modules of the cycle, as source paths relative to the crate's `src/` (a folder
    /// ends in `/`; the parent's own file is named as its file).
    pub members: Vec<String>,
    /// Each use inside the cycle: from, to, and the names that make it.
    pub uses: Vec<(String, String, Vec<String>)>,
}

impl fmt::Display for Cycle {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{}: {}", self.krate, self.members.join(" ⇄ "))?;
        for (a, b, names) in &self.uses {
            writeln!(f, "    {a} → {b}: {}", names.join(", "))?;
        }
        Ok(())
    }
}

/// What went wrong reading a crate.
#[derive(Debug)]
pub struct ReadError(pub String);

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// The crates under `root`: every folder with a `Cargo.toml` and `src/lib.rs` or
/// `src/main.rs` (skipping `target/` and hidden folders), as (name, root file).
pub fn crates(root: &Path) -> Vec<(String, PathBuf)> {
    let mut found = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        if dir.join("Cargo.toml").is_file() {
            for file in ["src/lib.rs", "src/main.rs"] {
                let f = dir.join(file);
                if f.is_file() {
                    let rel = dir.strip_prefix(root).unwrap_or(&dir);
                    let name = if rel.as_os_str().is_empty() {
                        ".".to_string()
                    } else {
                        rel.display().to_string()
                    };
                    found.push((name, f));
                }
            }
        }
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            let name = e.file_name().to_string_lossy().into_owned();
            if p.is_dir() && !name.starts_with('.') && name != "target" && name != "src" {
                stack.push(p);
            }
        }
    }
    found.sort();
    found
}

/// The cycles of every crate under `root`.
pub fn workspace_cycles(root: &Path) -> Result<Vec<Cycle>, ReadError> {
    let mut all = Vec::new();
    for (name, file) in crates(root) {
        all.extend(crate_cycles(&name, &file)?);
    }
    Ok(all)
}

/// The cycles of the crate whose root file (`lib.rs` or `main.rs`) is `root_file`.
pub fn crate_cycles(name: &str, root_file: &Path) -> Result<Vec<Cycle>, ReadError> {
    let tree = Tree::read(root_file)?;
    let uses = tree.uses()?;
    Ok(tree.cycles(name, &uses))
}

/// The module tree of a crate, with each file's tokens.
struct Tree {
    modules: Vec<Module>,
    tokens: Vec<Vec<Token>>,
    src: PathBuf,
}

impl Tree {
    fn read(root_file: &Path) -> Result<Tree, ReadError> {
        let src = root_file
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        let mut tree = Tree {
            modules: Vec::new(),
            tokens: Vec::new(),
            src,
        };
        tree.add(Vec::new(), root_file.to_path_buf(), true)?;
        Ok(tree)
    }

    /// Adds the module at `path` held in `file`, and its file modules below.
    fn add(
        &mut self,
        path: Vec<String>,
        file: PathBuf,
        owns_dir: bool,
    ) -> Result<usize, ReadError> {
        let text = std::fs::read_to_string(&file)
            .map_err(|e| ReadError(format!("{}: {e}", file.display())))?;
        let tokens = tokenize(&text);
        let id = self.modules.len();
        self.modules.push(Module {
            path: path.clone(),
            file: file.clone(),
            children: Vec::new(),
        });
        let dir = if owns_dir {
            file.parent().map(Path::to_path_buf).unwrap_or_default()
        } else {
            file.with_extension("")
        };
        let declared = file_mods(&tokens);
        self.tokens.push(tokens);
        for child in declared {
            let flat = dir.join(format!("{child}.rs"));
            let nested = dir.join(&child).join("mod.rs");
            let (f, owns) = if flat.is_file() {
                (flat, false)
            } else if nested.is_file() {
                (nested, true)
            } else {
                continue;
            };
            let mut p = path.clone();
            p.push(child);
            let c = self.add(p, f, owns)?;
            self.modules[id].children.push(c);
        }
        Ok(id)
    }

    fn find(&self, path: &[String]) -> Option<usize> {
        let mut m = 0;
        for seg in path {
            m = self.child(m, seg)?;
        }
        Some(m)
    }

    fn child(&self, m: usize, name: &str) -> Option<usize> {
        self.modules[m]
            .children
            .iter()
            .copied()
            .find(|&c| self.modules[c].path.last().is_some_and(|n| n == name))
    }

    /// Every use of a module by a file, re-exports followed.
    fn uses(&self) -> Result<Vec<Use>, ReadError> {
        let reexports: Vec<Vec<UsePath>> = (0..self.modules.len())
            .map(|m| {
                scan(&self.tokens[m])
                    .0
                    .into_iter()
                    .filter(|u| u.public)
                    .collect()
            })
            .collect();
        let mut out = Vec::new();
        for m in 0..self.modules.len() {
            let (use_items, body_paths) = scan(&self.tokens[m]);
            // Modules named by a private `use`, so that a path through them resolves.
            let mut aliases: BTreeMap<(Vec<String>, String), Vec<String>> = BTreeMap::new();
            for u in &use_items {
                let base = self.scope(m, &u.scope);
                if let Some(target) = self.resolve(&base, &u.segments, &reexports, 0) {
                    // Only a `use` that names a module itself is an alias of it.
                    let names_module = target.0.last() == u.segments.last();
                    if names_module && self.is_module_path(&target.0) && !u.glob {
                        aliases.insert((u.scope.clone(), u.alias.clone()), target.0.clone());
                    }
                }
            }
            for u in &use_items {
                if u.public {
                    continue; // a re-export is the facade of a module, not a use by it
                }
                let base = self.scope(m, &u.scope);
                if let Some((target, name)) = self.resolve(&base, &u.segments, &reexports, 0) {
                    if let Some(t) = self.find(&target) {
                        out.push(Use {
                            from: m,
                            to: t,
                            name,
                        });
                    }
                }
            }
            for p in &body_paths {
                let base = self.scope(m, &p.scope);
                let first = &p.segments[0];
                let segments = match aliases.get(&(p.scope.clone(), first.clone())) {
                    Some(target) if !matches!(first.as_str(), "crate" | "super" | "self") => {
                        let mut s = vec!["crate".to_string()];
                        s.extend(target.iter().cloned());
                        s.extend(p.segments[1..].iter().cloned());
                        s
                    }
                    _ => p.segments.clone(),
                };
                if let Some((target, name)) = self.resolve(&base, &segments, &reexports, 0) {
                    if let Some(t) = self.find(&target) {
                        out.push(Use {
                            from: m,
                            to: t,
                            name,
                        });
                    }
                }
            }
        }
        Ok(out)
    }

    fn is_module_path(&self, path: &[String]) -> bool {
        self.find(path).is_some()
    }

    /// The module path of an inline scope of file module `m`.
    fn scope(&self, m: usize, inline: &[String]) -> Vec<String> {
        let mut p = self.modules[m].path.clone();
        p.extend(inline.iter().cloned());
        p
    }

    /// The module a path from module `base` names (as deep as modules go, re-exports
    /// followed), with the item name used; `None` for a path outside the crate.
    fn resolve(
        &self,
        base: &[String],
        segments: &[String],
        reexports: &[Vec<UsePath>],
        depth: usize,
    ) -> Option<(Vec<String>, String)> {
        if depth > 16 || segments.is_empty() {
            return None;
        }
        let mut at: Vec<String>;
        let mut rest = segments;
        match segments[0].as_str() {
            "crate" => {
                at = Vec::new();
                rest = &segments[1..];
            }
            "self" | "super" => {
                at = base.to_vec();
                while let Some(s) = rest.first() {
                    match s.as_str() {
                        "self" => {}
                        "super" => {
                            at.pop()?;
                        }
                        _ => break,
                    }
                    rest = &rest[1..];
                }
            }
            first => {
                // A bare path names a child module of the (file) module it is written in.
                let file_path = self.file_module_of(base);
                let mut child_path = file_path.clone();
                child_path.push(first.to_string());
                if self.find(&child_path).is_some() && base == file_path.as_slice() {
                    at = file_path;
                } else {
                    return None;
                }
            }
        }
        // Walk down through file modules; at the first name that is not one, a re-export
        // of the module reached may lead on.
        let mut m = self.find(&self.file_module_of(&at))?;
        if self.modules[m].path != at {
            // An inline module (e.g. `mod tests`): the file it is in.
            return Some((
                self.modules[m].path.clone(),
                rest.first().cloned().unwrap_or_default(),
            ));
        }
        while let Some(seg) = rest.first() {
            match self.child(m, seg) {
                Some(c) => {
                    m = c;
                    rest = &rest[1..];
                }
                None => break,
            }
        }
        let path = self.modules[m].path.clone();
        let Some(name) = rest.first() else {
            return Some((path.clone(), path.last().cloned().unwrap_or_default()));
        };
        for r in &reexports[m] {
            let hit = if r.glob { true } else { &r.alias == name };
            if !hit {
                continue;
            }
            let mut target = r.segments.clone();
            if r.glob {
                target.extend(rest.iter().cloned());
            } else {
                target.extend(rest[1..].iter().cloned());
            }
            let base = self.scope(m, &r.scope);
            if let Some(found) = self.resolve(&base, &target, reexports, depth + 1) {
                if r.glob && self.find(&found.0) == Some(m) {
                    continue;
                }
                return Some(found);
            }
        }
        Some((path, name.clone()))
    }

    /// The longest prefix of `path` that is a file module.
    fn file_module_of(&self, path: &[String]) -> Vec<String> {
        let mut m = 0;
        let mut n = 0;
        for seg in path {
            match self.child(m, seg) {
                Some(c) => {
                    m = c;
                    n += 1;
                }
                None => break,
            }
        }
        path[..n].to_vec()
    }

    /// The source path of a module relative to `src/`: a folder's subtree ends in `/`.
    fn label(&self, m: usize, as_folder: bool) -> String {
        let f = &self.modules[m].file;
        let rel = f.strip_prefix(&self.src).unwrap_or(f).display().to_string();
        if as_folder && !self.modules[m].children.is_empty() {
            match rel
                .strip_suffix("/mod.rs")
                .or_else(|| rel.strip_suffix(".rs"))
            {
                Some(d) => format!("{d}/"),
                None => rel,
            }
        } else {
            rel
        }
    }

    /// The cycles among siblings, at every level of the tree.
    fn cycles(&self, krate: &str, uses: &[Use]) -> Vec<Cycle> {
        let mut out = Vec::new();
        for parent in 0..self.modules.len() {
            let kids = &self.modules[parent].children;
            if kids.is_empty() {
                continue;
            }
            // Node 0: the parent's own file; node i + 1: child i with its subtree.
            let node_of = |m: usize| -> Option<usize> {
                if m == parent {
                    return Some(0);
                }
                let p = &self.modules[m].path;
                let pp = &self.modules[parent].path;
                if p.len() <= pp.len() || p[..pp.len()] != pp[..] {
                    return None;
                }
                kids.iter()
                    .position(|&k| self.modules[k].path[pp.len()] == p[pp.len()])
                    .map(|i| i + 1)
            };
            let n = kids.len() + 1;
            let mut edges: BTreeMap<(usize, usize), BTreeSet<String>> = BTreeMap::new();
            for u in uses {
                let (Some(a), Some(b)) = (node_of(u.from), node_of(u.to)) else {
                    continue;
                };
                if a != b {
                    edges.entry((a, b)).or_default().insert(u.name.clone());
                }
            }
            let label = |i: usize| {
                if i == 0 {
                    self.label(parent, false)
                } else {
                    self.label(kids[i - 1], true)
                }
            };
            for scc in strongly_connected(n, &edges) {
                if scc.len() < 2 {
                    continue;
                }
                let members: Vec<String> = scc.iter().map(|&i| label(i)).collect();
                let mut inner = Vec::new();
                for (&(a, b), names) in &edges {
                    if scc.contains(&a) && scc.contains(&b) {
                        inner.push((label(a), label(b), names.iter().cloned().collect()));
                    }
                }
                out.push(Cycle {
                    krate: krate.to_string(),
                    members,
                    uses: inner,
                });
            }
        }
        out
    }
}

/// Tarjan's strongly connected components of a graph of `n` nodes.
fn strongly_connected(
    n: usize,
    edges: &BTreeMap<(usize, usize), BTreeSet<String>>,
) -> Vec<Vec<usize>> {
    let mut adj = vec![Vec::new(); n];
    for &(a, b) in edges.keys() {
        adj[a].push(b);
    }
    struct State {
        index: Vec<Option<usize>>,
        low: Vec<usize>,
        on: Vec<bool>,
        stack: Vec<usize>,
        next: usize,
        out: Vec<Vec<usize>>,
    }
    fn visit(v: usize, adj: &[Vec<usize>], s: &mut State) {
        s.index[v] = Some(s.next);
        s.low[v] = s.next;
        s.next += 1;
        s.stack.push(v);
        s.on[v] = true;
        for &w in &adj[v] {
            match s.index[w] {
                None => {
                    visit(w, adj, s);
                    s.low[v] = s.low[v].min(s.low[w]);
                }
                Some(iw) if s.on[w] => s.low[v] = s.low[v].min(iw),
                _ => {}
            }
        }
        if Some(s.low[v]) == s.index[v] {
            let mut scc = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on[w] = false;
                scc.push(w);
                if w == v {
                    break;
                }
            }
            scc.sort();
            s.out.push(scc);
        }
    }
    let mut s = State {
        index: vec![None; n],
        low: vec![0; n],
        on: vec![false; n],
        stack: Vec::new(),
        next: 0,
        out: Vec::new(),
    };
    for v in 0..n {
        if s.index[v].is_none() {
            visit(v, &adj, &mut s);
        }
    }
    s.out.sort();
    s.out
}

/// A token of Rust source, comments and literals dropped.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Token {
    Ident(String),
    /// `::`
    PathSep,
    Punct(char),
}

/// The tokens of `text`: identifiers (raw identifiers without `r#`), `::` and single
/// punctuation; comments, strings, characters, lifetimes and numbers are skipped.
fn tokenize(text: &str) -> Vec<Token> {
    let c: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < c.len() {
        let ch = c[i];
        if ch.is_whitespace() {
            i += 1;
        } else if ch == '/' && c.get(i + 1) == Some(&'/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if ch == '/' && c.get(i + 1) == Some(&'*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if let Some(end) = raw_string_end(&c, i) {
            i = end;
        } else if ch == '"'
            || (ch == 'b' && c.get(i + 1) == Some(&'"'))
            || (ch == 'c' && c.get(i + 1) == Some(&'"'))
        {
            i += if ch == '"' { 1 } else { 2 };
            while i < c.len() && c[i] != '"' {
                i += if c[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
        } else if ch == '\'' || (ch == 'b' && c.get(i + 1) == Some(&'\'')) {
            i = char_or_lifetime_end(&c, if ch == 'b' { i + 1 } else { i });
        } else if ch.is_alphabetic() || ch == '_' {
            let start = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            let mut word: String = c[start..i].iter().collect();
            if word == "r"
                && c.get(i) == Some(&'#')
                && c.get(i + 1).is_some_and(|x| x.is_alphabetic() || *x == '_')
            {
                let s = i + 1;
                i = s;
                while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                    i += 1;
                }
                word = c[s..i].iter().collect();
            }
            out.push(Token::Ident(word));
        } else if ch.is_ascii_digit() {
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_' || c[i] == '.') {
                if c[i] == '.' && c.get(i + 1).is_some_and(|x| !x.is_ascii_digit()) {
                    break;
                }
                i += 1;
            }
        } else if ch == ':' && c.get(i + 1) == Some(&':') {
            out.push(Token::PathSep);
            i += 2;
        } else {
            out.push(Token::Punct(ch));
            i += 1;
        }
    }
    out
}

/// The end of a raw string (`r"…"`, `r#"…"#`, `br#"…"#`) starting at `i`, if one does.
fn raw_string_end(c: &[char], i: usize) -> Option<usize> {
    let mut j = i;
    if c.get(j) == Some(&'b') || c.get(j) == Some(&'c') {
        j += 1;
    }
    if c.get(j) != Some(&'r') {
        return None;
    }
    if i > 0 && (c[i - 1].is_alphanumeric() || c[i - 1] == '_') {
        return None;
    }
    j += 1;
    let mut hashes = 0;
    while c.get(j) == Some(&'#') {
        hashes += 1;
        j += 1;
    }
    if c.get(j) != Some(&'"') {
        return None;
    }
    j += 1;
    while j < c.len() {
        if c[j] == '"' && (0..hashes).all(|h| c.get(j + 1 + h) == Some(&'#')) {
            return Some(j + 1 + hashes);
        }
        j += 1;
    }
    Some(c.len())
}

/// The end of a character literal or a lifetime starting with the `'` at `i`.
fn char_or_lifetime_end(c: &[char], i: usize) -> usize {
    // 'x' or '\n' or '\u{..}' is a character; 'a without a closing quote a lifetime.
    if c.get(i + 1) == Some(&'\\') {
        let mut j = i + 2;
        while j < c.len() && c[j] != '\'' {
            j += 1;
        }
        return j + 1;
    }
    if c.get(i + 2) == Some(&'\'') {
        return i + 3;
    }
    let mut j = i + 1;
    while j < c.len() && (c[j].is_alphanumeric() || c[j] == '_') {
        j += 1;
    }
    j
}

/// The file modules a file declares: `mod name;` at its top level.
fn file_mods(tokens: &[Token]) -> Vec<String> {
    let mut out = Vec::new();
    let mut depth = 0usize;
    for (i, t) in tokens.iter().enumerate() {
        match t {
            Token::Punct('{') => depth += 1,
            Token::Punct('}') => depth = depth.saturating_sub(1),
            Token::Ident(w) if w == "mod" && depth == 0 => {
                if let (Some(Token::Ident(name)), Some(Token::Punct(';'))) =
                    (tokens.get(i + 1), tokens.get(i + 2))
                {
                    out.push(name.clone());
                }
            }
            _ => {}
        }
    }
    out
}

/// One path of a `use` tree, or of the code.
#[derive(Debug, Clone)]
struct UsePath {
    /// The inline modules (`mod tests { … }`) it is written in.
    scope: Vec<String>,
    segments: Vec<String>,
    /// The name it binds (`as` name, or its last segment).
    alias: String,
    glob: bool,
    public: bool,
}

/// The `use` paths and the code paths of a file.
fn scan(tokens: &[Token]) -> (Vec<UsePath>, Vec<UsePath>) {
    let mut uses = Vec::new();
    let mut paths = Vec::new();
    // Inline modules open, with the brace depth at which each opened.
    let mut scope: Vec<(String, usize)> = Vec::new();
    let mut depth = 0usize;
    let mut i = 0;
    while i < tokens.len() {
        let names = || scope.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
        match &tokens[i] {
            Token::Punct('{') => {
                depth += 1;
                i += 1;
            }
            Token::Punct('}') => {
                if scope.last().is_some_and(|(_, d)| *d == depth) {
                    scope.pop();
                }
                depth = depth.saturating_sub(1);
                i += 1;
            }
            // Code that a macro writes for another crate (`quote! { use super::*; }`).
            Token::Ident(w)
                if (w == "quote" || w == "quote_spanned")
                    && tokens.get(i + 1) == Some(&Token::Punct('!')) =>
            {
                i = skip_group(tokens, i + 2);
            }
            Token::Ident(w) if w == "mod" => {
                if let (Some(Token::Ident(name)), Some(Token::Punct('{'))) =
                    (tokens.get(i + 1), tokens.get(i + 2))
                {
                    scope.push((name.clone(), depth + 1));
                    depth += 1;
                    i += 3;
                } else {
                    i += 1;
                }
            }
            Token::Ident(w) if w == "use" && starts_item(tokens, i) => {
                let public = is_public(tokens, i);
                let mut j = i + 1;
                let mut found = Vec::new();
                use_tree(tokens, &mut j, Vec::new(), &mut found);
                for (segments, alias, glob) in found {
                    uses.push(UsePath {
                        scope: names(),
                        segments,
                        alias,
                        glob,
                        public,
                    });
                }
                i = j;
            }
            Token::Ident(w)
                if matches!(tokens.get(i + 1), Some(Token::PathSep))
                    && !after_path_sep(tokens, i) =>
            {
                let mut segments = vec![w.clone()];
                let mut j = i + 1;
                while let (Some(Token::PathSep), Some(Token::Ident(n))) =
                    (tokens.get(j), tokens.get(j + 1))
                {
                    segments.push(n.clone());
                    j += 2;
                }
                let alias = segments.last().cloned().unwrap_or_default();
                paths.push(UsePath {
                    scope: names(),
                    segments,
                    alias,
                    glob: false,
                    public: false,
                });
                i = j;
            }
            _ => i += 1,
        }
    }
    (uses, paths)
}

/// The index past the delimited group (`(…)`, `[…]`, `{…}`) that opens at `i`.
fn skip_group(tokens: &[Token], i: usize) -> usize {
    let mut depth = 0usize;
    let mut j = i;
    while j < tokens.len() {
        match tokens[j] {
            Token::Punct('(' | '[' | '{') => depth += 1,
            Token::Punct(')' | ']' | '}') => {
                depth = depth.saturating_sub(1);
                if depth == 0 {
                    return j + 1;
                }
            }
            _ if depth == 0 => return j,
            _ => {}
        }
        j += 1;
    }
    j
}

fn after_path_sep(tokens: &[Token], i: usize) -> bool {
    i > 0 && matches!(tokens[i - 1], Token::PathSep)
}

/// Whether the `use` at `i` begins an item (not, say, a field named `use`).
fn starts_item(tokens: &[Token], i: usize) -> bool {
    i == 0
        || matches!(tokens[i - 1], Token::Punct(';' | '{' | '}' | ']' | ')'))
        || is_public(tokens, i)
}

/// Whether the `use` at `i` is `pub use` or `pub(…) use`.
fn is_public(tokens: &[Token], i: usize) -> bool {
    match i.checked_sub(1).map(|k| &tokens[k]) {
        Some(Token::Ident(w)) if w == "pub" => true,
        Some(Token::Punct(')')) => {
            let mut k = i - 1;
            while k > 0 && tokens[k] != Token::Punct('(') {
                k -= 1;
            }
            k > 0 && tokens[k - 1] == Token::Ident("pub".into())
        }
        _ => false,
    }
}

/// Reads a use tree at `*j` under `prefix`, pushing (segments, alias, glob) per leaf.
fn use_tree(
    tokens: &[Token],
    j: &mut usize,
    prefix: Vec<String>,
    out: &mut Vec<(Vec<String>, String, bool)>,
) {
    let mut segs = prefix;
    if matches!(tokens.get(*j), Some(Token::PathSep)) {
        *j += 1; // `use ::std::…`
    }
    loop {
        match tokens.get(*j) {
            Some(Token::Ident(w)) => {
                segs.push(w.clone());
                *j += 1;
                match tokens.get(*j) {
                    Some(Token::PathSep) => *j += 1,
                    Some(Token::Ident(a)) if a == "as" => {
                        let alias = match tokens.get(*j + 1) {
                            Some(Token::Ident(n)) => n.clone(),
                            _ => String::new(),
                        };
                        *j += 2;
                        if segs.last().is_some_and(|s| s == "self") {
                            segs.pop();
                        }
                        out.push((segs, alias, false));
                        break;
                    }
                    _ => {
                        if segs.last().is_some_and(|s| s == "self") {
                            segs.pop();
                        }
                        let alias = segs.last().cloned().unwrap_or_default();
                        out.push((segs, alias, false));
                        break;
                    }
                }
            }
            Some(Token::Punct('*')) => {
                *j += 1;
                out.push((segs, String::new(), true));
                break;
            }
            Some(Token::Punct('{')) => {
                *j += 1;
                loop {
                    match tokens.get(*j) {
                        Some(Token::Punct('}')) => {
                            *j += 1;
                            break;
                        }
                        Some(Token::Punct(',')) => *j += 1,
                        None => return,
                        _ => use_tree(tokens, j, segs.clone(), out),
                    }
                }
                break;
            }
            _ => break,
        }
    }
    if matches!(tokens.get(*j), Some(Token::Punct(';'))) {
        *j += 1;
    }
}

/// Every file-to-file use of the crate whose root file is `root_file`: (from, to, names),
/// the files relative to its `src/`.
pub fn crate_uses(root_file: &Path) -> Result<Vec<(String, String, Vec<String>)>, ReadError> {
    let tree = Tree::read(root_file)?;
    let mut edges: BTreeMap<(String, String), BTreeSet<String>> = BTreeMap::new();
    for u in tree.uses()? {
        if u.from != u.to {
            let key = (tree.label(u.from, false), tree.label(u.to, false));
            edges.entry(key).or_default().insert(u.name);
        }
    }
    Ok(edges
        .into_iter()
        .map(|((a, b), n)| (a, b, n.into_iter().collect()))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, files: &[(&str, &str)]) {
        for (name, text) in files {
            let p = dir.join(name);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, text).unwrap();
        }
    }

    fn cycles_of(files: &[(&str, &str)]) -> Vec<Vec<String>> {
        let dir = std::env::temp_dir().join(format!(
            "layers-{}-{}",
            std::process::id(),
            files.len() * 7 + files[0].1.len()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        write(&dir, files);
        let found = crate_cycles("c", &dir.join("lib.rs")).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        found.into_iter().map(|c| c.members).collect()
    }

    #[test]
    fn a_pair_that_uses_each_other_is_a_cycle() {
        let c = cycles_of(&[
            ("lib.rs", "pub mod a; pub mod b;"),
            ("a.rs", "use crate::b::B; pub struct A;"),
            ("b.rs", "pub struct B; fn f() -> super::a::A { todo!() }"),
        ]);
        assert_eq!(c, vec![vec!["a.rs".to_string(), "b.rs".to_string()]]);
    }

    #[test]
    fn one_way_uses_comments_strings_and_test_modules_are_not() {
        let c = cycles_of(&[
            ("lib.rs", "pub mod a; pub mod b; pub use a::A;"),
            ("a.rs", "/// see [`crate::b`]\npub struct A; const S: &str = \"crate::b::B\"; #[cfg(test)] mod tests { use super::*; }"),
            ("b.rs", "use crate::A; pub struct B; // crate::a::A"),
        ]);
        assert!(c.is_empty(), "{c:?}");
    }

    #[test]
    fn a_reexport_is_followed_and_folders_count_whole() {
        let c = cycles_of(&[
            ("lib.rs", "pub mod m; pub mod x; pub use x::X;"),
            ("m/mod.rs", "mod inner; pub use inner::I;"),
            ("m/inner.rs", "pub struct I(crate::X);"),
            ("x.rs", "pub struct X; fn f(_: crate::m::I) {}"),
        ]);
        assert_eq!(c, vec![vec!["m/".to_string(), "x.rs".to_string()]]);
    }

    #[test]
    fn a_parent_file_and_its_child_form_a_cycle_when_each_uses_the_other() {
        let c = cycles_of(&[
            ("lib.rs", "mod k; pub struct Real; fn f() { k::g() }"),
            ("k.rs", "pub fn g() { let _ = crate::Real; }"),
        ]);
        assert_eq!(c, vec![vec!["lib.rs".to_string(), "k.rs".to_string()]]);
    }

    #[test]
    fn a_ring_of_three_is_one_cycle() {
        let c = cycles_of(&[
            ("lib.rs", "mod a; mod b; mod c;"),
            ("a.rs", "use crate::b::*; pub struct A;"),
            ("b.rs", "pub struct B(crate::c::C);"),
            ("c.rs", "pub struct C; use super::{a::{self, A as Z}};"),
        ]);
        assert_eq!(
            c,
            vec![vec![
                "a.rs".to_string(),
                "b.rs".to_string(),
                "c.rs".to_string()
            ]]
        );
    }
}
