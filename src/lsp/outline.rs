//! Document symbols: the script's outline — its `param`s, its variables,
//! points and loop variables (with where each is declared), its procedures
//! with their parameters and what they declare, its `rhai` blocks with the
//! functions they define, and its `use`s with the functions of each file.

use super::document::Analysis;
use super::symbols::Decl;
use crate::source::Span;
use lsp_types::{DocumentSymbol, SymbolKind};

#[allow(deprecated)] // `deprecated` is a field the type still requires
fn symbol(
    a: &Analysis,
    name: &str,
    detail: String,
    kind: SymbolKind,
    whole: Span,
    name_span: Span,
    children: Vec<DocumentSymbol>,
) -> DocumentSymbol {
    let range = a.text.range(whole.to(name_span));
    DocumentSymbol {
        name: name.to_string(),
        detail: (!detail.is_empty()).then_some(detail),
        kind,
        tags: None,
        deprecated: None,
        range,
        selection_range: a.text.range(name_span),
        children: (!children.is_empty()).then_some(children),
    }
}

/// The outline of a script, in source order.
pub fn outline(a: &Analysis) -> Vec<DocumentSymbol> {
    let s = a.symbols();
    let mut out: Vec<(usize, DocumentSymbol)> = vec![];
    // A procedure's own names are its children.
    let mut locals: Vec<(Span, usize, DocumentSymbol)> = vec![];
    for v in &s.vars {
        let Some(d) = v.declaration() else { continue };
        let (kind, detail) = match &v.decl {
            // A block's `let`s are its children.
            Some(Decl::Rhai) | None => continue,
            Some(Decl::Param { default: Some(_) }) => {
                (SymbolKind::CONSTANT, "param, with a default".to_string())
            }
            Some(Decl::Param { default: None }) => (SymbolKind::CONSTANT, "param".to_string()),
            Some(Decl::Bind(stmt)) => (SymbolKind::VARIABLE, format!("-> the result of {stmt}")),
            Some(Decl::Let) => (SymbolKind::VARIABLE, "let".to_string()),
            Some(Decl::Loop) => (SymbolKind::VARIABLE, "for".to_string()),
            Some(Decl::ProcParam(_)) => (SymbolKind::VARIABLE, "parameter".to_string()),
            Some(Decl::Point { here: false }) => (SymbolKind::CONSTANT, "point".to_string()),
            Some(Decl::Point { here: true }) => (SymbolKind::CONSTANT, "point, here".to_string()),
        };
        // A parameter's statement is the whole `def`: its own name stands.
        let whole = match v.decl {
            Some(Decl::ProcParam(_)) => d.span,
            _ => d.stmt,
        };
        let sym = symbol(a, &v.name, detail, kind, whole, d.span, vec![]);
        match v.scope {
            Some(def) => locals.push((def, d.span.start, sym)),
            None => out.push((d.span.start, sym)),
        }
    }
    for f in s.functions.iter().filter(|f| f.procedure) {
        let Some(def) = f.def else { continue };
        let mut kids: Vec<(usize, DocumentSymbol)> = locals
            .iter()
            .filter(|(d, _, _)| *d == def)
            .map(|(_, at, sym)| (*at, sym.clone()))
            .collect();
        kids.sort_by_key(|(at, _)| *at);
        let detail = format!("def {}({})", f.name, f.params.join(", "));
        let kids = kids.into_iter().map(|(_, s)| s).collect();
        out.push((
            def.start,
            symbol(a, &f.name, detail, SymbolKind::FUNCTION, def, f.span, kids),
        ));
    }
    for b in &s.blocks {
        let inside = |sp: Span| b.start <= sp.start && sp.end <= b.end;
        let mut fns: Vec<(usize, DocumentSymbol)> = s
            .functions
            .iter()
            .filter(|f| f.file.is_none() && !f.procedure && inside(f.span))
            .map(|f| {
                let detail = format!("fn {}({})", f.name, f.params.join(", "));
                let sym = symbol(
                    a,
                    &f.name,
                    detail,
                    SymbolKind::FUNCTION,
                    f.span,
                    f.span,
                    vec![],
                );
                (f.span.start, sym)
            })
            .collect();
        for v in s.vars.iter().filter(|v| v.decl == Some(Decl::Rhai)) {
            if let Some(d) = v.declaration().filter(|d| inside(d.span)) {
                let sym = symbol(
                    a,
                    &v.name,
                    "let".into(),
                    SymbolKind::VARIABLE,
                    d.span,
                    d.span,
                    vec![],
                );
                fns.push((d.span.start, sym));
            }
        }
        fns.sort_by_key(|(at, _)| *at);
        let fns = fns.into_iter().map(|(_, s)| s).collect();
        let line = a.text.position(b.start).line + 1;
        let head = Span::new(b.start, b.start);
        out.push((
            b.start,
            symbol(
                a,
                "rhai",
                format!("block, line {line}"),
                SymbolKind::MODULE,
                *b,
                head,
                fns,
            ),
        ));
    }
    for u in &s.uses {
        let fns: Vec<String> = s
            .functions
            .iter()
            .filter(|f| f.file.is_some() && f.file == u.file)
            .map(|f| f.name.clone())
            .collect();
        out.push((
            u.stmt.start,
            symbol(
                a,
                &format!("use \"{}\"", u.path),
                fns.join(", "),
                SymbolKind::FILE,
                u.stmt,
                u.stmt,
                vec![],
            ),
        ));
    }
    out.sort_by_key(|(at, _)| *at);
    out.into_iter().map(|(_, s)| s).collect()
}
