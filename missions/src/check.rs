//! `ballbot check`: every function a mission calls exists and gets a number of arguments it
//! takes, found without running anything.

use std::collections::{BTreeMap, BTreeSet};

use rhai::{AST, ASTNode, Engine, Expr, Stmt};

use crate::api::FUNCTIONS;

/// A call the check refuses.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Line, from 1.
    pub line: usize,
    /// Column, from 1.
    pub column: usize,
    /// What is wrong.
    pub message: String,
}

/// Functions the language itself provides as keywords.
const KEYWORDS: &[&str] = &[
    "print",
    "debug",
    "type_of",
    "Fn",
    "call",
    "curry",
    "is_shared",
    "is_def_var",
    "is_def_fn",
];

/// Checks the calls of `ast` against the vehicle functions, the script's own functions and
/// the engine's (`engine` has the vehicle functions registered).
pub fn check(engine: &Engine, ast: &AST) -> Vec<Problem> {
    let mut known: BTreeMap<String, BTreeSet<usize>> = BTreeMap::new();
    for (name, arities) in FUNCTIONS {
        known
            .entry((*name).to_string())
            .or_default()
            .extend(arities.iter().copied());
    }
    let vehicle: BTreeSet<&str> = FUNCTIONS.iter().map(|(n, _)| *n).collect();
    for (name, arity) in engine.collect_fn_metadata(
        None,
        |info| Some((info.metadata.name.to_string(), info.metadata.num_params)),
        true,
    ) {
        if !vehicle.contains(name.as_str()) {
            known.entry(name).or_default().insert(arity);
        }
    }
    // A native function called as a method takes its object as the first argument; a script's
    // own function takes it as `this`, beside its parameters.
    let mut methods = known.clone();
    for f in ast.iter_functions() {
        let name = f.name.to_string();
        known
            .entry(name.clone())
            .or_default()
            .insert(f.params.len());
        methods.entry(name).or_default().insert(f.params.len() + 1);
    }
    let mut problems = Vec::new();
    ast.walk(&mut |path: &[ASTNode]| {
        // A call as a statement (`arm();`) is a statement node, a call inside an expression an
        // expression node.
        let (call, method, pos) = match path.last() {
            Some(ASTNode::Stmt(Stmt::FnCall(call, pos))) => (call, false, *pos),
            Some(ASTNode::Expr(Expr::FnCall(call, pos))) => (call, false, *pos),
            Some(ASTNode::Expr(Expr::MethodCall(call, pos))) => (call, true, *pos),
            _ => return true,
        };
        if call.is_operator_call()
            || !call.namespace.is_empty()
            || KEYWORDS.contains(&call.name.as_str())
            || !call
                .name
                .chars()
                .next()
                .is_some_and(|c| c.is_alphabetic() || c == '_')
        {
            return true;
        }
        let arity = call.args.len() + usize::from(method);
        let (line, column) = (pos.line().unwrap_or(0), pos.position().unwrap_or(0));
        let arities = if method { &methods } else { &known };
        match arities.get(call.name.as_str()) {
            None => problems.push(Problem {
                line,
                column,
                message: format!("no function `{}`", call.name),
            }),
            Some(arities) if !arities.contains(&arity) => {
                let takes: Vec<String> = arities
                    .iter()
                    .map(|a| (a - usize::from(method).min(*a)).to_string())
                    .collect();
                let shown = if method { arity - 1 } else { arity };
                problems.push(Problem {
                    line,
                    column,
                    message: format!(
                        "`{}` takes {} argument(s), not {shown}",
                        call.name,
                        takes.join(" or ")
                    ),
                });
            }
            Some(_) => {}
        }
        true
    });
    problems
}
